//! Compare the numerical forms on Grewal & Andrews' ill-conditioned measurement update.
//!
//! `P0 = I3`, `H = [[1,1,1],[1,1,1+δ]]`, `R = δ² I2`: as `δ → 0` the two measurements become
//! nearly identical and nearly noise-free, and `S = H P H^T + R` becomes numerically singular.
//! For each δ, scalar type and form, this prints what the update did and what the filter says
//! about it:
//!
//! - the typed error of a refused update, or `accepted`;
//! - the health verdict (`ok`, `degraded`, `failing`) the filter reports for the result;
//! - whether the covariance the form represents is positive semi-definite: a covariance
//!   form's stored `P` decided in double-double (`is_psd_exact`), a UD form's `D ≥ 0`; the
//!   square-root and information forms represent `S S^T` and `(R^T R)^{-1}`, PSD by
//!   construction;
//! - `e_P = ‖P⁺ - P_exact‖_F / ‖P_exact‖_F` against the exact posterior of the inputs as
//!   rounded to the scalar type (exact rational arithmetic), so that it is the form's error
//!   alone, not the rounding of `1 + δ` and `δ²`.
//!
//! What to read: an accepted result more than a few digits wrong is never `ok`.
//!
//! Run: `cargo run --release --example 02_forms_ill_conditioned`

use kestrel::core::Scalar;
use kestrel::core::linalg::is_psd_exact;
use kestrel::prelude::*;
use kestrel_testkit::reference::{GrewalAndrews, rel_frobenius};
use nalgebra::{SVector, Vector2};

/// Whether the represented covariance is positive semi-definite (see the module docs).
fn represented_psd<T: Scalar>(f: &AnyFilter<T, 3>) -> &'static str {
    match f {
        AnyFilter::Covariance(k) if is_psd_exact(k.factors().p()) => "yes",
        AnyFilter::Ud(k) if k.factors().d().iter().all(|&d| d >= T::zero()) => "yes (D ≥ 0)",
        AnyFilter::Covariance(_) | AnyFilter::Ud(_) => "**no**",
        _ => "yes (factored)",
    }
}

fn run<T: Scalar>(label: &str, delta: f64) {
    let (p0, sensor) = GrewalAndrews::problem::<T>(delta);
    let exact = GrewalAndrews::exact_posterior_rounded::<T>(delta);
    let z = Vector2::new(T::one(), T::one());
    for form in FormKind::ALL {
        let modes: &[UpdateMode] = match form {
            FormKind::Conventional | FormKind::Joseph => {
                &[UpdateMode::Batch, UpdateMode::Sequential]
            }
            _ => &[UpdateMode::Sequential],
        };
        for &mode in modes {
            let mut f =
                AnyFilter::<T, 3>::new(form, SVector::zeros(), p0, mode).expect("valid prior");
            let name = format!(
                "{}/{}",
                form.id(),
                if mode == UpdateMode::Batch {
                    "batch"
                } else {
                    "seq"
                }
            );
            match f.update(&sensor, &(), &z, None) {
                Err(e) => println!("| {label} | {delta:.0e} | {name:<18} | refused: {e} | | | |"),
                Ok(_) => {
                    let verdict = format!("{:?}", f.health().verdict).to_lowercase();
                    let rel = rel_frobenius(&f.covariance(), &exact);
                    println!(
                        "| {label} | {delta:.0e} | {name:<18} | accepted | {verdict} | {} | {rel:.2e} |",
                        represented_psd(&f)
                    );
                }
            }
        }
    }
}

fn main() {
    println!("| type | δ | form | update | verdict | represented P PSD? | e_P |");
    println!("|---|---|---|---|---|---|---|");
    for delta in [1e-2, 1e-3, 1e-4, 1e-6, 1e-9] {
        run::<f64>("f64", delta);
    }
    for delta in [1e-1, 1e-2, 3e-3, 1e-3, 1e-4] {
        run::<f32>("f32", delta);
    }
}
