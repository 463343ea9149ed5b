//! Mutation fuzzing of every reader of a user file (issue 15 item 4):
//! seeded mutations of real, valid inputs (see `fuzz_common`) through PNG
//! and JPEG frame decoding, TIFF frame decoding, the GeoTIFF reader (tags,
//! georeference, nodata, metadata, pixels), the route and preliminary
//! flight CSV readers, the scenario TOML and the reference base (flipped
//! bytes of a real base file). The property, on every input: no panic, an
//! error or a valid result (an image within the pixel budget with finite
//! pixels, a route of ≥ 2 finite waypoints, a base whose fine images all
//! have their side…), and never a heap above the budget: the heap of this
//! test binary is capped ([`HEAP_BUDGET`]) by a counting allocator, so an
//! input that makes a reader allocate past it aborts the run.
//!
//! `corpus_replays` runs the same properties on every file of
//! `tests/data/fuzz/` (the minimal inputs the fuzzers found, and the
//! decompression bombs), and the bombs test that each is refused naming
//! its limit.

mod fuzz_common;

use std::path::{Path, PathBuf};
use std::sync::{Once, OnceLock};

use cap::Cap;
use fuzz_common::Target;
use terranav::Error;
use terranav::io::base::ReferenceBase;
use terranav::io::frame;
use terranav::io::limits::{self, InputLimits};
use terranav::io::map::Map;
use terranav::io::route::{self, Route};
use terranav::io::tiff::{TiffFile, Window};
use terranav::sim::Scenario;

#[global_allocator]
static HEAP: Cap<std::alloc::System> = Cap::new(std::alloc::System, usize::MAX);

/// Most heap this binary may hold at once, all tests together (two run in
/// parallel): the TIFF reader's own limits allow a 256 MiB block and a
/// 64 MiB cache per open file; the test's frame and map budgets are 4 Mpx.
const HEAP_BUDGET: usize = 1 << 30;

/// The budgets in force in this binary.
const TEST_LIMITS: InputLimits = InputLimits {
    max_frame_pixels: 1 << 22,
    max_map_pixels: 1 << 22,
    ..InputLimits::DEFAULT
};

fn setup() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        remove_stale_scratch();
        limits::set_input_limits(TEST_LIMITS);
        HEAP.set_limit(HEAP.allocated() + HEAP_BUDGET)
            .expect("heap already above the budget");
    });
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch_root() -> PathBuf {
    // Memory-backed where there is one: thousands of small writes.
    let shm = Path::new("/dev/shm");
    if shm.is_dir() {
        shm.to_path_buf()
    } else {
        std::env::temp_dir()
    }
}

