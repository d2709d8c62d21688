//! Conformance of an aiding sensor ([`kestrel_ins::aiding::AidingSensor`]): the checks every
//! built-in kind passes, for a kind of your own in your own CI.
//!
//! - [`check_sensor_jacobian`]: the measurement row (its `jacobian` and the block's `-1`,
//!   `-q`) against finite differences of the measurement the truth simulator implies
//!   ([`kestrel_ins::aiding::Linearised`]), at each point given, by
//!   [`crate::conformance::check_jacobian_with`].
//! - [`check_sensor_statistics`]: the simulator against the filter's view of the sensor, by
//!   Monte Carlo: the variance of each error state after `epochs` steps against the block's
//!   own propagation `p ← φ² p + q_d` (`φ = e^{f Δt}`, `q_d = q (e^{2fΔt} - 1) / 2f`, or
//!   `q Δt` for `f = 0`), and the reading noise against `R`. Each sample variance `s²` of
//!   `n` draws with true variance `σ²` meets `(n-1) s² / σ² ~ χ²(n-1)`; the check refuses
//!   outside the two-sided `1 - α` interval with `α = 1e-6` (a correct sensor fails once in a
//!   million runs of the check), and each sample mean beyond `z σ / √n` with the matching
//!   normal quantile. A zero predicted variance requires exact zeros.

use kestrel_core::stats::chi_square_quantile;
use kestrel_ins::aiding::{self, AidingSensor, Kinematics, Linearised};
use nalgebra::SVector;
use rand::SeedableRng;

use crate::conformance::{Mismatch, check_jacobian_with};

/// The false-alarm probability of each statistical comparison.
pub const ALPHA: f64 = 1e-6;

/// Checks the measurement row of `sensor` at each navigation point of `points`.
///
/// # Errors
///
/// [`Mismatch::Jacobian`] naming the first entry (columns `δh, δv, b, s`) that differs from
/// the finite differences beyond its derived tolerance.
pub fn check_sensor_jacobian(
    sensor: &dyn AidingSensor,
    points: &[Kinematics],
) -> Result<(), Mismatch> {
    for p in points {
        let scales = SVector::<f64, 4>::new(p.h.abs().max(1.0), p.v.abs().max(1.0), 1.0, 1.0);
        // `predict` is `q(nav) - (1 + s) q(nav - δ) - b`: a difference of two values of size
        // `|q(nav)|`.
        let magnitude = SVector::<f64, 1>::new(2.0 * sensor.quantity(p).abs());
        check_jacobian_with(
            &Linearised { sensor, nav: *p },
            &(),
            &SVector::zeros(),
            &scales,
            &magnitude,
        )?;
    }
    Ok(())
}

/// `(mean, variance)` bounds check of `xs` against a zero-mean variable of variance `var`.
fn sample_matches(what: &str, xs: &[f64], var: f64) -> Result<(), Mismatch> {
    let n = xs.len();
    if n < 2 {
        return Err(Mismatch::Input(format!(
            "{what}: {n} samples; need at least 2"
        )));
    }
    if var == 0.0 {
        return match xs.iter().find(|x| **x != 0.0) {
            None => Ok(()),
            Some(x) => Err(Mismatch::Statistic {
                what: format!("{what} (predicted exactly zero)"),
                value: *x,
                low: 0.0,
                high: 0.0,
                samples: n,
            }),
        };
    }
    let k = (n - 1) as f64;
    let mean = xs.iter().sum::<f64>() / n as f64;
    let s2 = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / k;
    let q = |p| chi_square_quantile(k, p).map_err(|e| Mismatch::Input(e.to_string()));
    let (lo, hi) = (q(ALPHA / 2.0)? / k * var, q(1.0 - ALPHA / 2.0)? / k * var);
    if !(lo..=hi).contains(&s2) {
        return Err(Mismatch::Statistic {
            what: format!("{what} variance"),
            value: s2,
            low: lo,
            high: hi,
            samples: n,
        });
    }
    let z = chi_square_quantile(1.0, 1.0 - ALPHA)
        .map_err(|e| Mismatch::Input(e.to_string()))?
        .sqrt();
    let m = z * (var / n as f64).sqrt();
    if mean.abs() > m {
        return Err(Mismatch::Statistic {
            what: format!("{what} mean"),
            value: mean,
            low: -m,
            high: m,
            samples: n,
        });
    }
    Ok(())
}

/// Checks the simulator of `sensor` against its block and `R`: `runs` runs of `epochs` steps
/// of `dt` at the fixed kinematics `at` (streams seeded from `seed`). The sensor must have no
/// injected fault and deliver readings at `at`.
///
/// # Errors
///
/// [`Mismatch::Statistic`] naming the state (`<sensor>.bias`, `<sensor>.scale`) or `noise`
/// whose sample variance or mean is outside its bound; [`Mismatch::Input`] for a sensor the simulator refuses, fewer than 2
/// runs, or a point where the sensor delivers no reading.
pub fn check_sensor_statistics(
    sensor: &dyn AidingSensor,
    at: Kinematics,
    dt: f64,
    epochs: usize,
    runs: usize,
    seed: u64,
) -> Result<(), Mismatch> {
    let block = aiding::block(sensor);
    let mut finals = vec![Vec::with_capacity(runs); block.len()];
    let mut noise = Vec::new();
    for run in 0..runs {
        let mut init = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ (2 * run as u64));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ (2 * run as u64 + 1));
        let track = aiding::simulate(
            sensor,
            dt,
            epochs,
            |j| Kinematics {
                t: at.t + j as f64 * dt,
                ..at
            },
            &mut init,
            &mut rng,
        )
        .map_err(|e| Mismatch::Input(e.to_string()))?;
        for (i, f) in finals.iter_mut().enumerate() {
            f.push(track.states_at(epochs)[i]);
        }
        // The reading's noise: y - (1 + s) q - b at the last epoch with a reading.
        if let Some((j, y)) = track
            .readings
            .iter()
            .enumerate()
            .rev()
            .find_map(|(j, y)| y.map(|y| (j, y)))
        {
            let st = track.states_at(j);
            let c = sensor.common();
            let mut k = 0;
            let b = if c.bias.has_state() {
                k += 1;
                st[0]
            } else {
                0.0
            };
            let s = if c.scale_sigma.is_some() { st[k] } else { 0.0 };
            let q = sensor.quantity(&Kinematics {
                t: at.t + j as f64 * dt,
                ..at
            });
            noise.push(y - (q + b + s * q));
        }
    }
    for (i, name) in block.names.iter().enumerate() {
        let (f, q) = (block.f[i], block.q[i]);
        let phi = (f * dt).exp();
        let qd = if f == 0.0 {
            q * dt
        } else {
            q * (2.0 * f * dt).exp_m1() / (2.0 * f)
        };
        let mut p = block.p0[i];
        for _ in 0..epochs {
            p = phi * phi * p + qd;
        }
        let what = if name.ends_with(".bias") {
            "bias"
        } else {
            "scale"
        };
        sample_matches(what, &finals[i], p)?;
    }
    let sigma = sensor.common().noise_sigma;
    if noise.len() < runs {
        return Err(Mismatch::Input(format!(
            "the sensor delivered no reading in {} of {runs} runs at {at:?}",
            runs - noise.len()
        )));
    }
    // The residual is the drawn noise up to the rounding of `y`, `ε |y|`: negligible against
    // `σ` unless `σ < ε |q|`, which no sensor has.
    sample_matches("noise", &noise, sigma * sigma)
}
