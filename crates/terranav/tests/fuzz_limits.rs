//! The input limits of `terranav::io::limits`, one bad file each: over the
//! limit, refused naming the file and the limit (issue 15 item 3). The
//! fuzz tests (`fuzz_inputs.rs`) check that no mutated file gets past them.

mod common;

use std::path::Path;

use common::{small_params, temp_dir};
use terranav::Error;
use terranav::io::base::ReferenceBase;
use terranav::io::limits::{self, DEFAULT_MAX_CSV_BYTES, DEFAULT_MAX_CSV_LINES, ImageRole};
use terranav::io::map::Map;
use terranav::io::route::{Route, read_preliminary_flight};
use terranav::sim::Scenario;

/// Asserts an [`Error::InputLimit`] naming `file` and the limit `name`.
fn refused(result: Result<impl std::fmt::Debug, Error>, file: &Path, name: &str) {
    let err = result.expect_err("over the limit, accepted");
    let text = err.to_string();
    assert!(matches!(err, Error::InputLimit { .. }), "{text}");
    assert!(text.contains(&file.display().to_string()), "{text}");
    assert!(text.contains(name), "{text}");
}

#[test]
fn csv_files_over_their_limits_are_refused_naming_file_line_and_limit() {
    let dir = temp_dir("limits-csv");
    let path = dir.join("route.csv");
    let mut big = String::from("x_m,y_m,z_m\n");
    while big.len() as u64 <= DEFAULT_MAX_CSV_BYTES {
        big.push_str("1234567.125,7654321.125,50.000000\n");
    }
    std::fs::write(&path, &big).unwrap();
    refused(
        Route::read_csv(&path, None),
        &path,
        "InputLimits::max_csv_bytes",
    );

    let long = format!("x_m,y_m,z_m\n0,0,50\n1{},0,50\n", "0".repeat(9000));
    std::fs::write(&path, long).unwrap();
    let err = Route::read_csv(&path, None).unwrap_err().to_string();
    assert!(
        err.contains("line 3") && err.contains("max_csv_line_bytes"),
        "{err}"
    );

    let many = format!(
        "x_m,y_m,z_m\n{}",
        "0,0,50\n1,1,50\n".repeat(DEFAULT_MAX_CSV_LINES / 2)
    );
    std::fs::write(&path, many).unwrap();
    let err = Route::read_csv(&path, None).unwrap_err().to_string();
    assert!(
        err.contains(&format!("line {}", DEFAULT_MAX_CSV_LINES + 1))
            && err.contains("max_csv_lines"),
        "{err}"
    );

    let flight = dir.join("flight.csv");
    let wide = format!("image,x_m,y_m,z_m,heading_deg{}\n", ",extra".repeat(20));
    std::fs::write(&flight, wide).unwrap();
    refused(read_preliminary_flight(&flight), &flight, "max_csv_fields");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_scenario_over_1_mib_is_refused() {
    let dir = temp_dir("limits-toml");
    let path = dir.join("big.toml");
    let text = format!("# {}\n[map]\npath = \"m.tif\"\n", "x".repeat(1 << 20));
    std::fs::write(&path, text).unwrap();
    refused(Scenario::load(&path), &path, "InputLimits::max_toml_bytes");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bombs_as_maps_are_refused_by_the_map_budget() {
    let bombs = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz/bombs");
    let png = bombs.join("png_60000x60000.png");
    refused(Map::open(&png, Some(0.5)), &png, "--max-map-mpx");
    // A TIFF map is read by window: it opens, and reading it whole (or any
    // window over the budget) is refused.
    let tif = bombs.join("tiff_deflate_60000x60000.tif");
    let map = Map::open(&tif, Some(0.5)).unwrap();
    refused(map.to_image(), &tif, "--max-map-mpx");
    refused(map.read_window(0, 0, 60_000, 10_000), &tif, "--max-map-mpx");
    // 20 000² = 400 Mpx is over the 268 Mpx map budget too.
    let tif = bombs.join("tiff_deflate_20000x20000.tif");
    refused(
        limits::check_image_size(&tif, 20_000, 20_000, ImageRole::Map),
        &tif,
        "max_map_pixels",
    );
}

fn sql(path: &Path, statement: &str) {
    let conn = rusqlite::Connection::open(path).unwrap();
    conn.execute_batch(statement).unwrap();
}

/// Removes the folder of a test's base.
fn remove(base: &Path) {
    if let Some(dir) = base.parent() {
        let _ = std::fs::remove_dir_all(dir);
    }
}

fn written_base(name: &str) -> std::path::PathBuf {
    let (_, base) = common::small_base(7);
    let path = temp_dir(name).join("base.tnav");
    base.write(&path).unwrap();
    path
}

#[test]
fn a_base_text_value_over_the_limit_is_refused_before_reading() {
    let path = written_base("limits-base-text");
    sql(
        &path,
        "UPDATE meta SET value = value || printf('%2000000s', '') WHERE key = 'global_profile';",
    );
    refused(
        ReferenceBase::open(&path, Some(&small_params())),
        &path,
        "InputLimits::max_base_text_bytes",
    );
    remove(&path);
}

#[test]
fn a_blob_of_another_size_than_its_parameters_give_is_refused_before_reading() {
    let path = written_base("limits-base-blob");
    // A 50 MB blob where the parameters give 8 + 104² bytes.
    sql(
        &path,
        "UPDATE images SET data = zeroblob(50000000) WHERE kind = 'fine' AND seq = 1;",
    );
    let err = ReferenceBase::open(&path, None).unwrap_err().to_string();
    assert!(
        err.contains("checkpoint 1 fine image") && err.contains("50000000 bytes"),
        "{err}"
    );
    assert!(err.contains("expected 10824 bytes"), "{err}");
    remove(&path);
}

#[test]
fn an_orientation_blob_in_the_old_f32_layout_is_refused_naming_the_8_bit_size() {
    let path = written_base("limits-base-orientation");
    let m = small_params().structural_px();
    // Schema version 3's 12·M² bytes where version 4 stores 24 + 3·M².
    sql(
        &path,
        &format!(
            "UPDATE images SET data = zeroblob({}) WHERE kind = 'orientation' AND seq = 2;",
            12 * m * m
        ),
    );
    let err = ReferenceBase::open(&path, None).unwrap_err().to_string();
    assert!(
        err.contains("checkpoint 2 orientation image")
            && err.contains(&format!("{} bytes", 12 * m * m))
            && err.contains(&format!("expected {} bytes", 24 + 3 * m * m)),
        "{err}"
    );
    remove(&path);
}

#[test]
fn a_blob_claiming_more_bytes_than_the_file_has_is_refused_before_reading() {
    let path = written_base("limits-base-claim");
    let mut bytes = std::fs::read(&path).unwrap();
    let len = bytes.len();
    // In each record header, the fine blob's serial type 2·10824 + 12 =
    // 21660 is the varint 81 A9 1C; 81 FF 7E declares a blob of
    // (2 080 766 − 12) / 2 = 1 040 377 bytes, more than the whole file.
    let claim = [0x81u8, 0xA9, 0x1C];
    let at: Vec<usize> = (0..len - 3).filter(|&i| bytes[i..i + 3] == claim).collect();
    assert!(!at.is_empty());
    for i in at {
        bytes[i + 1] = 0xFF;
        bytes[i + 2] = 0x7E;
    }
    assert!(1_040_377 > len);
    std::fs::write(&path, &bytes).unwrap();
    // SQLite finds the record header inconsistent with its cell (the
    // columns would end past the payload) when the sizes are checked, before
    // any blob is read.
    let err = ReferenceBase::open(&path, None).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, Error::BaseCorrupt { .. }), "{text}");
    assert!(text.contains("the sizes of the image blobs"), "{text}");
    remove(&path);
}
