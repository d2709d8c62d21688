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

#[test]
fn bad_scenarios_exit_2_name_the_field_and_write_nothing() {
    let cases = [
        ("unknown-key", "[run]\nrunz = 3\n", "runz"),
        (
            "wrong-type",
            "[gps]\nnoise_sigma = \"big\"\n",
            "noise_sigma",
        ),
        (
            "negative",
            "[baro]\nnoise_sigma = -3.0\n",
            "baro.noise_sigma",
        ),
        ("nan", "[accel]\nnoise_sigma = nan\n", "accel.noise_sigma"),
        (
            "rates",
            "[rates]\nins_hz = 100.0\nbaro_hz = 7.0\n",
            "rates.baro_hz",
        ),
        ("zero-runs", "[run]\nruns = 0\n", "run.runs"),
    ];
    for (name, body, field) in cases {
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
