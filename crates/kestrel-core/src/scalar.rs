//! The scalar type every kernel is generic over.
//!
//! [`Scalar`] is a trait alias for `nalgebra::RealField + num_traits::Float + Copy`, so the same
//! filter code runs in `f32` and `f64`. Both super-traits define `sqrt`, `abs`, `max` and friends;
//! to avoid ambiguity the crates call the `num_traits::Float` versions explicitly
//! (`Float::sqrt(x)`), and convert constants with [`c`].

use nalgebra::RealField;
use num_traits::Float;

/// A real floating-point scalar usable by every kestrel kernel (`f32`, `f64`).
pub trait Scalar: RealField + Float + Copy + Send + Sync + 'static {}

impl<T> Scalar for T where T: RealField + Float + Copy + Send + Sync + 'static {}

/// Converts an `f64` constant into the scalar type `T` (exact for `f64`, rounded for `f32`).
#[inline]
pub fn c<T: Scalar>(x: f64) -> T {
    nalgebra::convert::<f64, T>(x)
}

/// Converts a scalar to `f64` (exact for both `f32` and `f64`).
#[inline]
pub fn to_f64<T: Scalar>(x: T) -> f64 {
    // `Float::to_f64` cannot fail for f32/f64; NaN maps to NaN.
    num_traits::ToPrimitive::to_f64(&x).unwrap_or(f64::NAN)
}

/// Machine epsilon of `T` (the gap between 1 and the next representable number).
#[inline]
pub fn eps<T: Scalar>() -> T {
    <T as Float>::epsilon()
}
