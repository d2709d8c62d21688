//! Mechanizations: the navigator a filter corrects ([`Navigator`]: the free-inertial channel
//! or the baro-inertial loop) and the error-state model assembled from it and the sensors'
//! blocks ([`Assembled`]).
//!
//! One epoch `t_j` of a filtered variant, whatever the navigator (the loop of
//! [`crate::experiment`]):
//!
//! 1. `j > 0`: the operating point `h_op` of `Φ(h)` is taken, the navigator integrates the
//!    interval's specific force (every variant's navigator together, [`Lockstep`]), the
//!    filter predicts with `Φ(h_op)`, `Q_d`;
//! 2. each measured sensor with a reading at `t_j`, in the variant's order: the scalar update
//!    `m = q(nav) - y`, `H` from [`kestrel_ins::aiding::row`] (gated if the variant has a
//!    gate);
//! 3. feedback compensation, if any update was applied: the navigator's reset states are
//!    estimated, zeroed in the filter and subtracted in the navigator;
//! 4. the navigator ends the epoch (the loop takes its barometer sample);
//! 5. the output is the navigator's `h`, `v` minus the filter's `δh`, `δv`.
//!
//! The filter is const-generic in its dimension: the assembled dimension is matched to one of
//! the sizes compiled, `2..=MAX_STATES` ([`with_states!`](crate::with_states)).

mod assembly;
mod damping;
mod inertial;
mod lockstep;

pub use assembly::{Assembled, BlockAt, CorePrior, Fixed};
pub use damping::LoopNavigator;
pub use inertial::FreeInertial;
pub use lockstep::{ChannelSlot, Lockstep, LoopSlot};

use kestrel_ins::aiding::Kinematics;

/// The largest assembled state the filters are compiled for.
pub const MAX_STATES: usize = 8;

/// Runs `$body` with the const `$N` bound to the runtime dimension `$n` (one of the compiled
/// sizes `2..=MAX_STATES`), or evaluates `$none` for any other.
#[macro_export]
#[doc(hidden)]
macro_rules! with_states {
    ($n:expr, |$N:ident| $body:expr, $none:expr) => {
        match $n {
            2 => {
                const $N: usize = 2;
                $body
            }
            3 => {
                const $N: usize = 3;
                $body
            }
            4 => {
                const $N: usize = 4;
                $body
            }
            5 => {
                const $N: usize = 5;
                $body
            }
            6 => {
                const $N: usize = 6;
                $body
            }
            7 => {
                const $N: usize = 7;
                $body
            }
            8 => {
                const $N: usize = 8;
                $body
            }
            _ => $none,
        }
    };
}
pub(crate) use with_states;

/// A navigation system whose errors a filter estimates: its INS integrates the specific force
/// (in a [`Lockstep`], with the run's other navigators), it gives the solution the sensors are
/// predicted at, and it takes the filter's corrections.
pub trait Navigator {
    /// Where its INS sits in a [`Lockstep`].
    type Slot: Copy + Default;
    /// Before a filter interval: loads its INS into `ls`, which integrates it.
    fn begin_interval(&self, ls: &mut Lockstep) -> Self::Slot;
    /// After the interval: takes its integrated INS back from `slot` of `ls`.
    fn end_interval(&mut self, ls: &Lockstep, slot: Self::Slot);
    /// The navigation solution at time `t`.
    fn kinematics(&self, t: f64) -> Kinematics;
    /// The height at which the next interval's `Φ(h)` is evaluated, given the filter's
    /// current `δh` estimate.
    fn operating_point(&self, dh: f64) -> f64;
    /// The states feedback compensation estimates, zeroes and applies (assembled indices).
    fn resets(&self) -> &[usize];
    /// Applies the estimates `x` (indexed like the assembled state) of [`Navigator::resets`].
    fn feedback(&mut self, x: &[f64]);
    /// Ends epoch `j`, after its updates and feedback.
    fn end_epoch(&mut self, j: usize);
    /// Writes the true value of the navigator's own error states (its core and, for the
    /// loop, its input barometer's block) at epoch `j`, the truth being `truth`.
    fn true_errors(&self, j: usize, truth: &Kinematics, out: &mut [f64]);
}
