//! A radar altimeter over a known terrain profile: it measures the height above ground
//! `q = h - e(t)`, with `e(t)` the terrain elevation under the vehicle at time `t`, and reads
//! only below its maximum height above ground. The terrain is known to the filter, so
//! `H = [1, 0 | -1, -(ĥ - e(t))]`.
//!
//! The vertical channel has no horizontal position, so the profile is the terrain met along
//! the flight path as a function of time: piecewise linear through `(t, e)` points, constant
//! beyond the first and the last.

use super::{AidingSensor, Kinematics, SensorCommon};
use crate::error::InsError;

/// A terrain profile along the flight path: elevation, m, piecewise linear in time.
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    points: Vec<[f64; 2]>,
}

impl Terrain {
    /// Through `(t, elevation)` points with strictly increasing, finite times.
    ///
    /// # Errors
    ///
    /// [`InsError::InvalidParameter`] naming `terrain` for no point, a non-finite value or
    /// times that do not increase.
    pub fn new(points: Vec<[f64; 2]>) -> Result<Self, InsError> {
        let finite = points.iter().all(|p| p[0].is_finite() && p[1].is_finite());
        if points.is_empty() || !finite || points.windows(2).any(|w| w[0][0] >= w[1][0]) {
            return Err(InsError::InvalidParameter {
                name: "terrain",
                reason: "give at least one [t, elevation] point, finite, with increasing times",
            });
        }
        Ok(Self { points })
    }

    /// The elevation at `t`.
    pub fn at(&self, t: f64) -> f64 {
        let p = &self.points;
        let k = p.partition_point(|q| q[0] <= t);
        match k {
            0 => p[0][1],
            k if k == p.len() => p[k - 1][1],
            k => {
                let ([t0, e0], [t1, e1]) = (p[k - 1], p[k]);
                e0 + (e1 - e0) * (t - t0) / (t1 - t0)
            }
        }
    }
}

/// A radar altimeter.
#[derive(Debug, Clone, PartialEq)]
pub struct RadarAltimeter {
    /// Name, rate and error model.
    pub common: SensorCommon,
    /// The terrain under the flight path.
    pub terrain: Terrain,
    /// The highest height above ground it reads at, m.
    pub max_height: f64,
}

impl AidingSensor for RadarAltimeter {
    fn common(&self) -> &SensorCommon {
        &self.common
    }
    fn kind(&self) -> &'static str {
        "radar-altimeter"
    }
    fn quantity(&self, at: &Kinematics) -> f64 {
        at.h - self.terrain.at(at.t)
    }
    fn jacobian(&self, _: &Kinematics) -> [f64; 2] {
        [1.0, 0.0]
    }
    fn valid(&self, at: &Kinematics) -> bool {
        (0.0..=self.max_height).contains(&self.quantity(at))
    }
    fn noiseless(&self) -> Box<dyn AidingSensor> {
        Box::new(Self {
            common: self.common.noiseless(),
            ..self.clone()
        })
    }
}
