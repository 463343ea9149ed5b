//! What the `terranav run` tests against pymavlink share: the interpreter
//! (`TERRANAV_INTEROP_PYTHON`, set by `scripts/test.sh`), the frame
//! sequence and its base, the fixes the library itself finds on it (the
//! oracle `scripts/interop/autopilot.py` checks terranav's output against),
//! and running `terranav run` with its log read as it comes.
//!
//! The frames: a straight 60 m leg of the Atlanta orthophoto, 10 m/s east
//! along y = −170 m from x = −160 m, heading 90°, 50 m above ground, a
//! frame every 0.25 s (11 frames, the 6th unreadable).
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use terranav::ViewGeometry;
use terranav::io::base::ReferenceBase;
use terranav::io::footprint::Camera;
use terranav::io::map::Map;
use terranav::localization::{Localizer, LocalizerOptions, Recognizer, SearchOptions};

use crate::common::{ATLANTA, temp_dir};

pub const AUTOPILOT_PY: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../scripts/interop/autopilot.py"
);

/// The tests of a file run one at a time: the interop tests measure
/// message rates, which a concurrent base build would disturb.
static SERIAL: Mutex<()> = Mutex::new(());

pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

pub fn terranav() -> Command {
    Command::new(env!("CARGO_BIN_EXE_terranav"))
}

