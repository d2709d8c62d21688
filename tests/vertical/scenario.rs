//! Scenario files: the shipped default parses and equals the built-in defaults; every bad
//! input is a clear error naming the field.

use kestrel::ins::sensors::{Barometer, Gps};
use kestrel::vertical::scenario::{PAPER_TOML, Scenario};

use super::sensors_with;

#[test]
fn shipped_scenario_is_the_default() {
    let parsed = Scenario::from_toml(PAPER_TOML).unwrap();
    assert_eq!(parsed, Scenario::default());
    let r = parsed.resolve().unwrap();
    assert_eq!((r.ins_per_baro, r.baro_epochs), (10, 6000));
    // The file declares the paper's sensors and variants; they are the paper's.
    let p = r.paper.expect("the paper's sensors");
    assert_eq!((p.baro, p.gps), (Barometer::paper(), Gps::paper()));
    assert_eq!(p.gps_schedule, (0, 10));
    assert!(r.variants.iter().all(|v| v.preset.is_some()));
    assert_eq!(r.trajectories.len(), 3);
    // An empty file is the default scenario too (every key is optional).
    assert_eq!(Scenario::from_toml("").unwrap(), Scenario::default());
}

fn err(toml: &str) -> String {
    match Scenario::from_toml(toml).and_then(|s| s.resolve().map(|_| ())) {
        Ok(()) => panic!("accepted: {toml}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_inputs_name_their_field() {
    let gm = |tau: &str| {
        format!(
            "{{ model = \"gauss-markov\", tau = {tau}, driving_sigma = 0.01, initial_sigma = 10.0 }}"
        )
    };
    let owned: Vec<(String, &str)> = vec![
        (sensors_with("gps", "first", "-1.0"), "sensor[1].first"),
        (sensors_with("gps", "first", "0.05"), "sensor[1].first"),
        (sensors_with("gps", "first", "601.0"), "sensor[1].first"),
        (sensors_with("gps", "first", "nan"), "sensor[1].first"),
        (
            sensors_with("baro", "noise_sigma", "\"three\""),
            "noise_sigma",
        ),
        (
            sensors_with("gps", "noise_sigma", "-15.0"),
            "sensor[1].noise_sigma",
        ),
        (
            sensors_with("baro", "scale_sigma", "nan"),
            "sensor[0].scale_sigma",
        ),
        (sensors_with("gps", "rate_hz", "3.0"), "sensor[1].rate_hz"),
        (sensors_with("baro", "bias", &gm("0.0")), "sensor[0].bias"),
        (sensors_with("baro", "kind", "\"sonar\""), "sensor[0].kind"),
        (sensors_with("gps", "name", "\"baro\""), "sensor[1].name"),
        (
            sensors_with("gps", "max_height", "10.0"),
            "sensor[1].max_height",
        ),
    ];
    let cases: &[(&str, &str)] = &[
        ("[run]\nrunz = 3\n", "runz"),
        ("[accel]\nnoise_sigma = inf\n", "accel.noise_sigma"),
        ("[rates]\nfilter_hz = 30.0\n", "rates.filter_hz"),
        ("[rates]\nbaro_hz = 10.0\n", "baro_hz"),
        ("[baro]\nnoise_sigma = 3.0\n", "baro"),
        ("sensor = []\n", "sensor"),
        ("[run]\nruns = 0\n", "run.runs"),
        ("[run]\nduration = 600.05\n", "run.duration"),
        ("[run]\nwindows = [[90.0, 10.0]]\n", "run.windows[0]"),
        ("[run]\nvariants = [\"kalman\"]\n", "run.variants[0]"),
        ("[run]\nform = \"lu\"\n", "run.form"),
        ("[loop]\ntime_constant = 0.0\n", "loop.time_constant"),
        ("[loop]\ngains = [0.6, 0.0, 0.008]\n", "loop.gains"),
        ("[loop]\nmodel = \"exact\"\n", "model"),
        // The sampled loop model needs a baro sample at every filter epoch.
        (
            "[rates]\nfilter_hz = 20.0\n[loop]\nmodel = \"sampled\"\n",
            "loop.model",
        ),
        (
            "[[trajectory]]\npreset = \"paper-9\"\n",
            "trajectory[0].preset",
        ),
        (
            "[[trajectory]]\nname = \"t\"\nh0 = 0.0\nsegments = [{ duration = 1.005, accel = 1.0 }]\n",
            "trajectory[0].segments",
        ),
        ("[[trajectory]]\nname = \"t\"\n", "trajectory[0].h0"),
        (
            "[[trajectory]]\nname = \"../x\"\nh0 = 0.0\n",
            "trajectory[0].name",
        ),
        ("[initial]\nheight_sigma = -1.0\n", "initial.height_sigma"),
    ];
    let cases = cases
        .iter()
        .copied()
        .chain(owned.iter().map(|(t, f)| (t.as_str(), *f)));
    for (toml, field) in cases {
        let msg = err(toml);
        assert!(
            msg.contains(field),
            "error for {toml:?} does not name {field}: {msg}"
        );
    }
}

#[test]
fn a_second_order_loop_runs_every_variant() {
    use kestrel::vertical::reproduce::simulate;
    // (s + 0.1)² : K1 = 0.2, K2 = 0.01 + 2ω_s², K3 = 0.
    let g = kestrel::ins::gains::LoopGains::from_time_constant(
        kestrel::ins::gains::LoopOrder::Second,
        10.0,
    )
    .unwrap();
    let toml = format!(
        "[run]\nduration = 120.0\nwindows = [[0.0, 60.0], [60.0, 120.0]]\n[loop]\ngains = [{}, {}, 0.0]\n[accel]\nbias_sigma = 0.001\n[[trajectory]]\npreset = \"paper-2\"\n",
        g.k1, g.k2
    );
    let sc = Scenario::from_toml(&toml).unwrap();
    let r = super::with_runs(&sc, 8);
    let out = simulate(&r, 1, |_, _, _| {}).unwrap();
    for w in &out[0].summary.window_stats {
        assert!(w.rms.is_finite() && w.rms > 0.0, "{w:?}");
    }
}

/// A baro bias with a 2 ms correlation time (stiff at the 0.1 s filter step) runs to finite
/// figures: Van Loan's block exponential used to give an indefinite `Q_d` and NaN consistency
/// figures with exit 0.
#[test]
fn a_stiff_baro_bias_gives_finite_figures() {
    use kestrel::vertical::report::non_finite;
    use kestrel::vertical::reproduce::simulate;
    let sc = Scenario::from_toml(
        &(sensors_with(
            "baro",
            "bias",
            "{ model = \"gauss-markov\", tau = 0.002, driving_sigma = 0.01, initial_sigma = 10.0 }",
        ) + "[run]\nruns = 4\nduration = 60.0\nwindows = [[0.0, 60.0]]\n"),
    )
    .unwrap();
    let resolved = sc.resolve().unwrap();
    let results = simulate(&resolved, 2, |_, _, _| {}).unwrap();
    assert_eq!(non_finite(&results), Vec::<String>::new());
    for r in &results {
        for c in &r.summary.consistency {
            assert!(c.time_averaged_anees.is_finite(), "{}: {c:?}", r.name);
        }
    }
}

/// The first GPS fix is the sensor's key: at 1 s the fixes are at filter epochs 10, 20, …,
/// 6000.
#[test]
fn the_first_gps_fix_is_a_key() {
    let r = Scenario::from_toml(&sensors_with("gps", "first", "1.0"))
        .unwrap()
        .resolve()
        .unwrap();
    let p = r.paper.unwrap();
    assert_eq!(p.gps_schedule, (10, 10));
    assert_eq!(
        (p.gps_fix(0), p.gps_fix(10), p.gps_fix(15), p.gps_fix(20)),
        (false, true, false, true)
    );
    let mut fixes = (0..=r.baro_epochs).filter(|&j| p.gps_fix(j));
    assert_eq!(fixes.clone().count(), 600);
    assert_eq!(fixes.next_back(), Some(6000));
    // The default: a fix at t = 0 and every second after, 601 in all.
    let d = Scenario::default().resolve().unwrap();
    let p = d.paper.unwrap();
    let fixes = (0..=d.baro_epochs).filter(|&j| p.gps_fix(j));
    assert_eq!((p.gps_fix(0), fixes.count()), (true, 601));
}

/// The paper's claims are evaluated only on the paper's study: its four variants over its three
/// trajectories in its two windows. Any other study says so instead of printing verdicts that
/// mean nothing, and names what differs.
#[test]
fn the_papers_claims_are_evaluated_only_on_the_papers_study() {
    use kestrel::vertical::report::{CLAIMS, claims_apply, evaluate};
    let paper = Scenario::paper().resolve().unwrap();
    assert_eq!(claims_apply(&paper), Ok(()));
    let mut one = Scenario::paper();
    one.trajectory.truncate(1);
    let mut windows = Scenario::paper();
    windows.run.windows = vec![[0.0, 60.0], [300.0, 600.0]];
    for (sc, what) in [(one, "trajectories"), (windows, "statistics windows")] {
        let r = sc.resolve().unwrap();
        let why = claims_apply(&r).unwrap_err();
        assert!(why.contains(what), "{why}");
        let claims = evaluate(&r, &[]);
        assert_eq!(claims.len(), CLAIMS.len());
        for c in &claims {
            assert!(
                c.verdict.starts_with("not evaluated") && c.verdict.contains(what),
                "{}",
                c.verdict
            );
            assert!(c.evidence.is_empty());
        }
    }
}

/// `kestrel scenario` prints every key of the schema, the unused ones commented out: each key
/// of a scenario that sets all of them (an explicit trajectory, the loop's gains) appears in
/// the embedded file as `key =` or `# key =`, and uncommenting the examples gives a scenario
/// that parses.
#[test]
fn the_printed_scenario_names_every_key() {
    let uncommented: String = PAPER_TOML
        .lines()
        .map(|l| {
            // A commented-out key (`# key = …`) or table header (`# [[…]]`), not prose.
            let is_key = |r: &&str| {
                r.starts_with("[[")
                    || r.split_once(" = ").is_some_and(|(k, _)| {
                        !k.is_empty()
                            && k.chars()
                                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
                    })
            };
            l.strip_prefix("# ").filter(is_key).unwrap_or(l)
        })
        .map(|l| format!("{l}\n"))
        .collect();
    // With the examples uncommented, `gains` replaces `time_constant` (both at once is an
    // error by design); drop the latter for the parse.
    let full = uncommented.replace("time_constant = 5.0", "");
    let sc = Scenario::from_toml(&full).unwrap();
    assert!(sc.loop_.gains.is_some());
    let explicit = sc.trajectory.last().unwrap();
    assert!(
        explicit.name.is_some()
            && explicit.h0.is_some()
            && explicit.v0.is_some()
            && explicit.segments.is_some()
    );
    // Every key of the fully set scenario, serialised, appears in the printed file.
    let value: toml::Value = toml::from_str(&toml::to_string(&sc).unwrap()).unwrap();
    fn keys(v: &toml::Value, out: &mut Vec<String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    out.push(k.clone());
                    keys(v, out);
                }
            }
            toml::Value::Array(a) => a.iter().for_each(|v| keys(v, out)),
            _ => {}
        }
    }
    let mut all = Vec::new();
    keys(&value, &mut all);
    for k in all {
        assert!(
            PAPER_TOML.contains(&format!("{k} ="))
                || PAPER_TOML.contains(&format!("[{k}]"))
                || PAPER_TOML.contains(&format!("[[{k}]]"))
                || PAPER_TOML.contains(&format!("{{ {k} =")),
            "key {k} is not in the printed scenario"
        );
    }
}