/// Removes the scratch folders of earlier runs whose process has ended
/// (Linux: no `/proc/PID`).
fn remove_stale_scratch() {
    let Ok(entries) = std::fs::read_dir(scratch_root()) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(pid) = name.strip_prefix("terranav-fuzz-")
            && Path::new("/proc/self").exists()
            && !Path::new("/proc").join(pid).exists()
        {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// A scratch file `name` of this thread (tests run in parallel).
fn scratch(name: &str) -> PathBuf {
    let thread = format!("{:?}", std::thread::current().id())
        .replace(|c: char| !c.is_ascii_alphanumeric(), "");
    let dir = scratch_root()
        .join(format!("terranav-fuzz-{}", std::process::id()))
        .join(thread);
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

// ---- seeds ---------------------------------------------------------------

/// A `side`² 8-bit crop of the Atlanta orthophoto at (`x`, `y`).
fn atlanta_crop(x: u32, y: u32, side: u32) -> Vec<u8> {
    let mut tif =
        TiffFile::open(&repo().join("data/aerial/spacenet_atlanta_pan_0.5m.tif")).unwrap();
    let v = tif
        .read_f64(0, &[1], Window::new(x, y, side, side))
        .unwrap();
    let max = v[0].iter().copied().fold(1.0, f64::max);
    v[0].iter().map(|&s| (s / max * 255.0) as u8).collect()
}

fn encode(img: image::DynamicImage, format: image::ImageFormat) -> Vec<u8> {
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), format)
        .unwrap();
    out
}

fn png_jpeg_seeds() -> Vec<Vec<u8>> {
    let g = atlanta_crop(400, 400, 32);
    let gray = image::GrayImage::from_raw(32, 32, g.clone()).unwrap();
    let rgb = image::RgbImage::from_fn(24, 24, |x, y| {
        let v = g[(y * 32 + x) as usize];
        image::Rgb([v, v / 2 + 40, 255 - v])
    });
    let g16 = image::ImageBuffer::<image::Luma<u16>, _>::from_fn(16, 16, |x, y| {
        image::Luma([u16::from(g[(y * 32 + x) as usize]) * 257])
    });
    use image::{DynamicImage as D, ImageFormat as F};
    vec![
        encode(D::ImageLuma8(gray.clone()), F::Png),
        encode(D::ImageRgb8(rgb.clone()), F::Png),
        encode(D::ImageLuma16(g16), F::Png),
        encode(D::ImageLuma8(gray), F::Jpeg),
        encode(D::ImageRgb8(rgb), F::Jpeg),
    ]
}

fn gis(name: &str) -> Vec<u8> {
    std::fs::read(repo().join("crates/terranav/tests/data/gis").join(name)).unwrap()
}

fn tiff_seeds() -> Vec<Vec<u8>> {
    [
        "issue_u16_lzw_no_eoi.tif",
        "u16_1b_tiled_deflate_p2_be.tif",
        "u8_3b_cog.tif",
        "issue_rgbn_lzw_utm.tif",
        "issue_6band_u8.tif",
        "issue_u16_lzw_planar.tif",
        "f32_1b_striped_lzw_p3_nodata_nan.tif",
    ]
    .map(gis)
    .to_vec()
}

/// A georeferenced map for lat/lon routes: a 128² crop of Atlanta (UTM).
fn geo_map() -> &'static Map {
    static MAP: OnceLock<Map> = OnceLock::new();
    MAP.get_or_init(|| {
        Map::open(
            &repo().join("data/aerial/spacenet_atlanta_pan_0.5m.tif"),
            None,
        )
        .unwrap()
    })
}

// ---- properties ----------------------------------------------------------

fn check_gray(image: &terranav::GrayImage, budget: u64) -> Result<(), String> {
    let n = (image.width() * image.height()) as u64;
    if n == 0 || n > budget {
        return Err(format!(
            "{}×{} image accepted",
            image.width(),
            image.height()
        ));
    }
    if let Some(v) = image.pixels().iter().find(|v| !v.is_finite()) {
        return Err(format!("non-finite pixel {v}"));
    }
    Ok(())
}

/// PNG/JPEG bytes decoded in memory, then as a frame file.
fn check_png_jpeg(bytes: &[u8]) -> Result<(), String> {
    setup();
    let path = Path::new("fuzz.img");
    let budget = TEST_LIMITS.max_frame_pixels;
    if let Ok(img) = limits::decode_png_jpeg(path, bytes, budget, "test budget") {
        let n = u64::from(img.width()) * u64::from(img.height());
        if n > budget {
            return Err(format!(
                "{}×{} decoded over the budget",
                img.width(),
                img.height()
            ));
        }
        if let Ok(g) = terranav::imagery::grayscale(&img) {
            check_gray(&g, budget)?;
        }
    }
    Ok(())
}

/// A file read as a frame (PNG, JPEG or TIFF).
fn check_frame_file(bytes: &[u8]) -> Result<(), String> {
    setup();
    let path = scratch("frame.img");
    std::fs::write(&path, bytes).unwrap();
    match frame::read_gray(&path) {
        Ok(g) => check_gray(&g, TEST_LIMITS.max_frame_pixels),
        Err(_) => Ok(()),
    }
}

