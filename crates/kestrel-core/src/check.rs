//! The parameter checks every kestrel crate shares. Each returns the value or the reason it is
//! refused; the caller wraps the reason in its own typed error, naming the parameter (a
//! scenario field, a model parameter).

/// Finite and `> 0`.
///
/// # Errors
///
/// The reason, for a value that is not.
pub fn positive(v: f64) -> Result<f64, &'static str> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err("must be finite and > 0")
    }
}

/// Finite and `>= 0`.
///
/// # Errors
///
/// The reason, for a value that is not.
pub fn non_negative(v: f64) -> Result<f64, &'static str> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err("must be finite and >= 0")
    }
}

/// A standard deviation that may be zero: [`non_negative`], with a finite square (models use
/// `σ²`).
///
/// # Errors
///
/// The reason, for a value that is not.
pub fn sigma(v: f64) -> Result<f64, &'static str> {
    non_negative(v)?;
    if (v * v).is_finite() {
        Ok(v)
    } else {
        Err("is so large that its square overflows")
    }
}

/// A standard deviation a filter divides by: [`sigma`], and a square that is a positive normal
/// number (a `σ` of `1e-300` squares to zero).
///
/// # Errors
///
/// The reason, for a value that is not.
pub fn positive_sigma(v: f64) -> Result<f64, &'static str> {
    sigma(v)?;
    if v * v >= f64::MIN_POSITIVE {
        Ok(v)
    } else {
        Err("must be > 0 with a square that does not underflow (at least 1.5e-154)")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_boundaries() {
        assert!(positive(0.0).is_err() && positive(f64::NAN).is_err() && positive(1e-300).is_ok());
        assert!(non_negative(-0.0).is_ok() && non_negative(-1e-300).is_err());
        assert!(sigma(1e154).is_ok() && sigma(1e155).is_err() && sigma(0.0).is_ok());
        assert!(positive_sigma(1.5e-154).is_ok() && positive_sigma(1e-154).is_err());
        assert!(positive_sigma(0.0).is_err() && positive_sigma(f64::INFINITY).is_err());
    }
}
