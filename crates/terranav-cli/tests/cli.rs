//! The `terranav` binary end to end: outputs on real images, and a clear
//! error with a non-zero exit (never a panic, never a NaN) on bad input.

use std::path::Path;

mod common;
use common::{AERO1, AERO3, ATLANTA, fails_with, stderr, temp_dir, terranav};

fn write_png(path: &Path, width: u32, height: u32, f: impl Fn(u32, u32) -> u8) {
    let img = image::GrayImage::from_fn(width, height, |x, y| image::Luma([f(x, y)]));
    img.save(path).unwrap();
}

#[test]
fn signal_writes_a_csv_of_n_squared_samples_and_a_plot() {
    let dir = temp_dir("signal");
    let (csv, png) = (dir.join("s.csv"), dir.join("s.png"));
    let out = terranav(&[
        "signal",
        ATLANTA,
        "--out",
        csv.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
        "--size",
        "16",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,s"));
    let values: Vec<f64> = lines
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(values.len(), 256);
    assert!(values.iter().all(|v| v.is_finite()));
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    assert!(mean.abs() < 1e-6, "z-scored signal has mean {mean}");
    assert!(image::open(&png).is_ok());
}

#[test]
fn signal_with_profiles_has_two_n_samples() {
    let dir = temp_dir("profiles");
    let csv = dir.join("p.csv");
    let out = terranav(&[
        "signal",
        AERO1,
        "--linearize",
        "profiles",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(
        std::fs::read_to_string(&csv).unwrap().lines().count(),
        1 + 64
    );
}

#[test]
fn compare_prints_a_table_and_json_with_zero_for_the_reference_itself() {
    let out = terranav(&["compare", AERO1, AERO1, AERO3]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    for label in [
        "AM", "DM", "DTW", "DDTW", "FT", "WT", "adaptive", "L_1", "L_2",
    ] {
        assert!(text.contains(label), "table lacks {label}: {text}");
    }
    let out = terranav(&[
        "compare",
        AERO1,
        AERO1,
        AERO3,
        "--json",
        "--methods",
        "am,ft",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3, "AM, FT and the adaptive row");
    assert_eq!(rows[2]["method"], "adaptive");
    let w: f64 = rows[..2]
        .iter()
        .map(|r| r["weight"].as_f64().unwrap())
        .sum();
    assert!((w - 1.0).abs() < 1e-9, "weights sum to {w}");
    for row in rows {
        let d = row["distances"].as_array().unwrap();
        assert_eq!(d[0].as_f64(), Some(0.0));
        assert!(d[1].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn a_missing_file_is_named() {
    let dir = temp_dir("missing");
    let out = dir.join("x.csv");
    fails_with(
        &[
            "signal",
            "/nonexistent/frame.png",
            "--out",
            out.to_str().unwrap(),
        ],
        &["/nonexistent/frame.png"],
    );
    assert!(!out.exists(), "no output file on failure");
}

#[test]
fn a_truncated_png_is_a_decode_error_naming_the_file() {
    let dir = temp_dir("truncated");
    let png = dir.join("t.png");
    write_png(&png, 64, 64, |x, y| (x * 3 + y * 5) as u8);
    let bytes = std::fs::read(&png).unwrap();
    std::fs::write(&png, &bytes[..bytes.len() / 2]).unwrap();
    let out = dir.join("t.csv");
    fails_with(
        &[
            "signal",
            png.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &["t.png"],
    );
    assert!(!out.exists());
}

#[test]
fn a_zero_by_zero_image_is_refused() {
    // A PNG whose header claims 0×0 pixels (the encoder will not write one).
    let dir = temp_dir("empty");
    let png = dir.join("empty.png");
    let mut bytes = b"\x89PNG\r\n\x1a\n".to_vec();
    let ihdr = [0u8, 0, 0, 0, 0, 0, 0, 0, 8, 0, 0, 0, 0];
    bytes.extend_from_slice(&(ihdr.len() as u32).to_be_bytes());
    bytes.extend_from_slice(b"IHDR");
    bytes.extend_from_slice(&ihdr);
    bytes.extend_from_slice(&[0, 0, 0, 0]);
    std::fs::write(&png, bytes).unwrap();
    fails_with(
        &[
            "signal",
            png.to_str().unwrap(),
            "--out",
            dir.join("e.csv").to_str().unwrap(),
        ],
        &["empty.png"],
    );
}

#[test]
fn a_flat_image_is_flat_terrain() {
    let dir = temp_dir("flat");
    let png = dir.join("flat.png");
    write_png(&png, 64, 64, |_, _| 128);
    fails_with(
        &[
            "signal",
            png.to_str().unwrap(),
            "--out",
            dir.join("f.csv").to_str().unwrap(),
        ],
        &["flat terrain"],
    );
    fails_with(
        &["compare", AERO1, png.to_str().unwrap()],
        &["flat terrain", "flat.png"],
    );
}

#[test]
fn an_unknown_method_is_named() {
    fails_with(
        &["compare", AERO1, AERO3, "--methods", "am,sift"],
        &["sift"],
    );
    fails_with(&["compare", AERO1, AERO3, "--methods", "am,am"], &["twice"]);
}

#[test]
fn size_zero_is_refused() {
    let dir = temp_dir("size0");
    fails_with(
        &[
            "signal",
            AERO1,
            "--size",
            "0",
            "--out",
            dir.join("z.csv").to_str().unwrap(),
        ],
        &["size"],
    );
}

#[test]
fn an_unknown_config_key_is_named_with_its_line() {
    let dir = temp_dir("config");
    let cfg = dir.join("bad.toml");
    std::fs::write(&cfg, "[signal]\nsize = 16\nsharpen = true\n").unwrap();
    fails_with(
        &[
            "signal",
            AERO1,
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            dir.join("c.csv").to_str().unwrap(),
        ],
        &["sharpen", "line 3"],
    );
}

#[test]
fn the_printed_default_config_reads_back() {
    let dir = temp_dir("roundtrip");
    let out = terranav(&["config"]);
    assert!(out.status.success());
    let cfg = dir.join("default.toml");
    std::fs::write(&cfg, &out.stdout).unwrap();
    let out = terranav(&[
        "signal",
        AERO1,
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        dir.join("d.csv").to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
}

#[test]
fn partial_geometry_options_are_refused() {
    let dir = temp_dir("geom");
    fails_with(
        &[
            "signal",
            AERO1,
            "--heading-deg",
            "30",
            "--out",
            dir.join("g.csv").to_str().unwrap(),
        ],
        &["--altitude-m"],
    );
}

#[test]
fn demo_flies_the_bundled_scenario_home_and_writes_its_report() {
    let dir = temp_dir("demo");
    let out = terranav(&["demo", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("terrain-aided: RMSE"), "{stdout}");
    assert!(stdout.contains("map.png"), "{stdout}");
    for file in [
        "summary.json",
        "trace.csv",
        "fixes.csv",
        "map.png",
        "error.png",
        "reliability.png",
    ] {
        assert!(dir.join(file).is_file(), "{file} missing");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["completed"], true);
    assert_eq!(json["fixes_wrong"], 0);
    assert!(
        json["tan"]["final_distance_to_home_m"].as_f64().unwrap() < 5.0,
        "{json}"
    );
    assert!(json["tan"]["rmse_m"].as_f64().unwrap() < 3.0, "{json}");
    assert!(json["ins"]["rmse_m"].as_f64().unwrap() > 10.0, "{json}");
}

#[test]
fn demo_with_a_missing_scenario_names_it() {
    let dir = temp_dir("demo-missing");
    fails_with(
        &[
            "demo",
            "--out",
            dir.to_str().unwrap(),
            "--scenario",
            "/nonexistent/scenario.toml",
        ],
        &["/nonexistent/scenario.toml", "--scenario"],
    );
}