/// A TIFF file through the tag reader (every accessor, overviews) and the
/// GeoTIFF map reader.
fn check_geotiff(bytes: &[u8]) -> Result<(), String> {
    setup();
    let path = scratch("map.tif");
    std::fs::write(&path, bytes).unwrap();
    if let Ok(mut tif) = TiffFile::open(&path) {
        let _ = (
            tif.geo_tags(),
            tif.transform(),
            tif.metadata(),
            tif.color_interps(),
        );
        let _ = (tif.nodata(1), tif.band_description(1), tif.compression());
        for level in 0..=tif.overview_count() {
            let _ = tif.level_size(level);
            let _ = tif.read_f64(level, &[1], Window::new(0, 0, 8, 8));
        }
    }
    if let Ok(map) = Map::open(&path, None) {
        // A map is read by window: reading it whole is within the budget
        // or refused.
        if let Ok(image) = map.to_image() {
            check_gray(&image, TEST_LIMITS.max_map_pixels)?;
        }
        let b = map.bounds_m();
        if !b.iter().all(|v| v.is_finite()) {
            return Err(format!("map bounds {b:?}"));
        }
    }
    Ok(())
}

fn check_route(bytes: &[u8]) -> Result<(), String> {
    setup();
    let path = scratch("route.csv");
    std::fs::write(&path, bytes).unwrap();
    for map in [None, Some(geo_map())] {
        let Ok(route) = Route::read_csv(&path, map) else {
            continue;
        };
        let w = route.waypoints();
        if w.len() < 2 {
            return Err(format!("route of {} waypoints", w.len()));
        }
        if !w
            .iter()
            .all(|p| p.x_m.is_finite() && p.y_m.is_finite() && p.z_m.is_finite())
        {
            return Err("non-finite waypoint".into());
        }
        // As `terranav base build` does: inside the map, then checkpoints.
        if route.check_inside(geo_map()).is_ok() {
            let cps = route.checkpoints(30.0).map_err(|e| e.to_string())?;
            if cps.is_empty() {
                return Err("no checkpoints on a valid route".into());
            }
        }
    }
    Ok(())
}

fn check_flight(bytes: &[u8]) -> Result<(), String> {
    setup();
    let path = scratch("flight/flight.csv");
    let dir = path.parent().unwrap();
    std::fs::create_dir_all(dir).unwrap();
    for f in ["f0.png", "f1.png"] {
        std::fs::write(dir.join(f), b"").unwrap();
    }
    std::fs::write(&path, bytes).unwrap();
    if let Ok(frames) = route::read_preliminary_flight(&path) {
        if frames.is_empty() {
            return Err("no frames accepted".into());
        }
        for f in &frames {
            if !(f.x_m.is_finite() && f.heading_deg.is_finite() && f.image.is_file()) {
                return Err(format!("bad frame accepted: {f:?}"));
            }
        }
    }
    Ok(())
}

fn check_scenario(bytes: &[u8]) -> Result<(), String> {
    setup();
    let text = String::from_utf8_lossy(bytes);
    let _ = Scenario::parse(&text, Path::new("fuzz.toml"));
    Ok(())
}

fn check_base(bytes: &[u8]) -> Result<(), String> {
    setup();
    let path = scratch("base.tnav");
    std::fs::write(&path, bytes).unwrap();
    let Ok(base) = ReferenceBase::open(&path, None) else {
        return Ok(());
    };
    if base.checkpoints.is_empty() {
        return Err("a base without checkpoints opened".into());
    }
    let side = base.params.fine_px();
    for i in 0..base.checkpoints.len() {
        if let Ok(f) = base.fine(i)
            && f.side() != side
        {
            return Err(format!(
                "fine image {i} of side {} (expected {side})",
                f.side()
            ));
        }
    }
    let _ = base.verify();
    Ok(())
}

// ---- targets -------------------------------------------------------------

