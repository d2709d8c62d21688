//! A scalar random walk observed with noise: the smallest complete use of kestrel.
//!
//! Model `ẋ = w`, `E[w w] = q`, measured every `Δt` with variance `r`. The discrete Riccati
//! recursion has the closed-form steady state `P⁻ = (Q + sqrt(Q² + 4Qr))/2`, `Q = qΔt`; this
//! example runs every numerical form on simulated data and prints the steady-state `P⁺` each
//! reaches next to the closed form, and the time-averaged NIS (≈ 1 for a consistent filter).
//!
//! Run: `cargo run --release --example 01_random_walk`

use kestrel::core::noise::{RandomWalk as Walk, ScalarProcess, white};
use kestrel::prelude::*;
use kestrel_testkit::reference::RandomWalk;
use nalgebra::{Matrix1, Vector1};
use rand::SeedableRng;

fn main() {
    let rw = RandomWalk {
        q: 0.5,
        r: 4.0,
        dt: 0.1,
    };
    let step = VanLoan
        .discretise_model(&rw.model::<f64>(), &(), rw.dt)
        .expect("valid model")
        .step;
    let (_, p_plus) = rw.steady_state();
    let truth = Walk::new(rw.q).expect("q >= 0");
    println!("closed-form steady state P+ = {p_plus:.12}");
    println!("| form | P+ after 2000 steps | relative difference | mean NIS |");
    println!("|---|---|---|---|");
    for form in FormKind::ALL {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut x = 0.0;
        let mut kf = AnyFilter::new(
            form,
            Vector1::new(0.0),
            Matrix1::new(100.0),
            UpdateMode::Batch,
        )
        .expect("valid prior");
        let mut nis = 0.0;
        let n = 2000;
        for _ in 0..n {
            x = truth.step(x, rw.dt, &mut rng);
            kf.predict(&step).expect("finite step");
            let z = Vector1::new(x + white(rw.r.sqrt(), &mut rng));
            nis += kf
                .update(&rw.sensor::<f64>(), &(), &z, None)
                .expect("update")
                .innovation()
                .nis;
        }
        let p = kf.covariance()[(0, 0)];
        println!(
            "| {} | {p:.12} | {:.1e} | {:.3} |",
            form.id(),
            (p - p_plus).abs() / p_plus,
            nis / n as f64
        );
    }
}
