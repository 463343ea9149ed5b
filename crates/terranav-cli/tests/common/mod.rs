//! Helpers shared by the binary's integration tests: the bundled data, a
//! run of the binary, a fresh temporary folder, and the check of a clear
//! failure. Each test file uses a part of them.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// The bundled `data/` folder.
pub const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data");
/// The bundled SpaceNet Atlanta orthophoto (GeoTIFF, 0.5 m/px).
pub const ATLANTA: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../data/aerial/spacenet_atlanta_pan_0.5m.tif"
);
/// The bundled OpenCV aerial photographs (JPEG, no georeference).
pub const AERO1: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../data/aerial/opencv_aero1.jpg"
);
pub const AERO3: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../data/aerial/opencv_aero3.jpg"
);

/// The path of a bundled image of `data/aerial/`.
pub fn aerial(name: &str) -> String {
    format!("{DATA}/aerial/{name}")
}

/// Runs the binary with `args` and waits for it.
pub fn terranav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_terranav"))
        .args(args)
        .output()
        .expect("run terranav")
}

/// A fresh (emptied) temporary folder for this test process and `name`.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("terranav-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Runs and expects a failure (non-zero exit, no panic) whose message
/// contains every one of `needles`.
pub fn fails_with(args: &[&str], needles: &[&str]) {
    let out = terranav(args);
    let err = stderr(&out);
    assert!(
        !out.status.success(),
        "{args:?} should fail: {}",
        stdout(&out)
    );
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: stderr lacks {n:?}: {err}");
    }
}
