//! The 3rd-order baro-inertial loop as a [`Navigator`]: the proposed mechanization (eq. 6–7).
//!
//! Its error states are `[δh, δv, δa]` and its input barometer's `[B, S]`. The loop takes the
//! barometer's reading corrected by the applied estimates, `y - B_c - S_c h`, at every epoch
//! with a reading (it holds the last error through an outage). Feedback subtracts `δh`, `δv`,
//! `δa` in the loop and adds `B̂`, `Ŝ` to `B_c`, `S_c`; between updates `B_c` follows the
//! bias's mean dynamics, `B_c ← φ_B(Δt) B_c`, so that `B - B_c` keeps the model's dynamics.

use kestrel_ins::aiding::{Kinematics, Track};
use kestrel_ins::channel::DampingLoop;

use super::{BlockAt, Lockstep, LoopSlot, Navigator};
use crate::variant::Linearisation;

/// The damping loop with its input barometer's applied corrections.
#[derive(Debug, Clone)]
pub struct LoopNavigator<'a> {
    /// The loop.
    pub lp: DampingLoop,
    /// The input barometer's simulated run.
    pub input: &'a Track,
    /// Where the input's block sits.
    pub block: BlockAt,
    /// The bias's one-interval mean transition `φ_B(Δt)`.
    pub decay: f64,
    /// The true accelerometer bias (the truth of `δa`).
    pub accel_bias: f64,
    /// Where `F(h)` is linearised.
    pub linearise: Linearisation,
    /// Applied bias and scale-factor corrections `B_c`, `S_c`.
    pub applied: [f64; 2],
    resets: Vec<usize>,
}

impl<'a> LoopNavigator<'a> {
    /// A loop fed by `input`, whose block is at `block`.
    pub fn new(
        lp: DampingLoop,
        input: &'a Track,
        block: BlockAt,
        decay: f64,
        accel_bias: f64,
        linearise: Linearisation,
    ) -> Self {
        let resets = (0..3).chain(block.bias).chain(block.scale).collect();
        Self {
            lp,
            input,
            block,
            decay,
            accel_bias,
            linearise,
            applied: [0.0; 2],
            resets,
        }
    }
}

impl Navigator for LoopNavigator<'_> {
    type Slot = LoopSlot;
    #[inline]
    fn begin_interval(&self, ls: &mut Lockstep) -> LoopSlot {
        ls.add_loop(self.lp)
    }
    /// Takes the loop back and propagates the applied bias correction over the interval.
    #[inline]
    fn end_interval(&mut self, ls: &Lockstep, slot: LoopSlot) {
        self.lp = ls.damping_loop(slot);
        self.applied[0] *= self.decay;
    }
    #[inline]
    fn kinematics(&self, t: f64) -> Kinematics {
        Kinematics {
            t,
            h: self.lp.channel.h,
            v: self.lp.channel.v,
        }
    }
    #[inline]
    fn operating_point(&self, dh: f64) -> f64 {
        match self.linearise {
            Linearisation::Navigation => self.lp.channel.h,
            Linearisation::Estimate => self.lp.channel.h - dh,
        }
    }
    #[inline]
    fn resets(&self) -> &[usize] {
        &self.resets
    }
    #[inline]
    fn feedback(&mut self, x: &[f64]) {
        self.lp.correct(x[0], x[1], x[2]);
        if let Some(i) = self.block.bias {
            self.applied[0] += x[i];
        }
        if let Some(i) = self.block.scale {
            self.applied[1] += x[i];
        }
    }
    #[inline]
    fn end_epoch(&mut self, j: usize) {
        if let Some(y) = self.input.readings[j] {
            let [b_c, s_c] = self.applied;
            self.lp.baro(y - b_c - s_c * self.lp.channel.h);
        }
    }
    #[inline]
    fn true_errors(&self, j: usize, truth: &Kinematics, out: &mut [f64]) {
        out[0] = self.lp.channel.h - truth.h;
        out[1] = self.lp.channel.v - truth.v;
        out[2] = self.lp.a - self.accel_bias;
        let s = self.input.states_at(j);
        let mut k = 0;
        if let Some(i) = self.block.bias {
            out[i] = s[k] - self.applied[0];
            k += 1;
        }
        if let Some(i) = self.block.scale {
            out[i] = s[k] - self.applied[1];
        }
    }
}
