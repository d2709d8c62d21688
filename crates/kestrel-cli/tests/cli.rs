//! The `kestrel` binary: bad scenario files exit with code 2, name the field and write
//! nothing; `gains` prints the paper's values; a small run writes every output.

use std::path::{Path, PathBuf};
use std::process::Command;

fn kestrel() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
}

/// `kestrel run SCENARIO --out OUT [extra…]`.
fn run(scenario: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    kestrel()
        .arg("run")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("kestrel-cli-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// The paper's `[[sensor]]` tables with `key = value` set on the sensor `name`.
fn sensors_with(name: &str, key: &str, value: &str) -> String {
    let tables = [
        (
            "baro",
            vec![
                ("kind", "\"baro\""),
                ("rate_hz", "10.0"),
                ("noise_sigma", "3.0"),
                (
                    "bias",
                    "{ model = \"gauss-markov\", tau = 100.0, driving_sigma = 0.01, initial_sigma = 10.0 }",
                ),
                ("scale_sigma", "0.01"),
            ],
        ),
        (
            "gps",
            vec![
                ("kind", "\"gps\""),
                ("rate_hz", "1.0"),
                ("noise_sigma", "15.0"),
            ],
        ),
    ];
    let mut s = String::new();
    for (n, keys) in tables {
        s += &format!("[[sensor]]\nname = \"{n}\"\n");
        for (k, v) in keys {
            let v = if n == name && k == key { value } else { v };
            s += &format!("{k} = {v}\n");
        }
    }
    s
}

#[test]
fn bad_scenarios_exit_2_name_the_field_and_write_nothing() {
    let gps = |key: &str, value: &str| sensors_with("gps", key, value);
    let baro = |key: &str, value: &str| sensors_with("baro", key, value);
    let big_bias =
        "{ model = \"gauss-markov\", tau = 100.0, driving_sigma = 0.01, initial_sigma = 1e200 }";
    let cases = [
        ("unknown-key", "[run]\nrunz = 3\n", "runz"),
        ("wrong-type", &gps("noise_sigma", "\"big\""), "noise_sigma"),
        (
            "negative",
            &baro("noise_sigma", "-3.0"),
            "sensor[0].noise_sigma",
        ),
        ("nan", "[accel]\nnoise_sigma = nan\n", "accel.noise_sigma"),
        (
            "rates",
            "[rates]\nins_hz = 100.0\nfilter_hz = 7.0\n",
            "rates.filter_hz",
        ),
        ("zero-runs", "[run]\nruns = 0\n", "run.runs"),
        // A sigma whose square underflows: R would be 0.
        (
            "gps-underflow",
            &gps("noise_sigma", "1e-300"),
            "sensor[1].noise_sigma",
        ),
        (
            "baro-underflow",
            &baro("noise_sigma", "1e-200"),
            "sensor[0].noise_sigma",
        ),
        ("sigma-overflow", &baro("bias", big_bias), "sensor[0].bias"),
        (
            "initial-overflow",
            "[initial]\nheight_sigma = 1e160\n",
            "initial.height_sigma",
        ),
        // Gains whose discretisation overflows.
        (
            "gains-overflow",
            "[loop]\ngains = [1e100, 1e100, 1e100]\n",
            "loop.gains",
        ),
        (
            "time-constant-overflow",
            "[loop]\ntime_constant = 1e-300\n",
            "loop.time_constant",
        ),
        // Trajectories: an overflowing climb, a NaN height, below the Earth's centre, a name
        // too long to be a file name.
        (
            "accel-overflow",
            "[[trajectory]]\nname = \"x\"\nh0 = 0.0\nsegments = [{ duration = 10.0, accel = 1e300 }]\n",
            "trajectory[0].segments",
        ),
        (
            "h0-nan",
            "[[trajectory]]\nname = \"x\"\nh0 = nan\n",
            "trajectory[0].h0",
        ),
        (
            "below-centre",
            "[[trajectory]]\nname = \"x\"\nh0 = -7e6\n",
            "trajectory[0].segments",
        ),
        (
            "long-name",
            &format!("[[trajectory]]\nname = \"{}\"\nh0 = 0.0\n", "a".repeat(300)),
            "trajectory[0].name",
        ),
        // Runs that cannot fit: more samples than any run can hold, more memory than the
        // machine has (6e9 INS steps per run: 144 GB of truth), more work than a day.
        (
            "duration-overflow",
            "[run]\nduration = 1e300\nwindows = [[0.0, 1.0]]\n",
            "run.duration",
        ),
        (
            "duration-huge",
            "[run]\nduration = 1e12\nwindows = [[0.0, 1.0]]\n",
            "run.duration",
        ),
        ("ins-rate", "[rates]\nins_hz = 1e7\n", "rates.ins_hz"),
        ("too-much-work", "[run]\nruns = 1000000000\n", "run.runs"),
    ];
    for (name, body, field) in cases.iter().map(|(n, b, f)| (*n, b.to_string(), *f)) {
        let dir = tmp(name);
        let file = dir.join("s.toml");
        std::fs::write(&file, body).unwrap();
        let out = dir.join("results");
        let o = run(&file, &out, &[]);
        assert_eq!(o.status.code(), Some(2), "{name}: {o:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(field),
            "{name}: stderr does not name {field}: {err}"
        );
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert_eq!(
            entries(&dir),
            vec!["s.toml".to_string()],
            "{name}: something was written"
        );
    }
    let o = kestrel()
        .args(["run", "/nonexistent/scenario.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let o = kestrel()
        .args(["reproduce", "--runs", "0", "--out", "/nonexistent-dir/x"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("run.runs"));
}

/// Files that are not scenarios: a binary file names the byte where UTF-8 ends, and a huge
/// line does not make a huge message.
#[test]
fn unreadable_scenarios_give_short_exact_messages() {
    let dir = tmp("unreadable");
    let bin = dir.join("bin.toml");
    std::fs::write(&bin, b"[run]\nruns = 3\n\xff\xfe").unwrap();
    let o = kestrel().arg("run").arg(&bin).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    // "[run]\nruns = 3\n" is 15 bytes: the first invalid byte is at position 15.
    assert!(err.contains("position 15"), "{err}");
    let long = dir.join("long.toml");
    std::fs::write(
        &long,
        format!("[run]\nseed = \"{}\"\n", "x".repeat(640_000)),
    )
    .unwrap();
    let o = kestrel().arg("run").arg(&long).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        err.contains("seed") && err.len() < 2000,
        "{} bytes",
        err.len()
    );
}

/// No input makes a command panic or hang: extreme gains end in bounded time with exit 2,
/// a full standard output is exit 1, a closed one a quiet exit 0, and the thread count is
/// bounded.
#[test]
fn extreme_arguments_and_closed_streams_end_cleanly() {
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    for args in [
        vec!["gains", "--time-constant", "1e-300"],
        vec!["gains", "--time-constant", "-5"],
        vec!["gains", "--poles=-1e300,-1e300,-1e300"],
        vec!["gains", "--poles=-1e300,-1,-1"],
        vec!["reproduce", "--threads", "5000"],
        vec!["reproduce", "--threads", "18446744073709551615"],
    ] {
        let start = Instant::now();
        let o = kestrel().args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "{args:?} took {:?}",
            start.elapsed()
        );
    }
    // Poles that are extreme but resolvable are printed.
    let o = kestrel()
        .args(["gains", "--poles=-1e100,-1e100,-1e100"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    if let Ok(full) = std::fs::File::create("/dev/full") {
        for args in [vec!["scenario"], vec!["gains", "--time-constant", "5"]] {
            let o = kestrel()
                .args(&args)
                .stdout(full.try_clone().unwrap())
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
            assert!(err.contains("No space left"), "{args:?}: {err}");
        }
    }
    // A reader that closes the pipe at once: the writer ends quietly.
    let mut child = kestrel()
        .arg("scenario")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn gains_prints_the_papers_values() {
    let o = kestrel()
        .args(["gains", "--time-constant", "5"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        s.contains("K1 = 0.600000000")
            && s.contains("K2 = 0.120003")
            && s.contains("K3 = 0.008000000"),
        "{s}"
    );
    let o = kestrel()
        .args(["gains", "--poles=-0.3+0.2i,-0.3-0.2i,-0.1"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{o:?}");
    let o = kestrel()
        .args(["gains", "--poles=0.1,-0.2,-0.3"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let o = kestrel().args(["gains"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn a_small_run_writes_every_output() {
    let dir = tmp("small");
    let file = dir.join("s.toml");
    std::fs::write(
        &file,
        "[run]\nruns = 4\nduration = 60.0\nwindows = [[0.0, 30.0], [30.0, 60.0]]\n\n[[trajectory]]\npreset = \"paper-3\"\n\n[[trajectory]]\nname = \"hop\"\nh0 = 500.0\nsegments = [{ duration = 5.0, accel = 1.0 }, { duration = 5.0, accel = -1.0 }]\n",
    )
    .unwrap();
    let out = dir.join("results");
    let o = run(&file, &out, &[]);
    assert!(o.status.success(), "{o:?}");
    for f in [
        "summary.md",
        "summary.json",
        "scenario.toml",
        "trajectory-3.csv",
        "hop.csv",
        "figures/hop-altitude-feedforward.png",
        "figures/hop-trajectory.svg",
    ] {
        let p = out.join(f);
        assert!(
            p.metadata().map(|m| m.len() > 100).unwrap_or(false),
            "{f} missing or empty"
        );
    }
    // Each variant's filter, with its sensors and its named states.
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let v = &json["variants"][0];
    assert_eq!(v["name"], "conventional-feedback");
    assert_eq!(v["sensors"], serde_json::json!(["baro", "gps"]));
    assert_eq!(
        v["states"],
        serde_json::json!(["δh", "δv", "baro.bias", "baro.scale"])
    );
    assert_eq!(json["variants"][5]["states"], serde_json::json!([]));
    // The summary states the loop the proposed filter models (the defaults here).
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        md.contains("holds the baro error") && md.contains("by the paper's eq. 7"),
        "{md}"
    );
    // The written scenario reproduces the run.
    let again = dir.join("again");
    let o = run(&out.join("scenario.toml"), &again, &["--no-plots"]);
    assert!(o.status.success(), "{o:?}");
    assert_eq!(
        std::fs::read(out.join("hop.csv")).unwrap(),
        std::fs::read(again.join("hop.csv")).unwrap()
    );
    // Only the two result directories and the scenario: no staging leftovers.
    assert_eq!(
        entries(&dir),
        vec![
            "again".to_string(),
            "results".to_string(),
            "s.toml".to_string()
        ]
    );
}

/// `kestrel sweep`: a 2 × 2 grid writes one summary per point, the combined table, CSV, JSON
/// and a figure per trajectory, channel, window and value of the second key; a bad key exits 2,
/// names it and writes nothing.
#[test]
fn a_small_sweep_writes_every_point_and_the_combined_outputs() {
    let dir = tmp("sweep");
    let file = dir.join("s.toml");
    std::fs::write(
        &file,
        "[run]\nruns = 4\nduration = 20.0\nwindows = [[0.0, 10.0], [10.0, 20.0]]\n[[trajectory]]\npreset = \"paper-1\"\n",
    )
    .unwrap();
    let out = dir.join("sweep");
    let o = kestrel()
        .arg("sweep")
        .arg(&file)
        .args([
            "--set",
            "sensor.baro.noise_sigma=1,10",
            "--set",
            "run.form=joseph,ud",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let md = std::fs::read_to_string(out.join("sweep.md")).unwrap();
    assert!(
        md.contains("| sensor.baro.noise_sigma | run.form |"),
        "{md}"
    );
    assert!(md.contains("| 10 | ud |"), "{md}");
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    // Header, then 4 points × 6 variants × 2 channels × 2 windows.
    assert_eq!(csv.lines().count(), 1 + 4 * 6 * 2 * 2);
    for i in 0..4 {
        assert!(out.join(format!("points/point-{i}/summary.md")).is_file());
    }
    let figures = entries(&out.join("figures"));
    // Per channel, window and value of run.form: the RMS and the paired difference from
    // point 0, each as PNG and SVG.
    assert_eq!(figures.len(), 2 * 2 * 2 * 2 * 2, "{figures:?}");
    assert!(figures.contains(&"sweep-trajectory-1-altitude-window-1-at-1.png".to_string()));
    assert!(
        figures.contains(&"sweep-trajectory-1-altitude-window-1-at-1-difference.png".to_string())
    );
    let bad = dir.join("bad");
    let o = kestrel()
        .arg("sweep")
        .arg(&file)
        .args(["--set", "sensor.sonar.noise_sigma=1"])
        .arg("--out")
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    assert!(String::from_utf8_lossy(&o.stderr).contains("sonar"));
    assert!(!bad.exists());
}

/// All files under `dir`, relative path to bytes.
fn tree(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// `run --shard K/N` in separate processes, then `merge`: every output file byte-identical to
/// one machine's `run`; merging refuses a missing or doubled shard, another seed, another shard
/// count or a damaged partial, naming it, and writes nothing.
#[test]
fn shards_run_as_separate_processes_merge_to_the_single_machine_bytes() {
    let dir = tmp("shards");
    let file = dir.join("s.toml");
    // 37 runs: blocks of 2 runs (19 blocks, the last of one run) split unevenly over 4 shards.
    std::fs::write(
        &file,
        "[run]\nruns = 37\nduration = 30.0\nwindows = [[0.0, 10.0], [10.0, 30.0]]\n",
    )
    .unwrap();
    let single = dir.join("single");
    let o = run(&file, &single, &["--no-plots"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let shard = |k: usize, n: usize, seed: &str| {
        let out = dir.join(format!("part-{k}-{n}-{seed}"));
        let o = run(
            &file,
            &out,
            &["--shard", &format!("{k}/{n}"), "--seed", seed],
        );
        assert_eq!(o.status.code(), Some(0), "{o:?}");
        out
    };
    // The scenario's seed is 2004: pass it explicitly, as a job array would.
    let parts: Vec<PathBuf> = (0..4).map(|k| shard(k, 4, "2004")).collect();
    let merge = |parts: &[&Path], out: &Path| {
        kestrel()
            .arg("merge")
            .args(parts)
            .arg("--out")
            .arg(out)
            .arg("--no-plots")
            .output()
            .unwrap()
    };
    let merged = dir.join("merged");
    let all: Vec<&Path> = parts.iter().map(PathBuf::as_path).collect();
    let o = merge(&all, &merged);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let (a, b) = (tree(&single), tree(&merged));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (k, v) in &a {
        assert!(v == &b[k], "{k} differs");
    }
    // Refusals, each naming what is wrong, each writing nothing.
    let other_seed = shard(3, 4, "7");
    let other_count = shard(0, 3, "2004");
    let damaged = dir.join("damaged.kestrel");
    let mut bytes = std::fs::read(parts[1].join("partial-1-of-4.kestrel")).unwrap();
    bytes.truncate(bytes.len() / 2);
    std::fs::write(&damaged, bytes).unwrap();
    let cases: Vec<(Vec<&Path>, &str)> = vec![
        (vec![&parts[0], &parts[1], &parts[3]], "missing shards 2/4"),
        (
            vec![&parts[0], &parts[1], &parts[2], &parts[3], &parts[2]],
            "shards given twice 2/4",
        ),
        (
            vec![&parts[0], &parts[1], &parts[2], &other_seed],
            "different scenarios: `seed = 2004` against `seed = 7` in [run]",
        ),
        (
            vec![&parts[0], &parts[1], &parts[2], &other_count],
            "shards",
        ),
        (vec![&parts[0], &damaged], "truncated"),
    ];
    for (i, (ps, says)) in cases.iter().enumerate() {
        let out = dir.join(format!("refused-{i}"));
        let o = merge(ps, &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{says}: {err}");
        assert!(err.contains(says), "{says}: {err}");
        assert!(!out.exists());
    }
    assert!(
        run(&file, &dir.join("x"), &["--shard", "4/4"])
            .status
            .code()
            == Some(2)
    );
}
