//! Physical constants of the vertical channel.
//!
//! | symbol | value | source |
//! |---|---|---|
//! | `g0` | 9.80665 m/s² | standard gravity (CGPM 1901) |
//! | `R` | 6 378 137 m | WGS-84 semi-major axis |
//! | `ω_s² = g0 / R` | 1.5375e-6 s⁻² | Schuler frequency squared (period 84.4 min) |
//!
//! Gravity above the reference surface falls with the inverse square of the radius,
//! `g(h) = g0 (R / (R + h))²`, so `∂g/∂h = -2 g0 / R = -2 ω_s²` at `h = 0`: the positive
//! feedback `+2 ω_s² δh` that makes the free-inertial vertical channel diverge with the time
//! constant `1/(√2 ω_s) ≈ 570 s` (Siouris 1993, §4.3).

/// Standard gravity, m/s².
pub const G0: f64 = 9.80665;

/// Earth radius used for the gravity model (WGS-84 semi-major axis), m.
pub const EARTH_RADIUS: f64 = 6_378_137.0;

/// Schuler frequency squared `ω_s² = g0 / R`, s⁻².
pub const SCHULER_W2: f64 = G0 / EARTH_RADIUS;

/// Magnitude of gravity at height `h` above the reference surface: `g0 (R / (R + h))²`.
#[inline]
pub fn gravity(h: f64) -> f64 {
    let r = EARTH_RADIUS / (EARTH_RADIUS + h);
    G0 * r * r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gravity_gradient_is_two_schuler_squared() {
        // Central difference over ±1 m: truncation error O(h²) ~ g''·1 m² ≈ 3 g0/R² = 7e-13,
        // rounding 2 ε g0 / 2 m ≈ 1e-15; tolerance 1e-12 relative to 2ω_s² = 3e-6 → 3e-18 abs.
        let d = (gravity(1.0) - gravity(-1.0)) / 2.0;
        assert!((d + 2.0 * SCHULER_W2).abs() < 1e-12);
        assert!((SCHULER_W2 - 1.5375e-6).abs() < 1e-10);
    }
}
