//! The INS vertical channel and the baro-inertial damping loop (paper eq. 1, fig. 1), as
//! nonlinear simulations integrated at the INS rate.
//!
//! Free-inertial channel (the accelerometer's specific force `f` and the gravity model
//! `g(h)` of [`crate::constants::gravity`]):
//!
//! ```text
//!   ḣ = V_z + u_h,    V̇_z = f - g(h) + u_v
//! ```
//!
//! integrated over a step `Δt` with `f`, `u` held: `h += (V + u_h) Δt + ½ (f - g(h) + u_v) Δt²`,
//! `V += (f - g(h) + u_v) Δt` — exact for piecewise-constant acceleration, so with perfect
//! sensors the INS reproduces the truth to rounding.
//!
//! The third-order damping loop adds, with the error signal `e = h - h_E`:
//! `u_h = -K1 e`, `u_v = -K2 e - a`, `ȧ = K3 e` (eq. 1; the paper's `+2ω_s² h` is our `-g(h)`
//! to first order). The second-order loop has `K3 = 0`.
//!
//! ## Slow baro without sample-and-hold lag
//!
//! The baro arrives at 10 Hz, the loop runs at 100 Hz. Holding the *measurement* `h_B(t_b)`
//! and forming `e(t) = h(t) - h_B(t_b)` between samples injects the vehicle's own motion into
//! the error signal: during a 90 m/s climb the loop sees a sawtooth of up to 8.1 m (mean V·Δt·(N-1)/2 = 4.05 m
//! with N = 10 INS steps per baro sample),
//! a bias the loop then tracks ([`BaroHold::Measurement`], kept to show the cost). Instead we
//! hold the *error*: `e = h(t_b) - h_B(t_b)` is formed at the baro epoch from the loop height
//! at that same instant and held until the next sample ([`BaroHold::Error`], the default).
//! This is equivalent to propagating the baro reference with the INS between samples,
//! `h_E(t) = h_B(t_b) + h(t) - h(t_b)`; the error signal then carries sensor errors only.

use crate::constants::gravity;
use crate::gains::LoopGains;

/// The free-inertial vertical channel state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerticalChannel {
    /// Height, m.
    pub h: f64,
    /// Vertical velocity, m/s.
    pub v: f64,
}

impl VerticalChannel {
    /// One step with specific force `f` and corrections `u_h` (m/s), `u_v` (m/s²).
    #[inline]
    pub fn step(&mut self, f: f64, u_h: f64, u_v: f64, dt: f64) {
        let acc = f - gravity(self.h) + u_v;
        self.h += (self.v + u_h) * dt + 0.5 * acc * dt * dt;
        self.v += acc * dt;
    }
}

/// How the loop uses a baro sample between baro epochs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BaroHold {
    /// Hold the error `h(t_b) - h_B(t_b)` formed at the baro epoch (no injected lag).
    #[default]
    Error,
    /// Hold the measurement `h_B(t_b)` and compare it with the current height (naive).
    Measurement,
}

/// The baro-inertial damping loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampingLoop {
    /// Gains.
    pub gains: LoopGains,
    /// The corrected channel.
    pub channel: VerticalChannel,
    /// Compensator output `a`, m/s².
    pub a: f64,
    hold: BaroHold,
    held: f64,
}

impl DampingLoop {
    /// A loop starting at `(h, v, a)`; the error signal is zero until the first baro sample.
    pub fn new(gains: LoopGains, h: f64, v: f64, a: f64, hold: BaroHold) -> Self {
        let held = match hold {
            BaroHold::Error => 0.0,
            BaroHold::Measurement => h,
        };
        Self {
            gains,
            channel: VerticalChannel { h, v },
            a,
            hold,
            held,
        }
    }

    /// Feeds a baro (reference) sample taken now.
    #[inline]
    pub fn baro(&mut self, h_ref: f64) {
        self.held = match self.hold {
            BaroHold::Error => self.channel.h - h_ref,
            BaroHold::Measurement => h_ref,
        };
    }

    /// The error signal `e` the loop feeds back now.
    #[inline]
    pub fn error_signal(&self) -> f64 {
        match self.hold {
            BaroHold::Error => self.held,
            BaroHold::Measurement => self.channel.h - self.held,
        }
    }

    /// One INS step with specific force `f`.
    #[inline]
    pub fn step(&mut self, f: f64, dt: f64) {
        let e = self.error_signal();
        let g = self.gains;
        let a0 = self.a;
        self.channel.step(f, -g.k1 * e, -g.k2 * e - a0, dt);
        self.a = a0 + g.k3 * e * dt;
    }

    /// Applies a feedback correction `(δh, δV, δa)` (subtracted from the loop states). With
    /// [`BaroHold::Error`] the held error moves with the height correction so that the loop
    /// does not see the correction as a baro step.
    pub fn correct(&mut self, dh: f64, dv: f64, da: f64) {
        self.channel.h -= dh;
        self.channel.v -= dv;
        self.a -= da;
        if self.hold == BaroHold::Error {
            self.held -= dh;
        }
    }
}
