//! `--band` on every command that reads a map or a frame (base build, eval,
//! signal, compare, locate), `--stretch` kept in the base, and nodata
//! never taken for terrain by the
//! binary: a checkpoint over nodata refused by name, a frame with nodata
//! refused (single frame) or rejected with its reason (batch).
//!
//! The oracle is the bundled Atlanta orthophoto itself: an RGB PNG whose
//! red channel is the orthophoto's grey levels must give, with `--band r`,
//! exactly what the grey PNG gives; its green channel (the orthophoto
//! mirrored) must give something else.

use std::path::{Path, PathBuf};

use terranav::GrayImage;
use terranav::io::footprint::Camera;
use terranav::io::map::Map;

mod common;
use common::{ATLANTA, fails_with, stderr, stdout, temp_dir, terranav};

/// The Atlanta orthophoto's grey levels as u8 (it is an 8-bit map).
fn atlanta_u8() -> (u32, u32, Vec<u8>) {
    let map = Map::open(Path::new(ATLANTA), None).unwrap();
    let img = map.to_image().unwrap();
    let v = img
        .pixels()
        .iter()
        .map(|&p| (p * 255.0).round().clamp(0.0, 255.0) as u8)
        .collect();
    (img.width() as u32, img.height() as u32, v)
}

/// Writes `grey` as a grey PNG and as an RGB PNG (red = grey, green = grey
/// mirrored left–right, blue = grey scrambled: 7 × grey mod 256) into
/// `dir`.
fn write_pair(dir: &Path, name: &str, w: u32, h: u32, grey: &[u8]) -> (PathBuf, PathBuf) {
    let g = dir.join(format!("{name}_grey.png"));
    let c = dir.join(format!("{name}_rgb.png"));
    image::GrayImage::from_raw(w, h, grey.to_vec())
        .unwrap()
        .save(&g)
        .unwrap();
    let mut rgb = Vec::with_capacity(grey.len() * 3);
    for y in 0..h as usize {
        for x in 0..w as usize {
            let v = grey[y * w as usize + x];
            let m = grey[y * w as usize + (w as usize - 1 - x)];
            rgb.extend_from_slice(&[v, m, (u32::from(v) * 7 % 256) as u8]);
        }
    }
    image::RgbImage::from_raw(w, h, rgb)
        .unwrap()
        .save(&c)
        .unwrap();
    (g, c)
}

fn u8_of(img: &GrayImage) -> Vec<u8> {
    img.pixels()
        .iter()
        .map(|&p| (p * 255.0).round().clamp(0.0, 255.0) as u8)
        .collect()
}

const POINTS: [(f64, f64); 5] = [
    (-100.0, -100.0),
    (-60.0, -90.0),
    (-20.0, -100.0),
    (20.0, -60.0),
    (60.0, -20.0),
];

fn write_checkpoints(dir: &Path) -> PathBuf {
    let mut csv = String::from("x_m,y_m,name\n");
    for (i, (x, y)) in POINTS.iter().enumerate() {
        csv.push_str(&format!("{x},{y},cp-{i}\n"));
    }
    let p = dir.join("checkpoints.csv");
    std::fs::write(&p, csv).unwrap();
    p
}

/// Two JSON numbers equal within 1e-4 (relative, or absolute near 0).
fn close(a: &serde_json::Value, b: &serde_json::Value) {
    let (x, y) = (a.as_f64().unwrap(), b.as_f64().unwrap());
    assert!((x - y).abs() <= 1e-4 * x.abs().max(1.0), "{x} vs {y}");
}

fn run_ok(args: &[&str]) -> String {
    let out = terranav(args);
    assert!(out.status.success(), "{args:?}: {}", stderr(&out));
    stdout(&out)
}

fn build(map: &Path, list: &Path, out: &Path, band: Option<&str>) -> String {
    let mut args = vec![
        "base",
        "build",
        "--decoys",
        "0",
        "--map",
        map.to_str().unwrap(),
        "--gsd-m",
        "0.5",
        "--checkpoints",
        list.to_str().unwrap(),
        "--altitude-m",
        "50",
        "--out",
        out.to_str().unwrap(),
    ];
    if let Some(b) = band {
        args.extend(["--band", b]);
    }
    run_ok(&args)
}

