//! The INS integrations of one run's navigators, done together.
//!
//! Every variant of a run integrates the same specific-force samples `f_i` over each filter
//! interval, by the steps of [`kestrel_ins::channel`]: the free-inertial channel,
//!
//! ```text
//!   a_i = f_i - g(h_i) + u_v,   h_{i+1} = h_i + (v_i + u_h) Δt + a_i Δt²/2,   v_{i+1} = v_i + a_i Δt
//! ```
//!
//! with `g(h) = g0 (R / (R + h))²` and `u_h = u_v = 0`, and the damping loop of the paper's
//! eq. 1, whose corrections are `u_h = -K1 e`, `u_v = -K2 e - a` and `a ← a + K3 e Δt` for its
//! held baro error `e`. Each navigator's steps form
//! one serial dependency chain through the division in `g(h)`, so one navigator alone keeps
//! the processor waiting on that division. [`Lockstep`] steps all of them sample by sample,
//! so that the independent chains overlap; each navigator performs exactly the operations it
//! would alone, in the same order, and its state is the same to the bit.

use kestrel_ins::channel::{DampingLoop, VerticalChannel};

/// The INS states of several navigators over one filter interval (see the module
/// documentation): each loads its state ([`Lockstep::add_channel`],
/// [`Lockstep::add_loop`]), [`Lockstep::integrate`] steps them all, and each takes its state
/// back by the slot it was given.
#[derive(Debug, Default)]
pub struct Lockstep {
    channels: Vec<VerticalChannel>,
    loops: Vec<DampingLoop>,
}

/// Where a free-inertial channel sits in a [`Lockstep`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ChannelSlot(usize);

/// Where a damping loop sits in a [`Lockstep`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LoopSlot(usize);

impl Lockstep {
    /// Empties it for the next interval (the slots given before are then void).
    pub fn clear(&mut self) {
        self.channels.clear();
        self.loops.clear();
    }

    /// Adds a free-inertial channel.
    pub fn add_channel(&mut self, c: VerticalChannel) -> ChannelSlot {
        self.channels.push(c);
        ChannelSlot(self.channels.len() - 1)
    }

    /// Adds a damping loop.
    pub fn add_loop(&mut self, l: DampingLoop) -> LoopSlot {
        self.loops.push(l);
        LoopSlot(self.loops.len() - 1)
    }

    /// The channel in `slot`.
    pub fn channel(&self, slot: ChannelSlot) -> VerticalChannel {
        self.channels[slot.0]
    }

    /// The loop in `slot`.
    pub fn damping_loop(&self, slot: LoopSlot) -> DampingLoop {
        self.loops[slot.0]
    }

    /// Steps every navigator through the samples `f`, each over `dt`.
    pub fn integrate(&mut self, f: &[f64], dt: f64) {
        for &fi in f {
            for c in &mut self.channels {
                c.step(fi, 0.0, 0.0, dt);
            }
            for l in &mut self.loops {
                l.step(fi, dt);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kestrel_ins::channel::BaroHold;
    use kestrel_ins::gains::{LoopGains, LoopOrder};

    /// Stepped together, every navigator ends where it ends alone, to the bit.
    #[test]
    fn together_every_navigator_ends_where_it_ends_alone() {
        let gains = LoopGains::from_time_constant(LoopOrder::Third, 5.0).expect("gains");
        let f: Vec<f64> = (0..1000)
            .map(|i| 9.80665 + (i as f64 * 0.037).sin())
            .collect();
        let dt = 0.01;
        let channels = [
            VerticalChannel { h: 100.0, v: 1.0 },
            VerticalChannel { h: -3.0, v: 0.0 },
        ];
        let mut loops = [
            DampingLoop::new(gains, 100.0, 1.0, 0.01, BaroHold::Error),
            DampingLoop::new(gains, 50.0, -2.0, 0.0, BaroHold::Measurement),
        ];
        loops[0].baro(97.0);
        loops[1].baro(53.0);
        let mut ls = Lockstep::default();
        let cs = channels.map(|c| ls.add_channel(c));
        let lsl = loops.map(|l| ls.add_loop(l));
        ls.integrate(&f, dt);
        for (c, s) in channels.iter().zip(cs) {
            let mut alone = *c;
            for &fi in &f {
                alone.step(fi, 0.0, 0.0, dt);
            }
            let together = ls.channel(s);
            assert_eq!(alone.h.to_bits(), together.h.to_bits());
            assert_eq!(alone.v.to_bits(), together.v.to_bits());
        }
        for (l, s) in loops.iter().zip(lsl) {
            let mut alone = *l;
            for &fi in &f {
                alone.step(fi, dt);
            }
            let together = ls.damping_loop(s);
            assert_eq!(alone.channel.h.to_bits(), together.channel.h.to_bits());
            assert_eq!(alone.channel.v.to_bits(), together.channel.v.to_bits());
            assert_eq!(alone.a.to_bits(), together.a.to_bits());
            assert_ne!(alone.a.to_bits(), l.a.to_bits(), "the loop moved");
        }
    }
}
