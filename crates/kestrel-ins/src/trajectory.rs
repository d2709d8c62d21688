//! Vertical trajectories as declarative segments of constant vertical acceleration.
//!
//! A trajectory starts at height `h0` with vertical velocity `v0` and runs through its
//! segments in order; after the last segment it flies level (zero acceleration, whatever
//! velocity it has). Within an INS step of length `Δt` the acceleration is constant, so the
//! truth is integrated exactly: `v_{k+1} = v_k + a_k Δt`, `h_{k+1} = h_k + v_k Δt + a_k Δt²/2`;
//! the accelerometer's true specific force is `f_k = a_k + g(h_k)` (the paper's eq. 1 read
//! backwards: the INS integrates `ḣ = v`, `v̇ = f - g(h)`).
//! Segment durations must be whole numbers of INS steps.
//!
//! The presets are the paper's figures 5, 8 and 11 with the timing the paper leaves open
//! written down as our assumptions (see `docs/reproduction.md`).

use serde::{Deserialize, Serialize};

use crate::constants::gravity;
use crate::error::InsError;

/// A segment of constant vertical acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// Duration, s.
    pub duration: f64,
    /// Vertical acceleration (up positive), m/s².
    pub accel: f64,
}

/// A vertical trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trajectory {
    /// Name used in reports and file names.
    pub name: String,
    /// Initial height, m.
    pub h0: f64,
    /// Initial vertical velocity, m/s.
    #[serde(default)]
    pub v0: f64,
    /// Segments in order.
    #[serde(default)]
    pub segments: Vec<Segment>,
}

/// The truth sampled on the INS grid: `h`, `v` at `t_k = k Δt`, `k = 0..=steps`, and `a`, `f`
/// over each step (`a_k` and `f_k` hold over `[t_k, t_{k+1})`).
#[derive(Debug, Clone, PartialEq)]
pub struct TruthSamples {
    /// INS step, s.
    pub dt: f64,
    /// Heights, m.
    pub h: Vec<f64>,
    /// Vertical velocities, m/s.
    pub v: Vec<f64>,
    /// Vertical accelerations over each step, m/s².
    pub a: Vec<f64>,
    /// The specific force an ideal vertical accelerometer reads over each step,
    /// `f_k = a_k + g(h_k)` ([`gravity`]), m/s²: the same for every Monte Carlo run, so it is
    /// sampled once with the truth.
    pub f: Vec<f64>,
}

/// One manoeuvre of `accel` for `t_acc`, cruise for `t_cruise`, `-accel` for `t_acc`.
fn manoeuvre(up: bool, accel: f64, t_acc: f64, t_cruise: f64) -> [Segment; 3] {
    let a = if up { accel } else { -accel };
    [
        Segment {
            duration: t_acc,
            accel: a,
        },
        Segment {
            duration: t_cruise,
            accel: 0.0,
        },
        Segment {
            duration: t_acc,
            accel: -a,
        },
    ]
}

fn alternating(
    name: &str,
    accel: f64,
    t_acc: f64,
    t_cruise: f64,
    gap: f64,
    count: usize,
) -> Trajectory {
    let mut segments = vec![Segment {
        duration: 100.0,
        accel: 0.0,
    }];
    for i in 0..count {
        if i > 0 {
            segments.push(Segment {
                duration: gap,
                accel: 0.0,
            });
        }
        segments.extend(manoeuvre(i % 2 == 0, accel, t_acc, t_cruise));
    }
    Trajectory {
        name: name.into(),
        h0: 1000.0,
        v0: 0.0,
        segments,
    }
}

impl Trajectory {
    /// Trajectory I (fig. 5): level at 1000 m.
    pub fn paper_i() -> Self {
        Trajectory {
            name: "trajectory-1".into(),
            h0: 1000.0,
            v0: 0.0,
            segments: vec![],
        }
    }

    /// Trajectory II (fig. 8): level until 100 s, then climb, dive, climb, dive, climb between
    /// 1000 m and 2980 m, each ±45 m/s² for 2 s, 90 m/s for 20 s, ∓45 m/s² for 2 s, 70 s level
    /// between manoeuvres; level at 2980 m to the end.
    pub fn paper_ii() -> Self {
        alternating("trajectory-2", 45.0, 2.0, 20.0, 70.0, 5)
    }

    /// Trajectory III (fig. 11): level until 100 s, then climb, dive, climb between 1000 m and
    /// 2980 m, each ±1.8 m/s² for 10 s, 18 m/s for 100 s, ∓1.8 m/s² for 10 s, 40 s level
    /// between; level to the end.
    pub fn paper_iii() -> Self {
        alternating("trajectory-3", 1.8, 10.0, 100.0, 40.0, 3)
    }

    /// The three presets, in order.
    pub fn paper_presets() -> Vec<Self> {
        vec![Self::paper_i(), Self::paper_ii(), Self::paper_iii()]
    }

