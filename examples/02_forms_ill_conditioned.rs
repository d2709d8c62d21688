//! Compare the numerical forms on Grewal & Andrews' ill-conditioned measurement update.
//!
//! `P0 = I3`, `H = [[1,1,1],[1,1,1+δ]]`, `R = δ² I2`: as `δ → 0` the two measurements become
//! nearly identical and nearly noise-free, and `S = H P H^T + R` becomes numerically singular.
//! For each δ, scalar type and form, this prints what the update did: the typed error, or the
//! smallest eigenvalue of the posterior and its relative (Frobenius) distance from the exact
//! posterior.
//!
//! Run: `cargo run --release --example 02_forms_ill_conditioned`

use kestrel::core::Scalar;
use kestrel::core::linalg::min_eigenvalue;
use kestrel::prelude::*;
use kestrel_testkit::reference::{GrewalAndrews, rel_frobenius};
use nalgebra::{SVector, Vector2};

fn run<T: Scalar>(label: &str, delta: f64) {
    let (p0, sensor) = GrewalAndrews::problem::<T>(delta);
    let exact = GrewalAndrews::exact_posterior(delta);
    let z = Vector2::new(T::one(), T::one());
    for (form, mode) in [
        (FormKind::Conventional, UpdateMode::Batch),
        (FormKind::Joseph, UpdateMode::Batch),
        (FormKind::Conventional, UpdateMode::Sequential),
        (FormKind::Joseph, UpdateMode::Sequential),
        (FormKind::Ud, UpdateMode::Sequential),
        (FormKind::SquareRoot, UpdateMode::Sequential),
    ] {
        let mut f = AnyFilter::<T, 3>::new(form, SVector::zeros(), p0, mode).expect("valid prior");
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
            Err(e) => println!("| {label} | {delta:.0e} | {name:<18} | error: {e} | | |"),
            Ok(_) => {
                let p = f.covariance();
                let lmin = kestrel::core::scalar::to_f64(min_eigenvalue(&p));
                let rel = rel_frobenius(&p, &exact);
                let psd = if lmin >= 0.0 { "yes" } else { "**no**" };
                println!(
                    "| {label} | {delta:.0e} | {name:<18} | ok | {lmin:+.2e} ({psd}) | {rel:.2e} |"
                );
            }
        }
    }
}

fn main() {
    println!("| type | δ | form | update | λ_min(P⁺) (PSD?) | ‖P⁺ - P_exact‖/‖P_exact‖ |");
    println!("|---|---|---|---|---|---|");
    for delta in [1e-2, 1e-3, 1e-4, 1e-6, 1e-9] {
        run::<f64>("f64", delta);
    }
    for delta in [1e-1, 1e-2, 3e-3, 1e-3, 1e-4] {
        run::<f32>("f32", delta);
    }
}