/// The ensemble row of an `eval --json` on `base` over `map`.
fn eval(base: &Path, map: &Path, band: Option<&str>) -> serde_json::Value {
    let mut args = vec![
        "eval",
        "--base",
        base.to_str().unwrap(),
        "--map",
        map.to_str().unwrap(),
        "--gsd-m",
        "0.5",
        "--trials",
        "30",
        "--negatives",
        "0",
        "--json",
    ];
    if let Some(b) = band {
        args.extend(["--band", b]);
    }
    let r: serde_json::Value = serde_json::from_str(&run_ok(&args)).unwrap();
    r["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|row| row["name"] == "ensemble")
        .unwrap()
        .clone()
}

#[test]
fn base_build_and_eval_read_the_band_asked_for_and_eval_defaults_to_the_bases() {
    let dir = temp_dir("bands-map");
    let (w, h, grey) = atlanta_u8();
    let (grey_png, rgb_png) = write_pair(&dir, "map", w, h, &grey);
    let list = write_checkpoints(&dir);
    let (base_grey, base_red) = (dir.join("grey.tnav"), dir.join("red.tnav"));
    build(&grey_png, &list, &base_grey, None);
    build(&rgb_png, &list, &base_red, Some("r"));
    let info: serde_json::Value = serde_json::from_str(&run_ok(&[
        "base",
        "info",
        base_red.to_str().unwrap(),
        "--json",
    ]))
    .unwrap();
    assert_eq!(info["params"]["source"]["band"], "r", "{}", info["params"]);
    let text = run_ok(&["base", "info", base_red.to_str().unwrap()]);
    assert!(text.contains("band r"), "{text}");

    // The red band is the grey map: the same evaluation, number for number
    // (eval reads the map by the base's band when --band is not given).
    // (A grey PNG map is the BT.601 luma of its grey in f32: the same
    // within rounding.)
    let on_grey = eval(&base_grey, &grey_png, None);
    let on_red = eval(&base_red, &rgb_png, None);
    assert_eq!(on_grey["top1"], on_red["top1"]);
    close(&on_grey["median_error_m"], &on_red["median_error_m"]);
    assert!(on_red["top1"].as_f64().unwrap() >= 0.8, "{on_red}");
    assert_eq!(
        eval(&base_red, &rgb_png, Some("red"))["top1"],
        on_red["top1"]
    );
    // The green band is another terrain: recognition collapses.
    let on_green = eval(&base_red, &rgb_png, Some("g"));
    assert!(
        on_green["top1"].as_f64().unwrap() < 0.5 * on_red["top1"].as_f64().unwrap(),
        "{on_green} vs {on_red}"
    );
    // A band the map does not have is named with the ones it has.
    fails_with(
        &[
            "base",
            "build",
            "--decoys",
            "0",
            "--map",
            rgb_png.to_str().unwrap(),
            "--gsd-m",
            "0.5",
            "--checkpoints",
            list.to_str().unwrap(),
            "--altitude-m",
            "50",
            "--out",
            dir.join("nir.tnav").to_str().unwrap(),
            "--band",
            "nir",
        ],
        &["nir", "1 red, 2 green, 3 blue"],
    );
    assert!(!dir.join("nir.tnav").exists());
    fails_with(
        &[
            "eval",
            "--base",
            base_red.to_str().unwrap(),
            "--map",
            rgb_png.to_str().unwrap(),
            "--gsd-m",
            "0.5",
            "--band",
            "5",
        ],
        &["band \"5\"", "bands 1..=3"],
    );
}

#[test]
fn signal_compare_and_locate_read_the_band_asked_for() {
    let dir = temp_dir("bands-frames");
    let (w, h, grey) = atlanta_u8();
    let (grey_map, _) = write_pair(&dir, "map", w, h, &grey);
    let map = Map::open(&grey_map, Some(0.5)).unwrap();
    let camera = Camera::new(60.0, 116, 116).unwrap();
    let frame = |x: f64, y: f64, name: &str| {
        let f = map.camera_view(&camera, x, y, 50.0, 0.0).unwrap();
        write_pair(&dir, name, 116, 116, &u8_of(&f))
    };
    let (a_grey, a_rgb) = frame(-58.0, -88.0, "a");
    let (b_grey, b_rgb) = frame(-20.0, -100.0, "b");
    let s = |p: &Path| p.to_str().unwrap().to_string();

    // signal: the red band's signal is the grey frame's, the green's not.
    let csv = |name: &str| dir.join(name);
    run_ok(&["signal", &s(&a_grey), "--out", &s(&csv("grey.csv"))]);
    run_ok(&[
        "signal",
        &s(&a_rgb),
        "--band",
        "r",
        "--out",
        &s(&csv("r.csv")),
    ]);
    run_ok(&[
        "signal",
        &s(&a_rgb),
        "--band",
        "g",
        "--out",
        &s(&csv("g.csv")),
    ]);
    let read = |name: &str| -> Vec<f64> {
        let text = std::fs::read_to_string(csv(name)).unwrap();
        text.lines()
            .skip(1)
            .map(|l| l.split_once(',').unwrap().1.parse().unwrap())
            .collect()
    };
    let (grey_s, red_s, green_s) = (read("grey.csv"), read("r.csv"), read("g.csv"));
    assert_eq!(grey_s.len(), red_s.len());
    let worst = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    assert!(worst(&grey_s, &red_s) < 1e-5, "{}", worst(&grey_s, &red_s));
    assert!(
        worst(&grey_s, &green_s) > 0.1,
        "{}",
        worst(&grey_s, &green_s)
    );
    fails_with(
        &[
            "signal",
            &s(&a_rgb),
            "--band",
            "nir",
            "--out",
            &s(&csv("n.csv")),
        ],
        &["nir", "1 red, 2 green, 3 blue"],
    );

    // compare: the same distances by the red band, others by the green.
    let distances = |args: &[&str]| {
        let v: serde_json::Value = serde_json::from_str(&run_ok(args)).unwrap();
        v["rows"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["distances"].clone())
            .collect::<Vec<_>>()
    };
    let grey_d = distances(&[
        "compare",
        &s(&a_grey),
        &s(&b_grey),
        "--methods",
        "am,dm",
        "--json",
    ]);
    let red_d = distances(&[
        "compare",
        &s(&a_rgb),
        &s(&b_rgb),
        "--methods",
        "am,dm",
        "--band",
        "r",
        "--json",
    ]);
    // (Both frames mirrored keep their likeness: the blue band scrambles.)
    let blue_d = distances(&[
        "compare",
        &s(&a_rgb),
        &s(&b_rgb),
        "--methods",
        "am,dm",
        "--band",
        "b",
        "--json",
    ]);
    let flat = |d: &[serde_json::Value]| -> Vec<f64> {
        d.iter()
            .flat_map(|r| r.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()))
            .collect()
    };
    let (g, r, n) = (flat(&grey_d), flat(&red_d), flat(&blue_d));
    assert_eq!(g.len(), r.len());
    for (a, b) in g.iter().zip(&r) {
        assert!((a - b).abs() <= 1e-4 * a.abs().max(1e-3), "{a} vs {b}");
    }
    assert!(
        g.iter()
            .zip(&n)
            .any(|(a, b)| (a - b).abs() > 0.05 * a.abs()),
        "{g:?} vs {n:?}"
    );

    // locate: the red band fixes as the grey frame does.
    let list = write_checkpoints(&dir);
    let base = dir.join("base.tnav");
    build(&grey_map, &list, &base, None);
    let locate = |frame: &Path, band: Option<&str>| {
        let mut args = vec![
            "locate".to_string(),
            s(&base),
            s(frame),
            "--heading-deg".into(),
            "0".into(),
            "--altitude-m".into(),
            "50".into(),
            "--json".into(),
        ];
        if let Some(b) = band {
            args.extend(["--band".into(), b.into()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let v: serde_json::Value = serde_json::from_str(&run_ok(&args)).unwrap();
        v["fix"].clone()
    };
    let grey_fix = locate(&a_grey, None);
    assert_eq!(grey_fix["seq"], 1, "{grey_fix}");
    let red_fix = locate(&a_rgb, Some("r"));
    assert_eq!(red_fix["seq"], grey_fix["seq"], "{red_fix}");
    close(&red_fix["x_m"], &grey_fix["x_m"]);
    close(&red_fix["y_m"], &grey_fix["y_m"]);
    let green_fix = locate(&a_rgb, Some("g"));
    assert!(
        green_fix["seq"] != grey_fix["seq"]
            || (green_fix["x_m"].as_f64().unwrap() - grey_fix["x_m"].as_f64().unwrap()).abs() > 0.5,
        "{green_fix} vs {grey_fix}"
    );
}

/// A minimal little-endian 8-bit grey TIFF (one strip, no georeference)
/// with GDAL's nodata tag.
fn write_tiff_with_nodata(path: &Path, w: u32, h: u32, pixels: &[u8], nodata: &str) {
    let mut nd = nodata.as_bytes().to_vec();
    nd.push(0);
    let n_entries: u32 = 10;
    let ifd_len = 2 + 12 * n_entries + 4;
    // An ASCII value of up to 4 bytes is held in the entry itself.
    let nd_at = 8 + ifd_len;
    let nd_outside = if nd.len() > 4 { nd.len() as u32 } else { 0 };
    let data_at = nd_at + nd_outside;
    let mut b: Vec<u8> = b"II\x2a\x00\x08\x00\x00\x00".to_vec();
    b.extend_from_slice(&(n_entries as u16).to_le_bytes());
    let mut entry = |tag: u16, typ: u16, count: u32, value: u32| {
        b.extend_from_slice(&tag.to_le_bytes());
        b.extend_from_slice(&typ.to_le_bytes());
        b.extend_from_slice(&count.to_le_bytes());
        b.extend_from_slice(&value.to_le_bytes());
    };
    let (short, long, ascii) = (3, 4, 2);
    entry(256, long, 1, w);
    entry(257, long, 1, h);
    entry(258, short, 1, 8);
    entry(259, short, 1, 1);
    entry(262, short, 1, 1);
    entry(273, long, 1, data_at);
    entry(277, short, 1, 1);
    entry(278, long, 1, h);
    entry(279, long, 1, w * h);
    if nd_outside > 0 {
        entry(42113, ascii, nd.len() as u32, nd_at);
    } else {
        let mut inline = [0u8; 4];
        inline[..nd.len()].copy_from_slice(&nd);
        entry(42113, ascii, nd.len() as u32, u32::from_le_bytes(inline));
    }
    b.extend_from_slice(&0u32.to_le_bytes());
    if nd_outside > 0 {
        b.extend_from_slice(&nd);
    }
    b.extend_from_slice(pixels);
    std::fs::write(path, b).unwrap();
}

#[test]
fn nodata_is_refused_by_checkpoint_name_and_frames_with_it_are_rejected() {
    let dir = temp_dir("nodata");
    let (w, h, mut grey) = atlanta_u8();
    for v in &mut grey {
        *v = (*v).max(1);
    }
    // A 12 × 12 px hole of nodata (0) under checkpoint "cp-3" (20, −60).
    let (c, r) = (
        (w as f64 / 2.0 + 20.0 / 0.5) as usize,
        (h as f64 / 2.0 + 60.0 / 0.5) as usize,
    );
    let mut holed = grey.clone();
    for y in r - 6..r + 6 {
        for x in c - 6..c + 6 {
            holed[y * w as usize + x] = 0;
        }
    }
    let map = dir.join("holed.tif");
    write_tiff_with_nodata(&map, w, h, &holed, "0");
    let list = write_checkpoints(&dir);
    let out = dir.join("base.tnav");
    fails_with(
        &[
            "base",
            "build",
            "--decoys",
            "0",
            "--map",
            map.to_str().unwrap(),
            "--gsd-m",
            "0.5",
            "--checkpoints",
            list.to_str().unwrap(),
            "--altitude-m",
            "50",
            "--out",
            out.to_str().unwrap(),
        ],
        &["checkpoint 3 \"cp-3\"", "nodata"],
    );
    assert!(!out.exists());

    // The same map without the hole builds; a frame with nodata pixels is
    // refused alone and rejected with its reason in a batch.
    let clean = dir.join("clean.tif");
    write_tiff_with_nodata(&clean, w, h, &grey, "0");
    build(&clean, &list, &out, None);
    let m = Map::open(&clean, Some(0.5)).unwrap();
    let camera = Camera::new(60.0, 116, 116).unwrap();
    let mut f = u8_of(&m.camera_view(&camera, -58.0, -88.0, 50.0, 0.0).unwrap());
    for v in &mut f[..116 * 3] {
        *v = 0;
    }
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let frame = frames.join("a.tif");
    write_tiff_with_nodata(&frame, 116, 116, &f, "0");
    let common = [
        "--heading-deg".to_string(),
        "0".into(),
        "--altitude-m".into(),
        "50".into(),
    ];
    let mut one = vec!["locate".to_string(), out.to_str().unwrap().into()];
    one.push(frame.to_str().unwrap().into());
    one.extend(common.iter().cloned());
    let one: Vec<&str> = one.iter().map(String::as_str).collect();
    fails_with(&one, &["a.tif", "348 of its 13456 pixels are nodata"]);
    let mut batch = vec![
        "locate".to_string(),
        out.to_str().unwrap().into(),
        "--frames".into(),
        frames.to_str().unwrap().into(),
    ];
    batch.extend(common.iter().cloned());
    let batch: Vec<&str> = batch.iter().map(String::as_str).collect();
    let o = run_ok(&batch);
    let row: serde_json::Value = serde_json::from_str(o.lines().next().unwrap()).unwrap();
    let status = row["status"].as_str().unwrap();
    assert!(
        status.starts_with("unreadable: ") && status.contains("nodata"),
        "{status}"
    );
}

#[test]
fn the_stretch_of_a_16_bit_map_is_kept_in_the_base_and_applied_to_16_bit_frames() {
    use terranav::io::geotiff::{RasterOptions, StretchRule};
    let dir = temp_dir("stretch");
    let list = write_checkpoints(&dir);
    // The bundled Atlanta orthophoto is 16-bit: by default its 0.5 % and
    // 99.5 % percentiles become 0 and 1; --stretch max divides by 2¹³ − 1.
    let (pct, max) = (dir.join("pct.tnav"), dir.join("max.tnav"));
    for (out, rule) in [(&pct, "percentile"), (&max, "max")] {
        run_ok(&[
            "base",
            "build",
            "--decoys",
            "0",
            "--map",
            ATLANTA,
            "--checkpoints",
            list.to_str().unwrap(),
            "--altitude-m",
            "50",
            "--stretch",
            rule,
            "--out",
            out.to_str().unwrap(),
        ]);
    }
    let stretch = |base: &Path| {
        let v: serde_json::Value =
            serde_json::from_str(&run_ok(&["base", "info", base.to_str().unwrap(), "--json"]))
                .unwrap();
        v["params"]["source"]["stretch"].clone()
    };
    let s = stretch(&pct);
    assert_eq!(s["clip"], true, "{s}");
    let (low, high) = (s["low"].as_f64().unwrap(), s["high"].as_f64().unwrap());
    assert!(0.0 < low && low < high && high < 8191.0, "{s}");
    assert_eq!(
        stretch(&max),
        serde_json::json!({"low": 0.0, "high": 8191.0, "clip": false})
    );
    fails_with(
        &[
            "base",
            "build",
            "--decoys",
            "0",
            "--map",
            ATLANTA,
            "--checkpoints",
            list.to_str().unwrap(),
            "--altitude-m",
            "50",
            "--stretch",
            "log",
            "--out",
            pct.to_str().unwrap(),
        ],
        &["log"],
    );

    // End to end: a 16-bit frame of the sensor's raw values (the map's
    // samples, cut by the camera) is located on either base. (The z-score
    // normalisation makes a linear scaling invisible here; that a frame's
    // values go through the base's stretch exactly is checked in
    // crates/terranav/tests/gis_values.rs.)
    let raw = Map::open_with(
        Path::new(ATLANTA),
        None,
        &RasterOptions {
            rule: StretchRule::Max,
            ..RasterOptions::default()
        },
    )
    .unwrap();
    let camera = Camera::new(60.0, 116, 116).unwrap();
    let (x, y) = (-57.0, -88.0);
    let view = raw.camera_view(&camera, x, y, 50.0, 0.0).unwrap();
    let samples: Vec<u16> = view
        .pixels()
        .iter()
        .map(|&v| (f64::from(v) * 8191.0).round() as u16)
        .collect();
    let png16 = dir.join("raw16.png");
    image::ImageBuffer::<image::Luma<u16>, _>::from_raw(116, 116, samples)
        .unwrap()
        .save(&png16)
        .unwrap();
    let fix = |base: &Path| {
        let v: serde_json::Value = serde_json::from_str(&run_ok(&[
            "locate",
            base.to_str().unwrap(),
            png16.to_str().unwrap(),
            "--heading-deg",
            "0",
            "--altitude-m",
            "50",
            "--json",
        ]))
        .unwrap();
        v["fix"].clone()
    };
    for base in [&pct, &max] {
        let f = fix(base);
        assert_eq!(f["seq"], 1, "{f}");
        let (fx, fy) = (f["x_m"].as_f64().unwrap(), f["y_m"].as_f64().unwrap());
        assert!((fx - x).hypot(fy - y) < 1.0, "({fx}, {fy}) vs ({x}, {y})");
        assert_eq!(f["accepted"], true, "{f}");
    }
}