/// Recomputes the CRC of every complete PNG chunk, so that a mutation
/// inside a chunk reaches the decoder instead of its CRC check.
fn fix_png_crcs(d: &mut [u8]) {
    if !d.starts_with(b"\x89PNG") {
        return;
    }
    let mut at = 8;
    while at + 12 <= d.len() {
        let len = u32::from_be_bytes([d[at], d[at + 1], d[at + 2], d[at + 3]]) as usize;
        let end = at + 8 + len;
        if end + 4 > d.len() {
            break;
        }
        let mut crc = flate2::Crc::new();
        crc.update(&d[at + 4..end]);
        d[end..end + 4].copy_from_slice(&crc.sum().to_be_bytes());
        at = end + 4;
    }
}

const PNG_JPEG_DICT: &[&[u8]] = &[
    b"IHDR",
    b"IDAT",
    b"IEND",
    b"PLTE",
    b"tRNS",
    b"iCCP",
    b"zTXt",
    b"acTL",
    b"fcTL",
    b"\xff\xd8",
    b"\xff\xc0",
    b"\xff\xc2",
    b"\xff\xc4",
    b"\xff\xda",
    b"\xff\xdb",
    b"\xff\xdd",
    b"\xff\xd9",
    b"\xff\xe1",
    b"\xff\xff\xff\xff",
    b"\0\0\0\0",
];

const TIFF_DICT: &[&[u8]] = &[
    b"\x00\x01",
    b"\x01\x01",
    b"\x11\x01",
    b"\x17\x01",
    b"\x42\x01",
    b"\x43\x01",
    b"\x44\x01",
    b"\x45\x01",
    b"\x0e\x83",
    b"\x82\x84",
    b"\xaf\x87",
    b"\x81\xa4",
    b"\x10\x00",
    b"\x04\x00",
    b"\xff\xff\xff\xff",
    b"\0\0\0\0",
    b"\x80\0\0\0",
];

const CSV_DICT: &[&[u8]] = &[
    b"NaN",
    b"inf",
    b"-inf",
    b"1e309",
    b"-0",
    b",",
    b"\n",
    b"#",
    "\u{feff}".as_bytes(),
    b"\r\n",
    b"x_m,y_m,z_m\n",
    b"lat,lon,alt_m\n",
    b"33.6,-84.4,50\n",
    b"\"",
    b"1e15",
    b"999999999999999999999",
    b"f0.png",
    b"../",
    b"/",
    b"\0",
    "é".as_bytes(),
];

const TOML_DICT: &[&[u8]] = &[
    b"[",
    b"]",
    b"[[",
    b"]]",
    b"=",
    b"\"",
    b"'''",
    b"nan",
    b"inf",
    b"-inf",
    b"1e400",
    b"-0",
    b"true",
    b"{",
    b"}",
    b"[map]\n",
    b"\n",
    b"#",
    b"\\u0000",
    b"a.b.c = 1\n",
    b"x = [",
    b"x = {a = ",
    b"18446744073709551616",
    b"-9223372036854775809",
    b"1979-05-27T07:32:00Z",
    b"\"\"\"",
];

#[test]
fn fuzz_png_jpeg_frames() {
    Target {
        name: "png_jpeg",
        seeds: png_jpeg_seeds(),
        dict: PNG_JPEG_DICT,
        fixup: Some(fix_png_crcs),
        check: &check_png_jpeg,
    }
    .run(fuzz_common::cases(20000));
}

#[test]
fn fuzz_tiff_frames() {
    Target {
        name: "tiff_frame",
        seeds: tiff_seeds(),
        dict: TIFF_DICT,
        fixup: None,
        check: &check_frame_file,
    }
    .run(fuzz_common::cases(8000));
}

#[test]
fn fuzz_geotiff_reader() {
    Target {
        name: "geotiff",
        seeds: tiff_seeds(),
        dict: TIFF_DICT,
        fixup: None,
        check: &check_geotiff,
    }
    .run(fuzz_common::cases(8000));
}

