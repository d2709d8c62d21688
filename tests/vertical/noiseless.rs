//! With every noise and initial error zero, every variant's error is zero to rounding.

use kestrel::sim::{Experiment, RunRecord, SeedBank};
use kestrel::vertical::Scenario;
use kestrel::vertical::experiment::VerticalExperiment;

#[test]
fn every_variant_is_exact_without_noise() {
    let resolved = Scenario::paper().resolve().unwrap();
    for t in 0..resolved.trajectories.len() {
        let mut x = VerticalExperiment::new(&resolved, t).unwrap();
        x.noisy = false;
        let layout = x.layout();
        let mut rec = RunRecord::new(&layout);
        x.run(SeedBank { master: 1, run: 0 }, &mut rec).unwrap();
        // Rounding bound. The simulated IMU gives f = a + g(h_T); the INS forms (f - g(h)) = a
        // up to ε(|a| + g) per step, so over K = 60 000 steps δV <= K ε (|a|max + g) ≈ 7e-10
        // m/s, and δh <= δV T + K ε h_max ≈ 4.8e-7 m; the free-inertial instability amplifies
        // by at most cosh(T/570 s) < 2 over T = 600 s. Tolerances: 1e-6 m and 2e-9 m/s.
        let (tol_h, tol_v) = (1e-6, 2e-9);
        let e = layout.epochs();
        for (v, name) in layout.variants.iter().enumerate() {
            let h = &rec.error[(v * 2) * e..(v * 2 + 1) * e];
            let vel = &rec.error[(v * 2 + 1) * e..(v * 2 + 2) * e];
            let hmax = h.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let vmax = vel.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            assert!(
                hmax <= tol_h,
                "{}/{name}: altitude error {hmax:e}",
                x.trajectory.name
            );
            assert!(
                vmax <= tol_v,
                "{}/{name}: velocity error {vmax:e}",
                x.trajectory.name
            );
        }
    }
}
