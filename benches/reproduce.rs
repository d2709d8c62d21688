//! The cost of the paper's reproduction: the whole default `kestrel reproduce` simulation
//! (100 runs x 3 trajectories x 6 mechanizations, no file output), one run of one trajectory
//! (all six mechanizations on shared sensor data), and writing the outputs with figures; and
//! one run's INS integrations (the six navigators of the paper's variants over 600 s at
//! 100 Hz), each navigator alone and all together (`mechanization::Lockstep`).
//!
//! Run: `cargo bench --bench reproduce`. Results: `docs/performance.md`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use kestrel::ins::channel::{BaroHold, DampingLoop, VerticalChannel};
use kestrel::ins::gains::{LoopGains, LoopOrder};
use kestrel::sim::output::Replace;
use kestrel::sim::{Experiment, RunRecord, SeedBank};
use kestrel::vertical::Scenario;
use kestrel::vertical::experiment::VerticalExperiment;
use kestrel::vertical::mechanization::Lockstep;
use kestrel::vertical::reproduce::{Overrides, resolve, simulate, write};

fn reproduce(c: &mut Criterion) {
    let resolved = resolve(&Scenario::paper(), &Overrides::default()).expect("paper scenario");
    let mut g = c.benchmark_group("reproduce");
    g.sample_size(10);
    g.bench_function("simulate-100-runs-3-trajectories", |b| {
        b.iter(|| black_box(simulate(&resolved, 0, |_, _, _| {}).expect("runs")))
    });
    g.bench_function("simulate-1-thread", |b| {
        b.iter(|| black_box(simulate(&resolved, 1, |_, _, _| {}).expect("runs")))
    });
    let results = simulate(&resolved, 0, |_, _, _| {}).expect("runs");
    let dir = std::env::temp_dir().join(format!("kestrel-bench-{}", std::process::id()));
    g.bench_function("write-outputs-with-figures", |b| {
        b.iter(|| {
            black_box(
                write(&resolved, &results, &dir, Replace::IfKestrels, true, 0, &[]).expect("write"),
            )
        })
    });
    let _ = std::fs::remove_dir_all(&dir);
    g.finish();

    let x = VerticalExperiment::new(&resolved, 1).expect("trajectory II");
    let layout = x.layout();
    let mut rec = RunRecord::new(&layout);
    c.bench_function("reproduce/one-run-trajectory-2", |b| {
        let mut run = 0u64;
        b.iter(|| {
            run += 1;
            x.run(SeedBank { master: 1, run }, &mut rec).expect("run");
            black_box(rec.error[0])
        })
    });
}

/// The paper's six navigators (two free-inertial channels, four loops) over one run's
/// specific force, in 10-sample filter intervals: each alone, then all together.
fn ins(c: &mut Criterion) {
    let gains = LoopGains::from_time_constant(LoopOrder::Third, 5.0).expect("gains");
    let f: Vec<f64> = (0..60_000)
        .map(|i| 9.80665 + 0.1 * (i as f64 * 0.037).sin())
        .collect();
    let dt = 0.01;
    let channel = VerticalChannel { h: 100.0, v: 1.0 };
    let lp = DampingLoop::new(gains, 100.0, 1.0, 0.0, BaroHold::Error);
    let mut g = c.benchmark_group("ins");
    g.bench_function("six-navigators-alone", |b| {
        b.iter(|| {
            let (mut cs, mut ls) = ([channel; 2], [lp; 4]);
            for c in &mut cs {
                for &fi in &f {
                    c.step(fi, 0.0, 0.0, dt);
                }
            }
            for l in &mut ls {
                for &fi in &f {
                    l.step(fi, dt);
                }
            }
            black_box((cs, ls))
        })
    });
    g.bench_function("six-navigators-together", |b| {
        b.iter(|| {
            let (mut cs, mut ls) = ([channel; 2], [lp; 4]);
            let mut lk = Lockstep::default();
            for interval in f.chunks(10) {
                lk.clear();
                let c_slots = cs.map(|c| lk.add_channel(c));
                let l_slots = ls.map(|l| lk.add_loop(l));
                lk.integrate(interval, dt);
                cs = c_slots.map(|s| lk.channel(s));
                ls = l_slots.map(|s| lk.damping_loop(s));
            }
            black_box((cs, ls))
        })
    });
    g.finish();
}

criterion_group!(benches, reproduce, ins);
criterion_main!(benches);