#[test]
fn fuzz_route_csv() {
    let seeds = ["atlanta_lawnmower.csv", "vegas_lawnmower.csv"]
        .map(|f| std::fs::read(repo().join("data/routes").join(f)).unwrap())
        .to_vec();
    // A lat/lon route inside the Atlanta map, from its own conversion.
    let m = geo_map();
    let mut geo = String::from("lat,lon,alt_m\n");
    for (x, y) in [(-100.0, -100.0), (100.0, -100.0), (100.0, 100.0)] {
        let (lat, lon) = m.lat_lon_from_local(x, y).unwrap();
        geo.push_str(&format!("{lat:.7},{lon:.7},50\n"));
    }
    let mut seeds = seeds;
    seeds.push(geo.into_bytes());
    Target {
        name: "route",
        seeds,
        dict: CSV_DICT,
        fixup: None,
        check: &check_route,
    }
    .run(fuzz_common::cases(20000));
}

#[test]
fn fuzz_flight_csv() {
    let seed = b"# preliminary flight\nimage,x_m,y_m,z_m,heading_deg\n\
                 f0.png,0,0,50,0\nf1.png,10.5,-3,50.2,90\n"
        .to_vec();
    Target {
        name: "flight",
        seeds: vec![seed],
        dict: CSV_DICT,
        fixup: None,
        check: &check_flight,
    }
    .run(fuzz_common::cases(10000));
}

#[test]
fn fuzz_scenario_toml() {
    let seeds = ["atlanta.toml", "vegas.toml"]
        .map(|f| std::fs::read(repo().join("data/scenarios").join(f)).unwrap())
        .to_vec();
    Target {
        name: "scenario",
        seeds,
        dict: TOML_DICT,
        fixup: None,
        check: &check_scenario,
    }
    .run(fuzz_common::cases(20000));
}

/// A real base file: 3 checkpoints on a synthetic map, written by the
/// library.
fn base_seed() -> Vec<u8> {
    let map = fuzz_seed_map();
    let params = {
        let altitude_m = 16.0 / 30f64.to_radians().tan();
        let mut p = terranav::io::base::BaseParams::new(60.0, (64, 64), altitude_m).unwrap();
        p.signal.size = 16;
        p
    };
    let [x0, y0, x1, y1] = map.bounds_m();
    let (xm, ym) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let route = Route::new(vec![
        route::Waypoint {
            x_m: xm - 20.0,
            y_m: ym,
            z_m: 30.0,
        },
        route::Waypoint {
            x_m: xm + 20.0,
            y_m: ym,
            z_m: 30.0,
        },
    ])
    .unwrap();
    let cps = route.checkpoints(20.0).unwrap();
    let base = ReferenceBase::build(&map, &cps, &params, |_, _| {}).unwrap();
    let path = scratch("seed.tnav");
    base.write(&path).unwrap();
    std::fs::read(&path).unwrap()
}

/// A 160² map cut from Atlanta, 0.5 m/px.
fn fuzz_seed_map() -> Map {
    let px = atlanta_crop(300, 300, 160);
    let data = px.iter().map(|&v| f32::from(v) / 255.0).collect();
    let image = terranav::GrayImage::new(160, 160, data).unwrap();
    Map::from_image("atlanta-crop.png", image, None, 0.5).unwrap()
}

#[test]
fn fuzz_reference_base() {
    setup();
    Target {
        name: "base",
        seeds: vec![seed_base_file().to_vec()],
        dict: &[b"\xff\xff\xff\xff", b"\0\0\0\0", b"\x81\x80\x80\x80\x00"],
        fixup: None,
        check: &check_base,
    }
    .run(fuzz_common::cases(2000));
}

/// The base of [`base_seed`], built once.
fn seed_base_file() -> &'static [u8] {
    static SEED: OnceLock<Vec<u8>> = OnceLock::new();
    SEED.get_or_init(base_seed)
}

