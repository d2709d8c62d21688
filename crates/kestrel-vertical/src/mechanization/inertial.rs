//! The free-inertial channel as a [`Navigator`]: the conventional mechanization (eq. 3).
//! Its error states are `[δh, δv]` with `δh = h_INS - h`; feedback subtracts both.

use kestrel_ins::aiding::Kinematics;
use kestrel_ins::channel::VerticalChannel;

use super::{ChannelSlot, Lockstep, Navigator};

/// The free-inertial channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreeInertial {
    /// The channel.
    pub ins: VerticalChannel,
}

impl Navigator for FreeInertial {
    type Slot = ChannelSlot;
    #[inline]
    fn begin_interval(&self, ls: &mut Lockstep) -> ChannelSlot {
        ls.add_channel(self.ins)
    }
    #[inline]
    fn end_interval(&mut self, ls: &Lockstep, slot: ChannelSlot) {
        self.ins = ls.channel(slot);
    }
    #[inline]
    fn kinematics(&self, t: f64) -> Kinematics {
        Kinematics {
            t,
            h: self.ins.h,
            v: self.ins.v,
        }
    }
    #[inline]
    fn operating_point(&self, _: f64) -> f64 {
        // Φ does not depend on h (F1 = 0): any point gives the same step.
        0.0
    }
    #[inline]
    fn resets(&self) -> &[usize] {
        &[0, 1]
    }
    #[inline]
    fn feedback(&mut self, x: &[f64]) {
        self.ins.h -= x[0];
        self.ins.v -= x[1];
    }
    #[inline]
    fn end_epoch(&mut self, _: usize) {}
    #[inline]
    fn true_errors(&self, _: usize, truth: &Kinematics, out: &mut [f64]) {
        out[0] = self.ins.h - truth.h;
        out[1] = self.ins.v - truth.v;
    }
}
