//! A scratch file per fuzzing process (readers that take a path).

use std::path::PathBuf;

/// Writes `data` to this process's scratch file `name` and returns its path.
pub fn scratch(name: &str, data: &[u8]) -> PathBuf {
    let root = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    let dir = root.join(format!("terranav-cargo-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, data).unwrap();
    path
}

/// Small budgets, so that a valid huge image is not decoded whole.
pub fn limits() {
    terranav::io::limits::set_input_limits(terranav::io::limits::InputLimits {
        max_frame_pixels: 1 << 22,
        max_map_pixels: 1 << 22,
        ..terranav::io::limits::InputLimits::DEFAULT
    });
}