/// The parameters' JSON (`meta.params`) put into a copy of the seed base,
/// which is then opened, its fine images read and verified.
fn check_base_params(bytes: &[u8]) -> Result<(), String> {
    setup();
    let path = scratch("params.tnav");
    std::fs::write(&path, seed_base_file()).unwrap();
    let text = String::from_utf8_lossy(bytes);
    let conn = rusqlite::Connection::open(&path).unwrap();
    conn.execute("UPDATE meta SET value = ?1 WHERE key = 'params'", [&*text])
        .unwrap();
    drop(conn);
    check_base(&std::fs::read(&path).unwrap())
}

fn base_params_seed() -> Vec<u8> {
    let path = scratch("params-seed.tnav");
    std::fs::write(&path, seed_base_file()).unwrap();
    let conn = rusqlite::Connection::open(&path).unwrap();
    conn.query_row("SELECT value FROM meta WHERE key = 'params'", [], |r| {
        r.get::<_, String>(0)
    })
    .unwrap()
    .into_bytes()
}

const JSON_DICT: &[&[u8]] = &[
    b"1e-300",
    b"1e300",
    b"-1",
    b"0",
    b"0.0",
    b"1e-12",
    b"null",
    b"true",
    b"[]",
    b"{}",
    b"\"",
    b",",
    b":",
    b"18446744073709551615",
    b"4294967296",
    b"65536",
    b"-0",
    b"\"size\":",
    b"\"fraction\":",
    b"\"fine_factor\":",
    b"\"search_fraction\":",
];

#[test]
fn fuzz_base_params_json() {
    setup();
    seed_base_file();
    Target {
        name: "base_params",
        seeds: vec![base_params_seed()],
        dict: JSON_DICT,
        fixup: None,
        check: &check_base_params,
    }
    .run(fuzz_common::cases(1500));
}

// ---- the corpus and the bombs --------------------------------------------

fn corpus(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = repo().join("crates/terranav/tests/data/fuzz").join(target);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries.map(|e| e.unwrap().path()).collect();
    files.sort();
    files
        .into_iter()
        .filter(|p| p.extension().is_none_or(|e| e != "md"))
        .map(|p| {
            let b = std::fs::read(&p).unwrap();
            (p, b)
        })
        .collect()
}

#[test]
fn corpus_replays() {
    setup();
    let targets: [(&str, &fuzz_common::Check); 9] = [
        ("png_jpeg", &check_png_jpeg),
        ("tiff_frame", &check_frame_file),
        ("bombs", &check_frame_file),
        ("geotiff", &check_geotiff),
        ("route", &check_route),
        ("flight", &check_flight),
        ("scenario", &check_scenario),
        ("base", &check_base),
        ("base_params", &check_base_params),
    ];
    let mut n = 0;
    for (target, check) in targets {
        for (path, bytes) in corpus(target) {
            if let Err(e) = check(&bytes) {
                panic!("{}: {e}", path.display());
            }
            n += 1;
        }
    }
    assert!(n > 0, "the corpus tests/data/fuzz/ is empty");
}

/// Every bomb of the corpus (`bombs/`) is refused as a frame, naming the
/// pixel budget.
#[test]
fn decompression_bombs_are_refused_naming_the_budget() {
    setup();
    let bombs = corpus("bombs");
    assert!(bombs.len() >= 3, "{bombs:?}");
    for (path, _) in bombs {
        let err = frame::read_gray(&path).expect_err("a bomb was decoded");
        match &err {
            Error::InputLimit {
                limit, unit, name, ..
            } => {
                assert_eq!(*limit, TEST_LIMITS.max_frame_pixels, "{err}");
                assert_eq!(unit, "px");
                assert!(name.contains("--max-frame-mpx"), "{err}");
            }
            other => panic!("{}: not refused by the budget: {other}", path.display()),
        }
    }
}
