//! `terranav simulate` end to end: a short Monte-Carlo series with its
//! report, and the bad scenario inputs (missing map, route leaving the map,
//! negative speed, unknown key), each a clear error naming key and line.

use std::path::{Path, PathBuf};

mod common;
use common::{DATA, fails_with, temp_dir, terranav};

/// Writes a scenario over the bundled Atlanta map with `route` (CSV text)
/// and `extra` TOML appended; returns its path.
fn scenario(dir: &Path, route: &str, extra: &str) -> PathBuf {
    std::fs::write(dir.join("route.csv"), route).unwrap();
    let text = format!(
        "[map]\npath = \"{DATA}/aerial/spacenet_atlanta_pan_0.5m.tif\"\n\
         [route]\npath = \"route.csv\"\nspacing_m = 30\n{extra}"
    );
    let path = dir.join("scenario.toml");
    std::fs::write(&path, text).unwrap();
    path
}

const SHORT: &str = "x_m,y_m,z_m\n-165,-170,50\n0,-170,50\n0,-125,50\n";

#[test]
fn simulate_runs_a_monte_carlo_series_and_writes_the_report() {
    let dir = temp_dir("mc");
    let path = scenario(&dir, SHORT, "[gnss]\nloss_time_s = 8\n");
    let out_dir = dir.join("out");
    let out = terranav(&[
        "simulate",
        path.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "--runs",
        "2",
        "--seed",
        "5",
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("| TAN RMSE (m) |"), "{stdout}");
    assert!(stdout.contains("× real time"), "{stdout}");
    for f in [
        "summary.json",
        "trace.csv",
        "fixes.csv",
        "map.png",
        "error.png",
        "reliability.png",
        "runs.csv",
        "montecarlo.json",
    ] {
        assert!(out_dir.join(f).is_file(), "{f} missing");
    }
    let runs = std::fs::read_to_string(out_dir.join("runs.csv")).unwrap();
    assert_eq!(runs.lines().count(), 3, "{runs}");
    assert!(runs.lines().nth(1).unwrap().starts_with("5,1,"), "{runs}");
    // The magnetometer bias per run (simulated, estimated, σ) at the end.
    let header = runs.lines().next().unwrap();
    assert!(
        header.ends_with(
            ",fixes_wrong,heading_fixes_applied,mag_bias_deg,mag_bias_estimate_deg,mag_bias_sigma_deg"
        ),
        "{runs}"
    );
    for line in runs.lines().skip(1) {
        assert_eq!(line.split(',').count(), header.split(',').count(), "{runs}");
    }
    let trace = std::fs::read_to_string(out_dir.join("trace.csv")).unwrap();
    assert!(trace.starts_with("t_s,phase,gnss,x_m,y_m,z_m,est_x_m"));
}

#[test]
fn an_unknown_key_is_named_with_its_line() {
    let dir = temp_dir("unknown");
    let path = scenario(&dir, SHORT, "[flight]\nspeed_m_s = 8\nsped_m_s = 3\n");
    fails_with(
        &[
            "simulate",
            path.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ],
        &["sped_m_s", "line 8", "scenario.toml"],
    );
}

#[test]
fn a_negative_speed_is_named_with_its_line() {
    let dir = temp_dir("speed");
    let path = scenario(&dir, SHORT, "[flight]\nspeed_m_s = -8\n");
    fails_with(
        &[
            "simulate",
            path.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ],
        &["flight.speed_m_s", "line 7", "-8", "positive"],
    );
}

#[test]
fn a_missing_map_is_named_with_its_key_and_line() {
    let dir = temp_dir("map");
    std::fs::write(dir.join("route.csv"), SHORT).unwrap();
    let path = dir.join("scenario.toml");
    std::fs::write(
        &path,
        "[route]\npath = \"route.csv\"\n[map]\npath = \"no-such-map.tif\"\n",
    )
    .unwrap();
    fails_with(
        &[
            "simulate",
            path.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ],
        &["map.path", "line 4", "no-such-map.tif"],
    );
}

#[test]
fn a_route_leaving_the_map_is_named_with_its_key_and_line() {
    let dir = temp_dir("route");
    // The map is 450 m across (±225 m); the camera footprint at x = 210 m
    // leaves it although the waypoint itself is on the map.
    let path = scenario(&dir, "x_m,y_m,z_m\n0,0,50\n210,0,50\n", "");
    fails_with(
        &[
            "simulate",
            path.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ],
        &["route.path", "line 4", "camera footprint", "210"],
    );
}

#[test]
fn a_missing_scenario_file_is_named() {
    let dir = temp_dir("none");
    fails_with(
        &[
            "simulate",
            "/nonexistent/s.toml",
            "--out",
            dir.to_str().unwrap(),
        ],
        &["/nonexistent/s.toml"],
    );
}
