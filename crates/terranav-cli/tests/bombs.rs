//! Decompression bombs against the binary (issue 15 item 3): PNG, JPEG and
//! TIFF frames whose headers declare 20 000² or 60 000² px, and the issue's
//! own case, a real 20 000² PNG of zeros (≈ 390 kB, 1.96 GB of peak memory
//! in `terranav signal` before the frame budget), are refused naming the
//! limit and its flag, within 100 MB of peak resident memory of the child
//! process; the flag raises the budget; a PNG bomb read as a map is refused
//! by the map budget, and a TIFF one, read by window like any GeoTIFF map,
//! decodes only the tiles under each checkpoint (refused as the flat
//! terrain it is, within the same memory).
//!
//! Peak memory is the child's maximum resident set size from the kernel
//! (`getrusage` of the waited-for child), read through GNU time
//! (`/usr/bin/time -f %M`) or, where that is missing, Python's
//! `resource.getrusage(RUSAGE_CHILDREN)`; the test fails when neither is
//! there.

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::{DATA, stderr, temp_dir};

/// Peak resident memory allowed for a refused bomb.
const MAX_RSS_KB: u64 = 100 * 1024;

const MARK: &str = "TERRANAV_PEAK_RSS_KB=";

fn bombs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../terranav/tests/data/fuzz/bombs")
}

/// Runs the binary with `args`; returns its output (the measuring line
/// removed from stderr) and its peak resident memory in KiB.
fn run_measured(args: &[&str]) -> (Output, u64) {
    let bin = env!("CARGO_BIN_EXE_terranav");
    let mut cmd = if Path::new("/usr/bin/time").is_file() {
        let mut c = Command::new("/usr/bin/time");
        c.arg("-f").arg(format!("{MARK}%M")).arg(bin);
        c
    } else {
        let python = std::env::var("TERRANAV_INTEROP_PYTHON").unwrap_or_else(|_| "python3".into());
        let mut c = Command::new(python);
        c.arg("-c")
            .arg(format!(
                "import resource, subprocess, sys\n\
                 r = subprocess.run(sys.argv[1:])\n\
                 print('{MARK}%d' % resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, file=sys.stderr)\n\
                 sys.exit(r.returncode)"
            ))
            .arg(bin);
        c
    };
    let mut out = cmd
        .args(args)
        .output()
        .expect("neither /usr/bin/time nor python3 can measure the child's peak memory");
    let err = stderr(&out);
    let kb = err
        .lines()
        .find_map(|l| l.strip_prefix(MARK))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("no peak memory reported: {err}"));
    let rest: Vec<&str> = err.lines().filter(|l| !l.starts_with(MARK)).collect();
    out.stderr = rest.join("\n").into_bytes();
    (out, kb)
}

/// The bomb: a real 20 000 × 20 000 8-bit grey PNG of zeros (every
/// row compressed, ≈ 390 kB).
fn full_png_bomb(path: &Path, side: u32) {
    let mut idat = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::best());
    let row = vec![0u8; side as usize + 1];
    for _ in 0..side {
        idat.write_all(&row).unwrap();
    }
    let idat = idat.finish().unwrap();
    let chunk = |out: &mut Vec<u8>, kind: &[u8], data: &[u8]| {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut crc = flate2::Crc::new();
        crc.update(kind);
        crc.update(data);
        out.extend_from_slice(kind);
        out.extend_from_slice(data);
        out.extend_from_slice(&crc.sum().to_be_bytes());
    };
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&side.to_be_bytes());
    ihdr.extend_from_slice(&side.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]);
    chunk(&mut png, b"IHDR", &ihdr);
    chunk(&mut png, b"IDAT", &idat);
    chunk(&mut png, b"IEND", b"");
    std::fs::write(path, png).unwrap();
}

#[test]
fn frame_bombs_are_refused_within_100_mb_naming_the_budget() {
    let dir = temp_dir("bombs");
    let full = dir.join("zeros_20000x20000.png");
    full_png_bomb(&full, 20_000);
    let size = std::fs::metadata(&full).unwrap().len();
    assert!(size < 500_000, "{size}");
    let mut bombs: Vec<PathBuf> = std::fs::read_dir(bombs_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    bombs.sort();
    assert!(bombs.len() >= 6, "{bombs:?}");
    bombs.push(full);
    let out_csv = dir.join("signal.csv");
    for bomb in &bombs {
        let (out, kb) = run_measured(&[
            "signal",
            bomb.to_str().unwrap(),
            "--out",
            out_csv.to_str().unwrap(),
        ]);
        let err = stderr(&out);
        eprintln!(
            "{}: peak RSS {:.1} MB",
            bomb.file_name().unwrap().to_string_lossy(),
            kb as f64 / 1024.0
        );
        assert!(!out.status.success(), "{}: decoded", bomb.display());
        assert!(!err.contains("panicked"), "{err}");
        for needle in ["declared image size", "max_frame_pixels", "--max-frame-mpx"] {
            assert!(err.contains(needle), "{}: {err}", bomb.display());
        }
        assert!(kb < MAX_RSS_KB, "{}: peak RSS {kb} KiB", bomb.display());
        assert!(!out_csv.exists());
    }
}

#[test]
fn the_flag_raises_the_frame_budget() {
    let dir = temp_dir("bomb-flag");
    let out_csv = dir.join("signal.csv");
    // A 20 000² header with four rows of data: within a 400 Mpx budget it
    // is decoded, and fails as truncated (not by the budget).
    let bomb = bombs_dir().join("png_20000x20000.png");
    let (out, _) = run_measured(&[
        "signal",
        bomb.to_str().unwrap(),
        "--max-frame-mpx",
        "400",
        "--out",
        out_csv.to_str().unwrap(),
    ]);
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(err.contains("cannot decode image"), "{err}");
    assert!(!err.contains("max_frame_pixels"), "{err}");
    let out = common::terranav(&["signal", "x.png", "--max-frame-mpx", "0", "--out", "o.csv"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("pixel budget"), "{}", stderr(&out));
}

#[test]
fn a_bomb_read_as_a_map_is_refused_by_the_map_budget() {
    let dir = temp_dir("bomb-map");
    let route = format!("{DATA}/routes/atlanta_lawnmower.csv");
    for name in ["png_60000x60000.png", "tiff_deflate_60000x60000.tif"] {
        let bomb = bombs_dir().join(name);
        let base = dir.join("base.tnav");
        let (out, kb) = run_measured(&[
            "base",
            "build",
            "--decoys",
            "0",
            "--map",
            bomb.to_str().unwrap(),
            "--gsd-m",
            "0.5",
            "--route",
            &route,
            "--spacing-m",
            "30",
            "--altitude-m",
            "50",
            "--out",
            base.to_str().unwrap(),
        ]);
        let err = stderr(&out);
        assert!(!out.status.success(), "{name}");
        assert!(!err.contains("panicked"), "{name}: {err}");
        let needles: &[&str] = if name.ends_with(".tif") {
            &["flat terrain"]
        } else {
            &["declared image size", "max_map_pixels", "--max-map-mpx"]
        };
        for needle in needles {
            assert!(err.contains(needle), "{name}: {err}");
        }
        assert!(kb < MAX_RSS_KB, "{name}: peak RSS {kb} KiB");
        assert!(!base.exists());
    }
}
