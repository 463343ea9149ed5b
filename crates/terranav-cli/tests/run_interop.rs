//! `terranav run` against pymavlink playing the autopilot over UDP on
//! 127.0.0.1 (issue 6), and the command's behaviour on SIGINT and bad input.
//!
//! The interop test needs a Python with pymavlink: `scripts/test.sh` makes
//! `.venv` from `scripts/interop/requirements.txt` and passes its
//! interpreter in `TERRANAV_INTEROP_PYTHON`. When that variable is set, a
//! missing interpreter or module fails the test; when it is absent (plain
//! `cargo test`) the interop test is skipped with a note.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use terranav::ViewGeometry;
use terranav::io::base::ReferenceBase;
use terranav::io::footprint::Camera;
use terranav::io::map::Map;
use terranav::localization::{Localizer, LocalizerOptions, Recognizer, SearchOptions};

mod common;
use common::{ATLANTA, temp_dir};

const AUTOPILOT_PY: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../scripts/interop/autopilot.py"
);

/// The tests of this file run one at a time: the interop test measures
/// message rates, which a concurrent base build would disturb.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn terranav() -> Command {
    Command::new(env!("CARGO_BIN_EXE_terranav"))
}

fn text(out: &Output) -> String {
    format!(
        "stdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

fn wait_with_timeout(mut child: Child, limit: Duration) -> Output {
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!("timed out after {limit:?}\n{}", text(&out));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A base over a straight 60 m leg of the Atlanta orthophoto (checkpoints
/// every 30 m at x = −160, −130, −100 m, y = −170 m; 50 m altitude).
fn build_base(dir: &Path) -> PathBuf {
    let route = dir.join("leg.csv");
    std::fs::write(&route, "x_m,y_m,z_m\n-160,-170,50\n-100,-170,50\n").unwrap();
    let base = dir.join("leg.tnav");
    let out = terranav()
        .args(["base", "build", "--map", ATLANTA, "--route"])
        .arg(&route)
        .args(["--spacing-m", "30", "--altitude-m", "50", "--out"])
        .arg(&base)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    base
}

/// Ground truth of the frame sequence: 10 m/s east along y = −170 m from
/// x = −160 m, heading 90°, 50 m above ground; a frame every 0.25 s.
const T0_US: u64 = 5_000_000;
const X0_M: f64 = -160.0;
const Y0_M: f64 = -170.0;
const VX_MPS: f64 = 10.0;
const FRAME_DT_US: u64 = 250_000;
const N_FRAMES: usize = 11;
/// The frame replaced by garbage bytes (an unreadable file).
const CORRUPT: usize = 5;

fn write_frames(dir: &Path, base: &ReferenceBase) -> (PathBuf, Vec<PathBuf>) {
    let map = Map::open(Path::new(ATLANTA), None).unwrap();
    let p = &base.params;
    let camera = Camera::new(p.hfov_deg, p.frame_width_px, p.frame_height_px).unwrap();
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let mut paths = Vec::new();
    for k in 0..N_FRAMES {
        let t_us = T0_US + FRAME_DT_US * k as u64;
        let x = X0_M + VX_MPS * (FRAME_DT_US * k as u64) as f64 * 1e-6;
        let path = frames.join(format!("{t_us}.png"));
        if k == CORRUPT {
            std::fs::write(&path, b"\x89PNG but not really").unwrap();
        } else {
            let img = map.camera_view(&camera, x, Y0_M, 50.0, 90.0).unwrap();
            terranav::io::frame::write_gray_png(&path, &img).unwrap();
        }
        paths.push(path);
    }
    (frames, paths)
}

/// The heading the bridge sees: ATTITUDE.yaw is an f32 of π/2.
fn heading_deg() -> f64 {
    f64::from(std::f32::consts::FRAC_PI_2).to_degrees()
}

#[test]
fn pymavlink_autopilot_receives_the_expected_fixes_at_the_expected_rates() {
    let _serial = serial();
    let Some(python) = std::env::var_os("TERRANAV_INTEROP_PYTHON") else {
        eprintln!(
            "note: TERRANAV_INTEROP_PYTHON is not set: the pymavlink interop test is skipped \
             (scripts/test.sh sets it)"
        );
        return;
    };
    let python = PathBuf::from(python);
    assert!(
        python.exists(),
        "TERRANAV_INTEROP_PYTHON={} does not exist: run scripts/test.sh, which makes .venv",
        python.display()
    );
    let probe = Command::new(&python)
        .args(["-c", "import pymavlink"])
        .output()
        .unwrap();
    assert!(
        probe.status.success(),
        "{} cannot import pymavlink: {}",
        python.display(),
        text(&probe)
    );

    let dir = temp_dir("interop");
    let base_path = build_base(&dir);
    let base = ReferenceBase::open(&base_path, None).unwrap();
    let (frames_dir, paths) = write_frames(&dir, &base);
    let gsd_m = base.params.gsd_m();
    let hfov_deg = base.params.hfov_deg;

    // The expected fixes: the library's sequential localiser on the same
    // frames with the attitude and altitude the autopilot will send.
    let rec = Recognizer::new(base, SearchOptions::default()).unwrap();
    let mut loc = Localizer::new(rec, LocalizerOptions::default());
    let view = ViewGeometry {
        heading_deg: heading_deg(),
        altitude_m: 50.0,
        hfov_deg,
        roll_deg: 0.0,
        pitch_deg: 0.0,
    };
    let map = Map::open(Path::new(ATLANTA), None).unwrap();
    let mut fixes = Vec::new();
    for (k, path) in paths.iter().enumerate() {
        if k == CORRUPT {
            assert!(terranav::io::frame::read_gray(path).is_err());
            continue;
        }
        let frame = terranav::io::frame::read_gray(path).unwrap();
        let q = loc.recognizer().query(&frame, &view).unwrap();
        let Ok((fix, _)) = loc.step(&q) else { continue };
        if !fix.accepted {
            continue;
        }
        let kappa = fix.reliability;
        let (lat, lon) = map.lat_lon_from_local(fix.x_m, fix.y_m).unwrap();
        let truth_x = X0_M + VX_MPS * (FRAME_DT_US * k as u64) as f64 * 1e-6;
        assert!(
            (fix.x_m - truth_x).hypot(fix.y_m - Y0_M) < 2.0,
            "frame {k}: fix ({}, {}) far from the truth ({truth_x}, {Y0_M})",
            fix.x_m,
            fix.y_m
        );
        fixes.push(serde_json::json!({
            "frame": k,
            "x_m": fix.x_m,
            "y_m": fix.y_m,
            "kappa": kappa,
            "quality": (100.0 * kappa).round().clamp(1.0, 100.0) as i64,
            "sigma_m": gsd_m / kappa.max(0.01),
            "lat_e7": (lat * 1e7).round() as i64,
            "lon_e7": (lon * 1e7).round() as i64,
        }));
    }
    assert!(
        fixes.len() >= 5,
        "only {} accepted fixes of {N_FRAMES} frames",
        fixes.len()
    );
    let (olat, olon) = map.lat_lon_from_local(0.0, 0.0).unwrap();
    let t1_us = T0_US + 10_000_000;
    let lat_lon_t0 = map.lat_lon_from_local(X0_M, Y0_M).unwrap();
    let lat_lon_t1 = map.lat_lon_from_local(X0_M + VX_MPS * 10.0, Y0_M).unwrap();
    let expected = serde_json::json!({
        "autopilot": 3,
        "system_id": 1,
        "component_id": 197,
        "heading_rad": std::f32::consts::FRAC_PI_2,
        "altitude_m": 50.0,
        "home_alt_msl_m": 300.0,
        "rate_hz": 30.0,
        "gps_rate_hz": 5.0,
        "expect_vision_rate": false,
        "expect_types": ["HEARTBEAT", "ODOMETRY", "VISION_POSITION_ESTIMATE", "GPS_INPUT",
                         "COMMAND_INT", "SET_GPS_GLOBAL_ORIGIN"],
        "position_tolerance_m": 1.0,
        "fixes": fixes,
        "truth": {"t0_us": T0_US, "x0_m": X0_M, "y0_m": Y0_M, "vx_mps": VX_MPS, "vy_mps": 0.0},
        "truth_t1_us": t1_us,
        "truth_lat_lon_t0": [lat_lon_t0.0, lat_lon_t0.1],
        "truth_lat_lon_t1": [lat_lon_t1.0, lat_lon_t1.1],
        "origin_lat_e7": (olat * 1e7).round() as i64,
        "origin_lon_e7": (olon * 1e7).round() as i64,
    });
    let expect_path = dir.join("expected.json");
    std::fs::write(&expect_path, expected.to_string()).unwrap();

    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let summary_path = dir.join("summary.json");
    let run = terranav()
        .args(["run", "--base"])
        .arg(&base_path)
        .args(["--mavlink", &format!("udpin:127.0.0.1:{port}"), "--frames"])
        .arg(&frames_dir)
        .args(["--map", ATLANTA])
        .args(["--emit", "odometry,vision,gps-input,external-fix"])
        .args(["--rate-hz", "30", "--linger-s", "1.5", "--summary"])
        .arg(&summary_path)
        // autopilot.py's σ checks (σ never below the last fix's) are those
        // of the constant-velocity extrapolation; the Kalman filter averages
        // fixes below it (its own test is in terranav-link's kalman.rs).
        .args(["--estimator", "constant-velocity"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let report_path = dir.join("report.json");
    let autopilot = Command::new(&python)
        .arg(AUTOPILOT_PY)
        .args(["--port", &port.to_string(), "--expect"])
        .arg(&expect_path)
        .arg("--report")
        .arg(&report_path)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let run_out = wait_with_timeout(run, Duration::from_secs(120));
    let ap_out = wait_with_timeout(autopilot, Duration::from_secs(120));
    assert!(run_out.status.success(), "terranav run\n{}", text(&run_out));
    assert!(
        ap_out.status.success(),
        "autopilot.py\n{}\nterranav run\n{}",
        text(&ap_out),
        text(&run_out)
    );

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary_path).unwrap()).unwrap();
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report_path).unwrap()).unwrap();
    let n = |v: &serde_json::Value| v.as_u64().unwrap();
    let f = &summary["frames"];
    assert_eq!(n(&f["total"]), N_FRAMES as u64);
    assert_eq!(n(&f["accepted"]), fixes.len() as u64, "{summary}");
    assert_eq!(n(&f["failed"]), 1, "{summary}");
    assert_eq!(n(&f["processed"]), N_FRAMES as u64);
    // The bad input the autopilot injected was counted, not fatal.
    let rx = &summary["link"]["rx"];
    assert!(n(&rx["crc_errors"]) >= 1, "{rx}");
    assert!(n(&rx["unknown_messages"]) >= 1, "{rx}");
    assert!(n(&rx["truncated"]) >= 1, "{rx}");
    assert!(n(&rx["garbage_bytes"]) >= 96, "{rx}");
    assert_eq!(n(&rx["sequence_lost"]), 0, "{rx}");
    assert_eq!(summary["autopilot"], "MAV_AUTOPILOT_ARDUPILOTMEGA");
    assert_eq!(n(&summary["vehicle"]["gnss_lost_events"]), 1);
    // Nothing lost on loopback: every frame terranav wrote arrived intact.
    let written = n(&summary["link"]["frames_sent"]);
    assert_eq!(written, n(&report["received"]), "{summary}\n{report}");
    assert_eq!(n(&report["bad_data"]), 0);
    eprintln!("autopilot report: {report}");
}

#[test]
fn sigint_stops_cleanly_with_a_summary() {
    let _serial = serial();
    let dir = temp_dir("sigint");
    let base_path = build_base(&dir);
    let base = ReferenceBase::open(&base_path, None).unwrap();
    let (frames_dir, _) = write_frames(&dir, &base);
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    // No autopilot: terranav waits for attitude, streaming heartbeats.
    let child = terranav()
        .args(["run", "--base"])
        .arg(&base_path)
        .args(["--mavlink", &format!("udpin:127.0.0.1:{port}"), "--frames"])
        .arg(&frames_dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = wait_with_timeout(child, Duration::from_secs(20));
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(t.contains("interrupted (SIGINT)"), "{t}");
    assert!(t.contains("autopilot   never heard"), "{t}");
    assert!(t.contains("frames      11 total, 0 processed"), "{t}");
}

#[test]
fn bad_arguments_name_the_value() {
    let _serial = serial();
    let dir = temp_dir("bad");
    let base_path = build_base(&dir);
    let frames = dir.join("empty");
    std::fs::create_dir_all(&frames).unwrap();
    let run = |extra: &[&str]| {
        let out = terranav()
            .args(["run", "--base"])
            .arg(&base_path)
            .args(extra)
            .output()
            .unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let f = frames.to_str().unwrap();
    let e = run(&["--mavlink", "udp:127.0.0.1:1", "--frames", f]);
    assert!(
        e.contains("udp:127.0.0.1:1") && e.contains("unknown scheme"),
        "{e}"
    );
    let e = run(&["--mavlink", "udpin:127.0.0.1:14550", "--frames", f]);
    assert!(e.contains("no frame named"), "{e}");
    let e = run(&[
        "--mavlink",
        "udpin:127.0.0.1:14550",
        "--frames",
        f,
        "--emit",
        "odometry,telepathy",
    ]);
    assert!(e.contains("telepathy"), "{e}");
    let e = run(&[
        "--mavlink",
        "udpin:127.0.0.1:14550",
        "--frames",
        f,
        "--emit",
        "gps-input",
    ]);
    assert!(e.contains("--map"), "{e}");
    let e = run(&[
        "--mavlink",
        "udpin:127.0.0.1:14550",
        "--frames",
        f,
        "--rate-hz",
        "0",
    ]);
    assert!(e.contains("rate-hz"), "{e}");
}