pub fn text(out: &Output) -> String {
    format!(
        "stdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

pub fn wait_with_timeout(mut child: Child, limit: Duration) -> Output {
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

/// The interop interpreter, or `None` (with a note) when
/// `TERRANAV_INTEROP_PYTHON` is not set. Set but unusable fails the test.
pub fn python() -> Option<PathBuf> {
    let Some(python) = std::env::var_os("TERRANAV_INTEROP_PYTHON") else {
        eprintln!(
            "note: TERRANAV_INTEROP_PYTHON is not set: the pymavlink interop test is skipped \
             (scripts/test.sh sets it)"
        );
        return None;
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
    Some(python)
}

pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A base over a straight 60 m leg of the Atlanta orthophoto (checkpoints
/// every 30 m at x = −160, −130, −100 m, y = −170 m; 50 m altitude).
pub fn build_base(dir: &Path) -> PathBuf {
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

/// Ground truth of the frame sequence.
pub const T0_US: u64 = 5_000_000;
pub const X0_M: f64 = -160.0;
pub const Y0_M: f64 = -170.0;
pub const VX_MPS: f64 = 10.0;
pub const FRAME_DT_US: u64 = 250_000;
pub const N_FRAMES: usize = 11;
/// The frame replaced by garbage bytes (an unreadable file).
pub const CORRUPT: usize = 5;

pub fn write_frames(dir: &Path, base: &ReferenceBase) -> (PathBuf, Vec<PathBuf>) {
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
pub fn heading_deg() -> f64 {
    f64::from(std::f32::consts::FRAC_PI_2).to_degrees()
}

/// A prepared interop scenario: the base, the frames and `expected.json`
/// for autopilot.py.
pub struct Scenario {
    pub dir: PathBuf,
    pub base_path: PathBuf,
    pub frames_dir: PathBuf,
    pub expect_path: PathBuf,
    /// The library's accepted fixes (frame, x_m, y_m, kappa, quality,
    /// sigma_m, lat_e7, lon_e7, heading_correction_rad, heading_sigma_rad).
    pub fixes: Vec<serde_json::Value>,
}

impl Scenario {
    /// Builds the base and frames in a fresh `name` folder and computes the
    /// expected fixes: the library's sequential localiser on the same frames
    /// with the attitude and altitude the autopilot will send.
    pub fn new(name: &str, signing_link_id: u8) -> Scenario {
        let dir = temp_dir(name);
        let base_path = build_base(&dir);
        let base = ReferenceBase::open(&base_path, None).unwrap();
        let (frames_dir, paths) = write_frames(&dir, &base);
        let gsd_m = base.params.gsd_m();
        let hfov_deg = base.params.hfov_deg;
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
                // The pose search's heading: the bridge sends the
                // autopilot's yaw + this, with this σ², once.
                "heading_correction_rad": fix.heading_correction_deg.to_radians(),
                "heading_sigma_rad": fix.heading_sigma_deg.map(f64::to_radians),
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
            "signing_link_id": signing_link_id,
        });
        let expect_path = dir.join("expected.json");
        std::fs::write(&expect_path, expected.to_string()).unwrap();
        Scenario {
            dir,
            base_path,
            frames_dir,
            expect_path,
            fixes,
        }
    }

    /// `terranav run` on this scenario's frames over `udpin:` `port`, with
    /// every message and the constant-velocity estimator (autopilot.py's σ
    /// checks are those of the extrapolation; the Kalman filter averages
    /// fixes below it), the summary written to `summary` and `extra` args.
    pub fn run(&self, port: u16, summary: &Path, extra: &[&str]) -> Running {
        let mut cmd = terranav();
        cmd.args(["run", "--base"])
            .arg(&self.base_path)
            .args(["--mavlink", &format!("udpin:127.0.0.1:{port}"), "--frames"])
            .arg(&self.frames_dir)
            .args(["--map", ATLANTA])
            .args(["--emit", "odometry,vision,gps-input,external-fix"])
            .args(["--rate-hz", "30", "--linger-s", "1.5", "--summary"])
            .arg(summary)
            .args(["--estimator", "constant-velocity"])
            .args(extra);
        Running::spawn(cmd)
    }

    /// autopilot.py on `port` with this scenario's expectations, the report
    /// written to `report` and `extra` args.
    pub fn autopilot(&self, python: &Path, port: u16, report: &Path, extra: &[&str]) -> Child {
        Command::new(python)
            .arg(AUTOPILOT_PY)
            .args(["--port", &port.to_string(), "--expect"])
            .arg(&self.expect_path)
            .arg("--report")
            .arg(report)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    }
}

/// A running `terranav` whose stderr is read as it comes (so a test can
/// wait for a log line) and whose stdout is kept.
pub struct Running {
    child: Child,
    stderr: Arc<Mutex<String>>,
    lines: mpsc::Receiver<String>,
    readers: Vec<std::thread::JoinHandle<String>>,
}

/// What a finished `terranav` printed.
pub struct Finished {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
}

impl Finished {
    pub fn text(&self) -> String {
        format!("stdout:\n{}\nstderr:\n{}", self.stdout, self.stderr)
    }
}

impl Running {
    pub fn spawn(mut cmd: Command) -> Running {
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let stderr = Arc::new(Mutex::new(String::new()));
        let (tx, lines) = mpsc::channel();
        let err = child.stderr.take().unwrap();
        let buf = Arc::clone(&stderr);
        let stderr_thread = std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                buf.lock().unwrap().push_str(&format!("{line}\n"));
                let _ = tx.send(line);
            }
            String::new()
        });
        let out = child.stdout.take().unwrap();
        let stdout_thread = std::thread::spawn(move || {
            let mut s = String::new();
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                s.push_str(&format!("{line}\n"));
            }
            s
        });
        Running {
            child,
            stderr,
            lines,
            readers: vec![stdout_thread, stderr_thread],
        }
    }

    /// Waits for a stderr line containing `needle`.
    pub fn wait_for_line(&mut self, needle: &str, limit: Duration) {
        let start = Instant::now();
        while start.elapsed() < limit {
            match self.lines.recv_timeout(Duration::from_millis(50)) {
                Ok(line) if line.contains(needle) => return,
                _ => {}
            }
            if let Ok(Some(_)) = self.child.try_wait() {
                break;
            }
        }
        let _ = self.child.kill();
        panic!(
            "no line with {needle:?} within {limit:?}\nstderr:\n{}",
            self.stderr.lock().unwrap()
        );
    }

    /// Sends SIGINT (unless it has ended already).
    pub fn interrupt(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = Command::new("kill")
                .args(["-INT", &self.child.id().to_string()])
                .status();
        }
    }

    /// Waits for the end (killed and a panic after `limit`).
    pub fn finish(mut self, limit: Duration) -> Finished {
        let start = Instant::now();
        let status = loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                break status;
            }
            if start.elapsed() > limit {
                let _ = self.child.kill();
                let _ = self.child.wait();
                panic!(
                    "terranav timed out after {limit:?}\nstderr:\n{}",
                    self.stderr.lock().unwrap()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let mut readers = std::mem::take(&mut self.readers).into_iter();
        let stdout = readers
            .next()
            .map(|t| t.join().unwrap_or_default())
            .unwrap_or_default();
        for t in readers {
            let _ = t.join();
        }
        let stderr = self.stderr.lock().unwrap().clone();
        Finished {
            status,
            stdout,
            stderr,
        }
    }
}

pub fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

pub fn n(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

/// A key file of mode 0600 holding `hex` (64 hex digits).
pub fn key_file(dir: &Path, name: &str, hex: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, format!("{hex}\n")).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
    }
    path
}
