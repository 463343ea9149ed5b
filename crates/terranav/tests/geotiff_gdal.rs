//! terranav's TIFF reader against GDAL: golden GeoTIFFs written by GDAL and
//! read back by rasterio (`scripts/gis/make_matrix.py`), compared pixel for
//! pixel (integers exact, floats bit for bit), with the georeference to
//! 1e-9 of GDAL's transform, the nodata value, the colour interpretation and
//! the overviews. Layouts GDAL writes that the reader refuses must give an
//! error naming the file and the feature.
//!
//! A small subset is committed under `tests/data/gis/`. The whole matrix is
//! made by `scripts/test.sh` into `target/gis-matrix` and passed in
//! `TERRANAV_GIS_MATRIX`: when that variable is set, a missing matrix fails
//! the test; when it is absent (plain `cargo test`) the matrix test is
//! skipped with a note.

use std::path::{Path, PathBuf};

use serde_json::Value;
use terranav::Error;
use terranav::SignalConfig;
use terranav::imagery::structural_image;
use terranav::io::frame::read_gray;
use terranav::io::map::Map;
use terranav::io::tiff::{Band, Limits, Samples, TiffFile, Window};
use terranav::{Linearization, Signal};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gis")
}

/// The samples as little-endian bytes, as the golden `.bin` files hold them.
fn le_bytes(s: &Samples) -> Vec<u8> {
    match s {
        Samples::U8(v) => v.clone(),
        Samples::I8(v) => v.iter().map(|&x| x as u8).collect(),
        Samples::U16(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        Samples::I16(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        Samples::U32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        Samples::I32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        Samples::U64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        Samples::I64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        Samples::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        Samples::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}

fn close_transform(got: &[f64; 6], want: &[f64]) -> bool {
    got.iter()
        .zip(want)
        .all(|(g, w)| (g - w).abs() <= 1e-9 * w.abs().max(1.0))
}

/// Reads every band of a level and compares it with a golden `.bin`.
fn same_pixels(tif: &mut TiffFile, level: usize, bin: &Path) -> Result<(), String> {
    let (w, h) = tif.level_size(level).map_err(|e| e.to_string())?;
    let bands: Vec<usize> = (1..=tif.band_count()).collect();
    let got = tif
        .read(level, &bands, Window::new(0, 0, w, h))
        .map_err(|e| format!("level {level}: {e}"))?;
    let got: Vec<u8> = got.iter().flat_map(le_bytes).collect();
    let want = std::fs::read(bin).map_err(|e| format!("{}: {e}", bin.display()))?;
    if got == want {
        return Ok(());
    }
    let bps = tif.sample_type().bytes();
    let first = got
        .iter()
        .zip(&want)
        .position(|(a, b)| a != b)
        .unwrap_or(got.len().min(want.len()));
    let px = first / bps;
    let per_band = (w * h) as usize;
    Err(format!(
        "level {level}: pixels differ from GDAL's ({} vs {} bytes); first at band {}, pixel ({}, {})",
        got.len(),
        want.len(),
        px / per_band + 1,
        px % per_band % w as usize,
        px % per_band / w as usize
    ))
}

/// Checks one golden case; `Err` says what differs.
fn check_case(dir: &Path, meta: &Value) -> Result<(), String> {
    let tif_path = dir.join(meta["tif"].as_str().unwrap());
    let kind = meta["kind"].as_str().unwrap();
    if kind == "refused" {
        let feature = meta["feature"].as_str().unwrap();
        let result = TiffFile::open(&tif_path).and_then(|mut t| {
            let (w, h) = (t.width(), t.height());
            t.read(0, &[1], Window::new(0, 0, w, h))
        });
        return match result {
            Ok(_) => Err(format!("read, but GDAL-written {feature} must be refused")),
            Err(e @ Error::TiffUnsupported { .. }) => {
                let msg = e.to_string();
                let name = tif_path.file_name().unwrap().to_string_lossy();
                if msg.contains(feature) && msg.contains(name.as_ref()) {
                    Ok(())
                } else {
                    Err(format!("error {msg:?} must name the file and {feature:?}"))
                }
            }
            Err(e) => Err(format!("refused with the wrong kind of error: {e}")),
        };
    }
    let mut tif = TiffFile::open(&tif_path).map_err(|e| e.to_string())?;
    let num = |k: &str| meta[k].as_u64().unwrap();
    let got = (tif.width(), tif.height(), tif.band_count());
    let want = (
        num("width") as u32,
        num("height") as u32,
        num("count") as usize,
    );
    if got != want {
        return Err(format!("size/bands {got:?}, GDAL {want:?}"));
    }
    if tif.sample_type().name() != meta["dtype"].as_str().unwrap() {
        return Err(format!(
            "dtype {}, GDAL {}",
            tif.sample_type().name(),
            meta["dtype"]
        ));
    }
    let want_nodata: Option<f64> = meta["nodata"].as_str().map(|s| s.parse().unwrap());
    let got_nodata = tif.nodata(1);
    let nodata_ok = match (got_nodata, want_nodata) {
        (None, None) => true,
        (Some(a), Some(b)) => a == b || (a.is_nan() && b.is_nan()),
        _ => false,
    };
    if !nodata_ok {
        return Err(format!("nodata {got_nodata:?}, GDAL {want_nodata:?}"));
    }
    let want_t: Vec<f64> = meta["transform"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let got_t = tif
        .transform()
        .map_or([0.0, 1.0, 0.0, 0.0, 0.0, 1.0], |t| t.0);
    if !close_transform(&got_t, &want_t) {
        return Err(format!("transform {got_t:?}, GDAL {want_t:?}"));
    }
    let got_c: Vec<&str> = tif.color_interps().iter().map(|c| c.name()).collect();
    let want_c: Vec<&str> = meta["colorinterp"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    if got_c != want_c {
        return Err(format!("colour interpretation {got_c:?}, GDAL {want_c:?}"));
    }
    for (i, d) in meta["descriptions"].as_array().unwrap().iter().enumerate() {
        if tif.band_description(i + 1) != d.as_str() {
            return Err(format!(
                "band {} description {:?}, GDAL {d}",
                i + 1,
                tif.band_description(i + 1)
            ));
        }
    }
    same_pixels(&mut tif, 0, &dir.join(meta["data"].as_str().unwrap()))?;
    let ovr = meta["overviews"].as_array().unwrap();
    if tif.overview_count() != ovr.len() {
        return Err(format!(
            "{} overviews, GDAL {}",
            tif.overview_count(),
            ovr.len()
        ));
    }
    for (k, o) in ovr.iter().enumerate() {
        let level = k + 1;
        let size = tif.level_size(level).unwrap();
        let want = (
            o["width"].as_u64().unwrap() as u32,
            o["height"].as_u64().unwrap() as u32,
        );
        if size != want {
            return Err(format!("overview {k}: size {size:?}, GDAL {want:?}"));
        }
        let t: Vec<f64> = o["transform"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let got = tif
            .level_transform(level)
            .unwrap()
            .map_or([0.0; 6], |t| t.0);
        if !close_transform(&got, &t) {
            return Err(format!("overview {k}: transform {got:?}, GDAL {t:?}"));
        }
        same_pixels(&mut tif, level, &dir.join(o["data"].as_str().unwrap()))?;
    }
    Ok(())
}

/// Checks every case listed in `dir/index.json`; returns (golden, refused)
/// counts and panics listing every failure.
fn check_dir(dir: &Path) -> (usize, usize) {
    let index: Vec<String> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("index.json")).unwrap()).unwrap();
    assert!(!index.is_empty(), "{} lists no cases", dir.display());
    let (mut golden, mut refused, mut failures) = (0, 0, Vec::new());
    for name in &index {
        let meta: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap(),
        )
        .unwrap();
        match check_case(dir, &meta) {
            Ok(()) if meta["kind"] == "refused" => refused += 1,
            Ok(()) => golden += 1,
            Err(e) => failures.push(format!("{name}: {e}")),
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases in {} disagree with GDAL:\n{}",
        failures.len(),
        index.len(),
        dir.display(),
        failures.join("\n")
    );
    (golden, refused)
}

#[test]
fn committed_fixtures_agree_with_gdal() {
    let (golden, refused) = check_dir(&fixtures());
    assert!(
        golden >= 7 && refused >= 1,
        "{golden} golden, {refused} refused"
    );
}

#[test]
fn the_whole_matrix_agrees_with_gdal() {
    let Some(dir) = std::env::var_os("TERRANAV_GIS_MATRIX") else {
        eprintln!(
            "note: TERRANAV_GIS_MATRIX is not set: the GDAL matrix test is skipped \
             (scripts/test.sh makes the matrix and sets it)"
        );
        return;
    };
    let dir = PathBuf::from(dir);
    assert!(
        dir.join("index.json").exists(),
        "TERRANAV_GIS_MATRIX={} has no index.json: run scripts/gis/make_matrix.py {0}",
        dir.display()
    );
    let (golden, refused) = check_dir(&dir);
    eprintln!("{golden} golden and {refused} refused GeoTIFFs agree with GDAL");
    assert!(
        golden >= 400 && refused >= 5,
        "{golden} golden, {refused} refused"
    );
}

// ------------------------------------------------------ the issue's cases

#[test]
fn the_issues_bad_files_read_as_frames_and_maps() {
    let dir = fixtures();
    for name in [
        "issue_rgbn_lzw_utm.tif",
        "issue_u16_lzw_no_eoi.tif",
        "issue_6band_u8.tif",
        "issue_u16_lzw_planar.tif",
    ] {
        let path = dir.join(name);
        let frame = read_gray(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let map = Map::open(&path, None).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            frame.width() >= 48 && frame.height() == frame.width(),
            "{name}"
        );
        assert_eq!(map.crs().epsg(), Some(32616), "{name}");
    }
    // The 4-band file: bands by name; the fourth has no name GDAL knows.
    let tif = TiffFile::open(&dir.join("issue_rgbn_lzw_utm.tif")).unwrap();
    assert_eq!(tif.resolve_band(&Band::Blue).unwrap(), 3);
    let err = tif.resolve_band(&Band::Nir).unwrap_err();
    assert!(matches!(err, Error::UnknownBand { .. }));
    assert!(err.to_string().contains("4 undefined"), "{err}");
}

#[test]
fn windows_and_overviews_are_parts_of_the_whole() {
    let mut tif = TiffFile::open(&fixtures().join("u8_3b_cog.tif")).unwrap();
    assert_eq!(tif.overview_count(), 2);
    let whole = tif.read(0, &[1, 2, 3], Window::new(0, 0, 64, 64)).unwrap();
    for (x0, y0, w, h) in [
        (0, 0, 1, 1),
        (15, 15, 2, 2),
        (5, 40, 50, 17),
        (63, 0, 1, 64),
    ] {
        let part = tif.read(0, &[3, 1], Window::new(x0, y0, w, h)).unwrap();
        for (k, b) in [(0, 2), (1, 0)] {
            let (Samples::U8(p), Samples::U8(all)) = (&part[k], &whole[b]) else {
                panic!("uint8 expected")
            };
            for y in 0..h as usize {
                for x in 0..w as usize {
                    let want = all[(y0 as usize + y) * 64 + x0 as usize + x];
                    assert_eq!(p[y * w as usize + x], want);
                }
            }
        }
    }
    assert!(tif.read(0, &[1], Window::new(40, 0, 25, 1)).is_err());
    assert!(tif.read(0, &[4], Window::new(0, 0, 1, 1)).is_err());
    assert!(tif.read(3, &[1], Window::new(0, 0, 1, 1)).is_err());
    assert_eq!(tif.level_size(2).unwrap(), (16, 16));
}

// ------------------------------------------------------------- held out

/// The structural signal terranav makes of an image file (default
/// configuration, snake linearisation).
fn signal_of(path: &Path) -> Vec<f64> {
    let frame = read_gray(path).unwrap();
    let c = structural_image(&frame, &SignalConfig::default(), None).unwrap();
    Signal::linearize(&c, Linearization::Snake)
        .values()
        .to_vec()
}

#[test]
fn tiled_lzw_copies_give_the_structural_signals_of_plain_copies() {
    let dir = fixtures();
    for (plain, coded) in [
        ("heldout_rgb_plain.tif", "heldout_rgbn_lzw.tif"),
        ("heldout_pan_plain.tif", "heldout_pan_lzw.tif"),
    ] {
        let a = signal_of(&dir.join(plain));
        let b = signal_of(&dir.join(coded));
        assert_eq!(a, b, "{plain} vs {coded}");
        let ma = Map::open(&dir.join(plain), None).unwrap();
        let mb = Map::open(&dir.join(coded), None).unwrap();
        assert_eq!(
            ma.to_image().unwrap().pixels(),
            mb.to_image().unwrap().pixels(),
            "{plain} vs {coded}"
        );
    }
}

// ------------------------------------------------------- bounded inputs

/// A little-endian classic TIFF of one IFD with `entries` (tag, type,
/// count, value), values that do not fit inline appended.
fn tiff_bytes(entries: &[(u16, u16, Vec<u32>)], tail: &[u8]) -> Vec<u8> {
    let mut out = b"II*\0".to_vec();
    out.extend(8u32.to_le_bytes());
    let ifd_len = 2 + 12 * entries.len() + 4;
    let mut extra: Vec<u8> = Vec::new();
    let mut body = (entries.len() as u16).to_le_bytes().to_vec();
    for (tag, typ, values) in entries {
        body.extend(tag.to_le_bytes());
        body.extend(typ.to_le_bytes());
        body.extend((values.len() as u32).to_le_bytes());
        let bytes: Vec<u8> = if *typ == 3 {
            values
                .iter()
                .flat_map(|&v| (v as u16).to_le_bytes())
                .collect()
        } else {
            values.iter().flat_map(|v| v.to_le_bytes()).collect()
        };
        if bytes.len() <= 4 {
            let mut v = bytes.clone();
            v.resize(4, 0);
            body.extend(v);
        } else {
            let at = 8 + ifd_len + extra.len();
            body.extend((at as u32).to_le_bytes());
            extra.extend(bytes);
        }
    }
    body.extend(0u32.to_le_bytes());
    out.extend(body);
    out.extend(extra);
    out.extend(tail);
    out
}

fn temp(name: &str, bytes: &[u8]) -> PathBuf {
    let p = std::env::temp_dir().join(format!("terranav-gis-{}-{name}", std::process::id()));
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn decompression_bombs_are_refused_naming_the_limit() {
    // One 1 000 000² px strip: its decoded size is over the block limit.
    let strip = tiff_bytes(
        &[
            (256, 4, vec![1_000_000]),
            (257, 4, vec![1_000_000]),
            (258, 3, vec![8]),
            (259, 3, vec![8]),
            (262, 3, vec![1]),
            (273, 4, vec![0]),
            (279, 4, vec![16]),
        ],
        &[0; 16],
    );
    let p = temp("bomb-strip.tif", &strip);
    let err = TiffFile::open(&p).unwrap_err();
    assert!(matches!(err, Error::TiffLimit { .. }), "{err}");
    assert!(err.to_string().contains("Limits::max_block_bytes"), "{err}");
    assert!(err.to_string().contains("bomb-strip.tif"), "{err}");

    // 60 000² px in 1024² tiles that all point at one tiny Deflate stream:
    // 3.6 GB of pixels from a file of some kilobytes. Opening is cheap, one
    // tile reads, the whole image (or a map of it) is over the pixel budget.
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::best());
    std::io::Write::write_all(&mut z, &vec![7u8; 1024 * 1024]).unwrap();
    let tile = z.finish().unwrap();
    let n = 59 * 59;
    let probe = tiff_bytes(
        &[
            (256, 4, vec![60_000]),
            (257, 4, vec![60_000]),
            (258, 3, vec![8]),
            (259, 3, vec![8]),
            (262, 3, vec![1]),
            (322, 4, vec![1024]),
            (323, 4, vec![1024]),
            (324, 4, vec![0; n]),
            (325, 4, vec![tile.len() as u32; n]),
        ],
        &[],
    );
    let at = probe.len() as u32;
    let bytes = tiff_bytes(
        &[
            (256, 4, vec![60_000]),
            (257, 4, vec![60_000]),
            (258, 3, vec![8]),
            (259, 3, vec![8]),
            (262, 3, vec![1]),
            (322, 4, vec![1024]),
            (323, 4, vec![1024]),
            (324, 4, vec![at; n]),
            (325, 4, vec![tile.len() as u32; n]),
        ],
        &tile,
    );
    let p = temp("bomb-tiles.tif", &bytes);
    let mut tif = TiffFile::open(&p).unwrap();
    let one = tif.read(0, &[1], Window::new(2048, 2048, 16, 16)).unwrap();
    assert_eq!(one[0], Samples::U8(vec![7; 256]));
    let err = tif
        .read(0, &[1], Window::new(0, 0, 60_000, 60_000))
        .unwrap_err();
    assert!(err.to_string().contains("Limits::max_samples"), "{err}");
    // As a map it is read by window: opening reads no pixels, a cut reads
    // the tiles under it, and only reading it whole is over the map pixel
    // budget (io::limits).
    let map = Map::open(&p, Some(1.0)).unwrap();
    let cut = map
        .cut_north_up((100.0, -50.0), (16.0, 16.0), (16, 16))
        .unwrap();
    assert!(cut.pixels().iter().all(|&v| v == 7.0 / 255.0));
    let err = map.to_image().unwrap_err();
    assert!(matches!(err, Error::InputLimit { .. }), "{err}");
    assert!(err.to_string().contains("max_map_pixels"), "{err}");
    // A tighter budget is honoured too.
    let small = Limits {
        max_samples: 100,
        ..Limits::default()
    };
    let mut tif = TiffFile::open_with_limits(&p, small).unwrap();
    assert!(tif.read(0, &[1], Window::new(0, 0, 11, 10)).is_err());
    assert!(tif.read(0, &[1], Window::new(0, 0, 10, 10)).is_ok());

    // Offsets of more tiles than the file holds are refused before they
    // are allocated.
    let lying = tiff_bytes(
        &[
            (256, 4, vec![60_000]),
            (257, 4, vec![60_000]),
            (258, 3, vec![8]),
            (262, 3, vec![1]),
            (322, 4, vec![16]),
            (323, 4, vec![16]),
            (324, 4, vec![0, 0]),
            (325, 4, vec![0, 0]),
        ],
        &[],
    );
    let p = temp("short-offsets.tif", &lying);
    let err = TiffFile::open(&p).unwrap_err();
    assert!(err.to_string().contains("short-offsets.tif"), "{err}");
    for p in ["bomb-strip.tif", "bomb-tiles.tif", "short-offsets.tif"] {
        let _ = std::fs::remove_file(
            std::env::temp_dir().join(format!("terranav-gis-{}-{p}", std::process::id())),
        );
    }
}