#[test]
fn bad_sensor_and_variant_tables_name_their_field() {
    // The paper's baro and gps (sensor[0] and sensor[1]) before each table declared here.
    let paper = sensors_with("gps", "first", "0.0");
    let radar = "[[sensor]]\nname = \"radar\"\nkind = \"radar-altimeter\"\nrate_hz = 10.0\nnoise_sigma = 1.0\nmax_height = 1500.0\nterrain = [[0.0, 0.0]]\n";
    let variant = |body: &str| {
        format!(
            "[run]\nvariants = [\"v\"]\n{paper}{radar}[[variant]]\nname = \"v\"\nmechanization = \"conventional\"\n{body}"
        )
    };
    let cases: Vec<(String, &str, &str)> = vec![
        (
            paper.clone() + "[[sensor]]\nname = \"s\"\nkind = \"sonar\"\nrate_hz = 10.0\nnoise_sigma = 1.0\n",
            "sensor[2].kind",
            "radar-altimeter",
        ),
        (
            paper.clone() + "[[sensor]]\nname = \"s\"\nkind = \"gps\"\nrate_hz = 1.0\nnoise_sigma = 1.0\ncolour = 1\n",
            "sensor[2].colour",
            "unknown",
        ),
        (
            paper.clone() + "[[sensor]]\nname = \"s\"\nkind = \"radar-altimeter\"\nrate_hz = 10.0\nnoise_sigma = 1.0\nmax_height = 1.0\n",
            "sensor[2]",
            "terrain",
        ),
        (
            paper.clone() + "[[sensor]]\nname = \"gps\"\nkind = \"gps\"\nrate_hz = 1.0\nnoise_sigma = 1.0\n",
            "sensor[2].name",
            "twice",
        ),
        (
            paper.clone() + "[[sensor]]\nname = \"s\"\nkind = \"gps\"\nrate_hz = 3.0\nnoise_sigma = 1.0\n",
            "sensor[2].rate_hz",
            "divide",
        ),
        (
            paper.clone() + "[[sensor]]\nname = \"s\"\nkind = \"gps\"\nrate_hz = 1.0\nnoise_sigma = -1.0\n",
            "sensor[2].noise_sigma",
            "",
        ),
        (
            paper.clone() + "[[sensor]]\nname = \"s\"\nkind = \"vertical-velocity\"\nrate_hz = 1.0\nnoise_sigma = 1.0\nbias = { model = \"gauss-markov\", tau = 0.0, driving_sigma = 1.0, initial_sigma = 1.0 }\n",
            "sensor[2].bias",
            "tau",
        ),
        (variant("sensors = [\"baro\", \"sonar\"]\n"), "variant[0].sensors[1]", "no sensor"),
        (variant("sensors = [\"gps\", \"gps\"]\n"), "variant[0].sensors[1]", "twice"),
        (variant("sensors = []\n"), "variant[0].sensors", "at least one"),
        (variant("sensors = [\"gps\"]\ngate = 1.5\n"), "variant[0].gate", ""),
        (
            variant("sensors = [\"gps\"]\nmechanization = \"proposed\"\n"),
            "mechanization",
            "duplicate",
        ),
        (
            format!("[run]\nvariants = [\"v\"]\n{paper}{radar}[[variant]]\nname = \"v\"\nmechanization = \"proposed\"\ninput = \"radar\"\nsensors = [\"gps\"]\n"),
            "variant[0].input",
            "barometer",
        ),
        (
            "[run]\nvariants = [\"v\"]\n[[variant]]\nname = \"v\"\nmechanization = \"proposed\"\nsensors = [\"gps\", \"baro\"]\n".into(),
            "variant[0].input",
            "twice",
        ),
        (
            "[[variant]]\nname = \"v\"\nmechanization = \"loop\"\n[[variant]]\nname = \"v\"\nmechanization = \"loop\"\n".into(),
            "variant[1].name",
            "twice",
        ),
        (
            "[run]\nvariants = [\"baro-loop\", \"baro-loop\"]\n".into(),
            "run.variants[1]",
            "twice",
        ),
        (
            "[[outage]]\nsensor = \"sonar\"\nstart = 1.0\nend = 2.0\n".into(),
            "outage[0].sensor",
            "no sensor",
        ),
        (
            "[[outage]]\nsensor = \"gps\"\nstart = 2.0\nend = 1.0\n".into(),
            "outage[0]",
            "start < end",
        ),
        (
            // The loop holds a stale error through its input's outage, which the proposed
            // filter does not model; the loop alone may fly it.
            "[[outage]]\nsensor = \"baro\"\nstart = 200.0\nend = 300.0\n".into(),
            "outage[0]",
            "holds its last baro error",
        ),
        (
            // An outage that takes only the last epoch's reading (t = 600 s) is one all the same.
            "[[outage]]\nsensor = \"baro\"\nstart = 600.0\nend = 700.0\n".into(),
            "outage[0]",
            "holds its last baro error",
        ),
        (
            // Likewise before the input's first reading, when the loop runs open.
            "[[sensor]]\nname = \"baro\"\nkind = \"baro\"\nrate_hz = 10.0\nfirst = 5.0\nnoise_sigma = 3.0\n[[sensor]]\nname = \"gps\"\nkind = \"gps\"\nrate_hz = 1.0\nnoise_sigma = 15.0\n".into(),
            "sensor[0].first",
            "runs open",
        ),
        (
            "[[fault]]\nsensor = \"gps\"\nkind = \"ramp\"\nsize = 1.0\n".into(),
            "fault[0].kind",
            "spike, step",
        ),
        (
            "[[fault]]\nsensor = \"gps\"\nkind = \"spike\"\nstart = 1.0\nsize = 1.0\n".into(),
            "fault[0].at",
            "",
        ),
        (
            "[[fault]]\nsensor = \"gps\"\nkind = \"spike\"\nat = nan\nsize = 1.0\n".into(),
            "sensor[1].faults",
            "",
        ),
    ];
    for (toml, field, says) in &cases {
        let msg = err(toml);
        assert!(
            msg.contains(field) && msg.contains(says),
            "error for {toml:?} does not name {field} ({says}): {msg}"
        );
    }
    // An outage of the loop's input that removes no reading of the run (after its last
    // epoch, or between two epochs) changes nothing the proposed filter models: accepted.
    for (start, end) in [(600.05, 700.0), (100.01, 100.09)] {
        let toml = format!("[[outage]]\nsensor = \"baro\"\nstart = {start}\nend = {end}\n");
        Scenario::from_toml(&toml)
            .and_then(|s| s.resolve())
            .unwrap_or_else(|e| panic!("outage [{start}, {end}) refused: {e}"));
    }
    // More states than the compiled filter sizes: five barometers of two states each on the
    // INS's two.
    let mut toml = String::from("[run]\nvariants = [\"v\"]\n");
    for k in 0..5 {
        toml.push_str(&format!("[[sensor]]\nname = \"b{k}\"\nkind = \"baro\"\nrate_hz = 10.0\nnoise_sigma = 1.0\nbias = {{ model = \"constant\", initial_sigma = 1.0 }}\nscale_sigma = 0.01\n"));
    }
    toml.push_str("[[variant]]\nname = \"v\"\nmechanization = \"conventional\"\nsensors = [\"b0\", \"b1\", \"b2\", \"b3\", \"b4\"]\n");
    let msg = err(&toml);
    assert!(
        msg.contains("variant[0]") && msg.contains("MAX_STATES"),
        "{msg}"
    );
}

