//! DTW and DDTW against dtaidistance 2.3.13, an independent implementation,
//! on the committed golden file `tests/data/dtw_golden.json` (STYLE habit 10).
//!
//! The file is made by `scripts/golden/dtw_golden.py`, which documents what
//! dtaidistance computes and how it maps to ours:
//! - cost `(a_i − b_j)²`, square root at the end (the script checks that
//!   `window=1` is the Euclidean distance);
//! - equal lengths: our radius r is dtaidistance's `window = r + 1`
//!   (`|i − j| ≤ window − 1`);
//! - unequal lengths: the bands differ (dtaidistance widens its band by
//!   |n − m| around the unscaled diagonal, ours follows the scaled diagonal),
//!   so only the full matrix (`window=None` vs our `band_fraction = 1.0`) is
//!   compared;
//! - DDTW: the derivative is computed in numpy with our end rule (dtaidistance's
//!   `preprocessing.derivative` uses one-sided ends), then dtaidistance's DTW.
//!
//! Both dtaidistance paths are recorded (`dtw.distance(use_c=False)` and the
//! C `dtw.distance_fast`) and we must agree with both to 1e-9 relative.
//!
//! Regenerate: `REGENERATE=1 cargo test -p terranav --test golden_dtw` runs
//! the script with `.venv/bin/python` (see the script's header for the venv)
//! before checking; without the variable no Python is needed.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde::Deserialize;
use terranav::method::derivative::derivative_estimate;
use terranav::method::{Ddtw, Dtw};
use terranav::{RecognitionMethod, Signal};

#[derive(Deserialize)]
struct Golden {
    dtaidistance: String,
    signals: HashMap<String, Vec<f64>>,
    derivatives: HashMap<String, Vec<f64>>,
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    a: String,
    b: String,
    band_fraction: f64,
    radius: usize,
    window: Option<usize>,
    dtw_python: f64,
    dtw_c: f64,
    ddtw_python: f64,
    ddtw_c: f64,
}

fn golden_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/dtw_golden.json")
}

fn load() -> Golden {
    // Regenerate once per test process, however many tests ask.
    static REGENERATED: OnceLock<()> = OnceLock::new();
    REGENERATED.get_or_init(|| {
        if std::env::var_os("REGENERATE").is_some_and(|v| v == "1") {
            let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
            let status = std::process::Command::new(root.join(".venv/bin/python"))
                .arg(root.join("scripts/golden/dtw_golden.py"))
                .status()
                .expect("REGENERATE=1 needs the venv: see scripts/golden/dtw_golden.py");
            assert!(status.success(), "scripts/golden/dtw_golden.py failed");
        }
    });
    let text = std::fs::read_to_string(golden_path()).expect("read tests/data/dtw_golden.json");
    serde_json::from_str(&text).expect("parse tests/data/dtw_golden.json")
}

fn assert_rel(ours: f64, theirs: f64, what: &str) {
    assert!(
        (ours - theirs).abs() <= 1e-9 * theirs.abs().max(1e-300),
        "{what}: terranav {ours} vs dtaidistance {theirs}"
    );
}

#[test]
fn golden_file_is_from_the_pinned_dtaidistance() {
    let golden = load();
    assert_eq!(golden.dtaidistance, "2.3.13");
    assert!(golden.cases.len() >= 30);
}

#[test]
fn dtw_agrees_with_dtaidistance() {
    let golden = load();
    for case in &golden.cases {
        let (a, b) = (&golden.signals[&case.a], &golden.signals[&case.b]);
        let dtw = Dtw::new(case.band_fraction);
        let what = format!(
            "{} vs {} f={} window={:?}",
            case.a, case.b, case.band_fraction, case.window
        );
        assert_eq!(dtw.radius(a.len(), b.len()), case.radius, "{what}");
        match case.window {
            Some(w) => {
                assert_eq!(a.len(), b.len(), "{what}: banded cases have equal lengths");
                assert_eq!(w, case.radius + 1, "{what}: window = radius + 1");
            }
            None => assert_eq!(
                case.band_fraction, 1.0,
                "{what}: window=None is the full matrix"
            ),
        }
        let ours = dtw.distance_slices(a, b);
        assert_rel(ours, case.dtw_python, &format!("{what} (python)"));
        assert_rel(ours, case.dtw_c, &format!("{what} (C)"));
    }
}

#[test]
fn ddtw_agrees_with_dtaidistance_on_the_derivative() {
    let golden = load();
    for case in &golden.cases {
        let a = Signal::new(golden.signals[&case.a].clone()).unwrap();
        let b = Signal::new(golden.signals[&case.b].clone()).unwrap();
        let ours = Ddtw::new(case.band_fraction).distance_signals(&a, &b);
        let what = format!("ddtw {} vs {} f={}", case.a, case.b, case.band_fraction);
        assert_rel(ours, case.ddtw_python, &format!("{what} (python)"));
        assert_rel(ours, case.ddtw_c, &format!("{what} (C)"));
    }
}

#[test]
fn derivative_estimate_agrees_with_numpy() {
    let golden = load();
    assert!(!golden.derivatives.is_empty());
    for (name, expected) in &golden.derivatives {
        let ours = derivative_estimate(&golden.signals[name]);
        assert_eq!(ours.len(), expected.len(), "{name}");
        for (t, (o, e)) in ours.iter().zip(expected).enumerate() {
            assert!(
                (o - e).abs() <= 1e-12 * e.abs().max(1.0),
                "{name}[{t}]: {o} vs {e}"
            );
        }
    }
}
