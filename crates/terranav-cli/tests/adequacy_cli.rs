//! `terranav adequacy`, `terranav paper` and `terranav identify` from the
//! outside: outputs on real images and clear errors on bad input.

use std::path::PathBuf;

mod common;
use common::{aerial, fails_with, stderr, stdout, terranav};

#[test]
fn paper_reproduces_tables_3_to_5_and_passes_its_own_check() {
    let o = terranav(&["paper", "--check"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(!out.contains("MISMATCH"), "{out}");
    for printed in [
        "1.6554", "0.08697", "0.78358", "0.43797", "170.81", "0.72393",
    ] {
        assert!(out.contains(printed), "{printed} missing from {out}");
    }
    assert!(out.contains("selected M* = FT"), "{out}");
}

#[test]
fn adequacy_on_three_landscapes_prints_finite_tables_and_a_selection() {
    for image in [
        "spacenet_atlanta_pan_0.5m.tif",
        "spacenet_rotterdam_pan_0.5m.tif",
        "landsat7_sfbay_30m.tif",
    ] {
        let o = terranav(&["adequacy", &aerial(image)]);
        assert!(o.status.success(), "{image}: {}", stderr(&o));
        let out = stdout(&o);
        for heading in [
            "step h = 2",
            "step h = 4",
            "u_k",
            "C4 (u_k)",
            "Φ_k",
            "selected method M*",
        ] {
            assert!(
                out.contains(heading),
                "{image}: {heading} missing from {out}"
            );
        }
        assert!(
            !out.contains("NaN") && !out.contains("inf"),
            "{image}: {out}"
        );
        for m in ["AM", "DM", "DTW", "DDTW", "FT", "WT"] {
            assert!(out.contains(&format!("\n{m} ")), "{image}: {m} row missing");
        }
    }
}

#[test]
fn adequacy_json_is_a_profile_whose_weights_sum_to_one() {
    let o = terranav(&[
        "adequacy",
        &aerial("spacenet_vegas_pan_0.3m.tif"),
        "--json",
        "--alpha",
        "paper",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).expect("JSON");
    let rows = v["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 6);
    let sum: f64 = rows.iter().map(|r| r["weight"].as_f64().unwrap()).sum();
    assert!((sum - 1.0).abs() < 1e-9, "{sum}");
    let selected = v["selected"].as_str().unwrap();
    let max_w = rows
        .iter()
        .map(|r| r["weight"].as_f64().unwrap())
        .fold(0.0, f64::max);
    let w_sel = rows
        .iter()
        .find(|r| r["member"].as_str() == Some(selected))
        .map(|r| r["weight"].as_f64().unwrap())
        .unwrap();
    assert!(
        w_sel >= max_w - 1e-12,
        "M* {selected} has {w_sel} < {max_w}"
    );
}

#[test]
fn adequacy_plot_writes_distance_and_phi_charts() {
    let dir = std::env::temp_dir().join(format!("terranav-adequacy-plot-{}", std::process::id()));
    let o = terranav(&[
        "adequacy",
        &aerial("opencv_aero1.jpg"),
        "--plot",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["distances_step2.png", "distances_step4.png", "phi.png"] {
        let p: PathBuf = dir.join(f);
        let bytes = std::fs::read(&p).unwrap_or_default();
        assert!(
            bytes.starts_with(b"\x89PNG"),
            "{} is not a PNG",
            p.display()
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_adequacy_input_gives_clear_errors() {
    let img = aerial("spacenet_atlanta_pan_0.5m.tif");
    fails_with(
        &["adequacy", &img, "--steps", "4,2"],
        &["strictly increasing"],
    );
    fails_with(
        &["adequacy", &img, "--steps", "2,2"],
        &["strictly increasing"],
    );
    fails_with(&["adequacy", &img, "--n", "0"], &["n ≥ 1"]);
    fails_with(
        &["adequacy", &img, "--alpha", "0.5,0.5,0.5,0.5"],
        &["sum to 1"],
    );
    fails_with(&["adequacy", &img, "--alpha", "-0.5,0.5,0.5,0.5"], &["≥ 0"]);
    fails_with(
        &["adequacy", &img, "--methods", "ft,wt,ft"],
        &["listed twice"],
    );
    fails_with(
        &["adequacy", &img, "--transform", "circular"],
        &["Fourier magnitude"],
    );
    fails_with(&["adequacy", &img, "--steps", "10,20"], &["margin"]);
    fails_with(&["adequacy", &img, "--no-c5"], &["C5"]);
}

#[test]
fn a_family_whose_distances_are_all_zero_is_refused() {
    // Every row constant: a shift along x changes nothing.
    let dir = std::env::temp_dir().join(format!("terranav-flat-x-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("rows.png");
    let img = image::GrayImage::from_fn(96, 96, |_, y| image::Luma([((y * 37) % 251) as u8]));
    img.save(&path).unwrap();
    fails_with(
        &[
            "adequacy",
            path.to_str().unwrap(),
            "--alpha",
            "paper",
            "--no-c5",
        ],
        &["all 5+5 distances"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn identify_prints_single_and_adaptive_rates_and_both_rankings() {
    let o = terranav(&[
        "identify",
        &aerial("spacenet_atlanta_pan_0.5m.tif"),
        &aerial("landsat7_sfbay_30m.tif"),
        "--tiles",
        "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    for s in [
        "8 landscapes",
        "adaptive (global)",
        "equal weights",
        "by measured identification rate",
        "by mean Φ, α = (0.25, 0.25, 0.25, 0.25, 0)",
    ] {
        assert!(out.contains(s), "{s} missing from {out}");
    }
}