/// A `[[variant]]` of a preset's name replaces the preset; it is the paper's variant (for the
/// claims and the lab's paper cases) only if it is declared exactly as the paper's.
#[test]
fn a_declared_variant_is_the_papers_only_as_the_paper_declares_it() {
    use kestrel::vertical::Variant;
    let as_paper = "[run]\nvariants = [\"proposed-feedback\"]\n[[variant]]\nname = \"proposed-feedback\"\nmechanization = \"proposed\"\ncompensation = \"feedback\"\nsensors = [\"gps\"]\n";
    let r = Scenario::from_toml(as_paper).unwrap().resolve().unwrap();
    assert_eq!(r.variants[0].preset, Some(Variant::ProposedFeedback));
    let gated = format!("{as_paper}gate = 0.999\n");
    let r = Scenario::from_toml(&gated).unwrap().resolve().unwrap();
    assert_eq!(
        (r.variants[0].id(), r.variants[0].preset),
        ("proposed-feedback", None)
    );
    assert!(r.variants[0].gate.is_some());
    // Listed without a table: the preset.
    let r = Scenario::from_toml("variant = []\n[run]\nvariants = [\"baro-loop\"]\n")
        .unwrap()
        .resolve()
        .unwrap();
    assert_eq!(r.variants[0].preset, Some(Variant::BaroLoop));
}