    /// Checks the trajectory: finite values, non-negative durations on the INS grid.
    ///
    /// # Errors
    ///
    /// [`InsError::InvalidParameter`] naming `h0`, `v0` or `segments`,
    /// [`InsError::SegmentOffGrid`] for a duration that is not a whole number of steps.
    pub fn validate(&self, dt: f64) -> Result<(), InsError> {
        if !self.h0.is_finite() {
            return Err(InsError::InvalidParameter {
                name: "h0",
                reason: "must be finite",
            });
        }
        if !self.v0.is_finite() {
            return Err(InsError::InvalidParameter {
                name: "v0",
                reason: "must be finite",
            });
        }
        for (index, s) in self.segments.iter().enumerate() {
            if !(s.duration.is_finite() && s.duration >= 0.0 && s.accel.is_finite()) {
                return Err(InsError::InvalidParameter {
                    name: "segments",
                    reason: "durations must be finite and >= 0, accelerations finite",
                });
            }
            let steps = s.duration / dt;
            if (steps - steps.round()).abs() > 1e-9 * steps.max(1.0) {
                return Err(InsError::SegmentOffGrid {
                    index,
                    duration: s.duration,
                    dt,
                });
            }
        }
        Ok(())
    }

    /// The lowest and highest heights and the largest speed over `[0, duration]`: each
    /// segment of constant acceleration is a parabola, whose extremes lie at its ends or at
    /// its vertex; after the last segment the flight is level at constant velocity.
    pub fn envelope(&self, duration: f64) -> (f64, f64, f64) {
        let (mut h, mut v, mut t) = (self.h0, self.v0, 0.0);
        let (mut lo, mut hi, mut vmax) = (h, h, v.abs());
        let mut visit = |h: f64| {
            lo = f64::min(lo, h);
            hi = f64::max(hi, h);
        };
        for s in &self.segments {
            let d = s.duration.min((duration - t).max(0.0));
            if s.accel != 0.0 {
                let tv = -v / s.accel;
                if tv > 0.0 && tv < d {
                    visit(h + v * tv + 0.5 * s.accel * tv * tv);
                }
            }
            h += v * d + 0.5 * s.accel * d * d;
            v += s.accel * d;
            t += d;
            visit(h);
            vmax = vmax.max(v.abs());
        }
        visit(h + v * (duration - t).max(0.0));
        (lo, hi, vmax)
    }

    /// Samples the truth on the INS grid for `steps` steps of `dt`.
    ///
    /// # Errors
    ///
    /// As [`Trajectory::validate`], and [`InsError::TooLarge`] if the samples cannot be
    /// allocated.
    pub fn sample(&self, dt: f64, steps: usize) -> Result<TruthSamples, InsError> {
        self.validate(dt)?;
        let too_large = InsError::TooLarge { samples: steps };
        let mut a = Vec::new();
        a.try_reserve_exact(steps).map_err(|_| too_large.clone())?;
        for s in &self.segments {
            let n = (s.duration / dt).round() as usize;
            a.extend(std::iter::repeat_n(
                s.accel,
                n.min(steps - a.len().min(steps)),
            ));
            if a.len() >= steps {
                break;
            }
        }
        a.resize(steps, 0.0);
        let (mut h, mut v) = (Vec::new(), Vec::new());
        h.try_reserve_exact(steps.saturating_add(1))
            .map_err(|_| too_large.clone())?;
        v.try_reserve_exact(steps.saturating_add(1))
            .map_err(|_| too_large)?;
        let (mut hk, mut vk) = (self.h0, self.v0);
        for &ak in &a {
            h.push(hk);
            v.push(vk);
            hk += vk * dt + 0.5 * ak * dt * dt;
            vk += ak * dt;
        }
        h.push(hk);
        v.push(vk);
        let mut f = Vec::new();
        f.try_reserve_exact(steps)
            .map_err(|_| InsError::TooLarge { samples: steps })?;
        f.extend(a.iter().zip(&h).map(|(ak, hk)| ak + gravity(*hk)));
        Ok(TruthSamples { dt, h, v, a, f })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_reach_the_papers_heights() {
        // 2 (½ a t_acc²) + v t_cruise = 1980 m per manoeuvre; rounding over 60 000 steps of
        // sums of O(3000) m: 60 000 · ε · 3000 ≈ 4e-8 m.
        for (traj, end_of_manoeuvres) in [
            (Trajectory::paper_ii(), 500.0),
            (Trajectory::paper_iii(), 540.0),
        ] {
            let t = traj.sample(0.01, 60_000).unwrap();
            let hmax = t.h.iter().copied().fold(f64::MIN, f64::max);
            assert!((hmax - 2980.0).abs() < 1e-7, "{}: {hmax}", traj.name);
            let k = (end_of_manoeuvres / 0.01) as usize;
            assert!((t.h[k] - 2980.0).abs() < 1e-7 && t.v[k].abs() < 1e-9);
            assert!((t.h[60_000] - 2980.0).abs() < 1e-7);
        }
        let t = Trajectory::paper_i().sample(0.01, 100).unwrap();
        assert!(t.h.iter().all(|&h| (h - 1000.0).abs() < 1e-12));
    }

    #[test]
    fn off_grid_segments_are_rejected() {
        let mut t = Trajectory::paper_ii();
        t.segments[1].duration = 2.005;
        assert!(matches!(
            t.validate(0.01),
            Err(InsError::SegmentOffGrid { index: 1, .. })
        ));
        t.segments[1].duration = f64::NAN;
        assert!(t.validate(0.01).is_err());
    }
}
