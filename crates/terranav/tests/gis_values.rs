//! Maps as GIS users have them: bands by name, the percentile stretch of
//! data of more than 8 bits (against a naive sort), nodata never taken for
//! terrain (a checkpoint over it refused by name, simulated and real frames
//! refused), the camera's ground-to-pixel geometry against the simulator's
//! renderer, and the checkpoint and flight lists.

use std::path::PathBuf;

use terranav::Error;
use terranav::imagery::ViewGeometry;
use terranav::io::base::{BaseParams, ReferenceBase};
use terranav::io::footprint::frame_pixel_of_ground;
use terranav::io::frame::{FrameOptions, read_gray_with};
use terranav::io::geotiff::{RasterOptions, Stretch, StretchRule};
use terranav::io::map::Map;
use terranav::io::route::{Checkpoint, read_checkpoints, read_flight};
use terranav::io::tiff::Band;
use terranav::sim::camera::{CameraModel, Pose, render_geometry};
use tiff::encoder::{TiffEncoder, colortype};
use tiff::tags::Tag;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("terranav-gis-values-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// GeoTIFF tags of a UTM 16N map at `gsd` m/px.
fn georef<W: std::io::Write + std::io::Seek, K: tiff::encoder::TiffKind>(
    e: &mut tiff::encoder::DirectoryEncoder<'_, W, K>,
    gsd: f64,
) {
    e.write_tag(Tag::ModelPixelScaleTag, &[gsd, gsd, 0.0][..])
        .unwrap();
    e.write_tag(
        Tag::ModelTiepointTag,
        &[0.0f64, 0.0, 0.0, 733_600.0, 3_725_140.0, 0.0][..],
    )
    .unwrap();
    e.write_tag(
        Tag::GeoKeyDirectoryTag,
        &[
            1u16, 1, 0, 3, 1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, 32616,
        ][..],
    )
    .unwrap();
}

/// A textured u8 value at pixel (x, y).
fn texture(x: u32, y: u32) -> u8 {
    let v = (x * 37 + y * 11) % 97 + ((x / 7 + y / 5) % 3) * 40 + (x * y) % 13;
    v as u8
}

#[test]
fn more_than_8_bits_are_stretched_by_percentiles_with_nodata_excluded() {
    let (w, h) = (64u32, 48u32);
    let mut data = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let k = y * w + x;
            data.push(match (k % 101, k % 401) {
                (0, _) => 0u16,   // nodata
                (_, 1) => 65_000, // a few hot pixels (0.25 %)
                _ => 300 + (k * 7 % 1800) as u16,
            });
        }
    }
    let p = temp("u16.tif");
    {
        let f = std::fs::File::create(&p).unwrap();
        let mut enc = TiffEncoder::new(f).unwrap();
        let mut img = enc.new_image::<colortype::Gray16>(w, h).unwrap();
        georef(img.encoder(), 1.0);
        img.encoder().write_tag(Tag::GdalNodata, "0").unwrap();
        img.write_data(&data).unwrap();
    }
    // The oracle: sort the valid samples, take the 0.5 % and 99.5 % ranks.
    let mut valid: Vec<f64> = data
        .iter()
        .filter(|&&v| v != 0)
        .map(|&v| f64::from(v))
        .collect();
    valid.sort_by(f64::total_cmp);
    let at = |q: f64| valid[((valid.len() - 1) as f64 * q).round() as usize];
    let want = Stretch {
        low: at(0.005),
        high: at(0.995),
        clip: true,
    };
    let map = Map::open(&p, None).unwrap();
    assert_eq!(map.stretch(), Some(want));
    assert!(
        want.high < 65_000.0,
        "the hot pixels are outside the stretch"
    );
    let img = map.to_image().unwrap();
    for (k, &raw) in data.iter().enumerate() {
        let (x, y) = (k % w as usize, k / w as usize);
        let expect = if raw == 0 {
            0.0
        } else {
            ((f64::from(raw) - want.low) / (want.high - want.low)).clamp(0.0, 1.0) as f32
        };
        assert_eq!(img.get(x, y), expect, "({x}, {y})");
    }
    // The old rule on request: the hot pixels need 16 bits, so / 65535.
    let old = Map::open_with(
        &p,
        None,
        &RasterOptions {
            rule: StretchRule::Max,
            ..RasterOptions::default()
        },
    )
    .unwrap();
    assert_eq!(
        old.stretch(),
        Some(Stretch {
            low: 0.0,
            high: 65535.0,
            clip: false
        })
    );
    // A frame of more than 8 bits read for a base goes through the base's
    // stretch (and its nodata pixel refuses it).
    let err = read_gray_with(
        &p,
        &FrameOptions {
            band: None,
            stretch: Some(want),
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains("nodata"), "{err}");
}

#[test]
fn nodata_is_never_terrain() {
    let (w, h) = (200u32, 200u32);
    let mut data = Vec::new();
    for y in 0..h {
        for x in 0..w {
            // A 20 × 20 px hole of nodata (255) east of the centre.
            let hole = (130..150).contains(&x) && (90..110).contains(&y);
            data.push(if hole { 255 } else { texture(x, y).min(254) });
        }
    }
    let p = temp("holes.tif");
    {
        let f = std::fs::File::create(&p).unwrap();
        let mut enc = TiffEncoder::new(f).unwrap();
        let mut img = enc.new_image::<colortype::Gray8>(w, h).unwrap();
        georef(img.encoder(), 1.0);
        img.encoder().write_tag(Tag::GdalNodata, "255").unwrap();
        img.write_data(&data).unwrap();
    }
    let map = Map::open(&p, None).unwrap();
    assert!(map.is_nodata(140, 100).unwrap() && !map.is_nodata(100, 100).unwrap());
    // An 8-bit map has no stretch for a base to keep (frames keep their
    // own scaling).
    assert_eq!(map.stretch(), None);
    let mut params = BaseParams::new(60.0, (24, 24), 20.0).unwrap();
    params.methods = vec![terranav::Method::Amplitude];
    params.source.names = vec!["west".into(), "hole".into()];
    let cp = |seq, x_m| Checkpoint {
        seq,
        x_m,
        y_m: 0.0,
        z_m: 20.0,
        heading_deg: 90.0,
        distance_m: 0.0,
    };
    // West of the hole the reference is clean; over it, refused by name.
    let ok = ReferenceBase::build(
        &map,
        &[cp(0, -40.0)],
        &BaseParams {
            source: Default::default(),
            ..params.clone()
        },
        |_, _| {},
    );
    assert!(ok.is_ok(), "{:?}", ok.err());
    let err =
        ReferenceBase::build(&map, &[cp(0, -40.0), cp(1, 40.0)], &params, |_, _| {}).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("checkpoint 1 \"hole\"") && text.contains("nodata"),
        "{text}"
    );
    // The simulator's camera over the hole: no frame.
    let model = CameraModel {
        hfov_deg: 60.0,
        resolution_px: 32,
        blur_sigma_px: 0.0,
        noise_sigma: 0.0,
        brightness_drift: 0.0,
        contrast_drift: 0.0,
        drift_tau_s: 30.0,
    };
    let pose = |x: f64| Pose {
        position_m: [x, 0.0, 20.0],
        heading_deg: 0.0,
        roll_deg: 0.0,
        pitch_deg: 0.0,
    };
    assert!(render_geometry(&map, &model, &pose(-40.0)).is_ok());
    let err = render_geometry(&map, &model, &pose(40.0)).unwrap_err();
    assert!(matches!(err, Error::NoData { .. }), "{err}");
    // A camera frame with nodata pixels is refused with the reason.
    let err = read_gray_with(&p, &FrameOptions::default()).unwrap_err();
    assert!(
        err.to_string()
            .contains("400 of its 40000 pixels are nodata"),
        "{err}"
    );
}

#[test]
fn bands_are_chosen_by_index_or_colour_interpretation() {
    let (w, h) = (48u32, 40u32);
    let mut data = Vec::new();
    for y in 0..h {
        for x in 0..w {
            data.extend_from_slice(&[texture(x, y), 255 - texture(y, x), 77]);
        }
    }
    let p = temp("rgb.tif");
    {
        let f = std::fs::File::create(&p).unwrap();
        let mut enc = TiffEncoder::new(f).unwrap();
        let mut img = enc.new_image::<colortype::RGB8>(w, h).unwrap();
        georef(img.encoder(), 0.5);
        img.write_data(&data).unwrap();
    }
    let with = |band: Option<&str>| {
        Map::open_with(
            &p,
            None,
            &RasterOptions {
                band: band.map(|b| b.parse::<Band>().unwrap()),
                ..RasterOptions::default()
            },
        )
    };
    let (x, y) = (13usize, 29usize);
    let px = |b: Option<&str>| with(b).unwrap().to_image().unwrap().get(x, y);
    let k = (y * w as usize + x) * 3;
    let (r, g, b) = (
        f64::from(data[k]),
        f64::from(data[k + 1]),
        f64::from(data[k + 2]),
    );
    assert_eq!(px(Some("r")), (r / 255.0) as f32);
    assert_eq!(px(Some("2")), (g / 255.0) as f32);
    assert_eq!(px(Some("blue")), (b / 255.0) as f32);
    let luma = ((0.299 * r + 0.587 * g + 0.114 * b) / 255.0) as f32;
    assert_eq!(px(None), luma);
    assert_eq!(
        px(Some("grey")),
        luma,
        "grey of a colour raster is its luma"
    );
    let err = with(Some("nir")).unwrap_err();
    assert!(matches!(err, Error::UnknownBand { .. }), "{err}");
    assert!(err.to_string().contains("1 red, 2 green, 3 blue"), "{err}");
    assert!(with(Some("4")).is_err());
    // The same selectors on a frame (and a PNG's channels).
    let frame = read_gray_with(
        &p,
        &FrameOptions {
            band: Some(Band::Green),
            stretch: None,
        },
    )
    .unwrap();
    assert_eq!(frame.get(x, y), (g / 255.0) as f32);
    let png = temp("rgb.png");
    image::RgbImage::from_raw(w, h, data.clone())
        .unwrap()
        .save(&png)
        .unwrap();
    let frame = read_gray_with(
        &png,
        &FrameOptions {
            band: Some(Band::Red),
            stretch: None,
        },
    )
    .unwrap();
    assert_eq!(frame.get(x, y), (r / 255.0) as f32);
    let map = Map::open_with(
        &png,
        Some(0.5),
        &RasterOptions {
            band: Some(Band::Index(3)),
            ..RasterOptions::default()
        },
    )
    .unwrap();
    assert_eq!(map.to_image().unwrap().get(x, y), (b / 255.0) as f32);
}

#[test]
fn the_ground_point_of_a_frame_pixel_is_where_the_renderer_sampled() {
    // Maps whose grey level is the column (resp. row) itself: a rendered
    // frame tells which map pixel each of its pixels saw.
    let (w, h) = (400usize, 400usize);
    let cols = (0..w * h).map(|k| (k % w) as f32).collect();
    let rows = (0..w * h).map(|k| (k / w) as f32).collect();
    let by_col = Map::from_image(
        "cols",
        terranav::GrayImage::new(w, h, cols).unwrap(),
        None,
        0.5,
    )
    .unwrap();
    let by_row = Map::from_image(
        "rows",
        terranav::GrayImage::new(w, h, rows).unwrap(),
        None,
        0.5,
    )
    .unwrap();
    let model = CameraModel {
        hfov_deg: 50.0,
        resolution_px: 64,
        blur_sigma_px: 0.0,
        noise_sigma: 0.0,
        brightness_drift: 0.0,
        contrast_drift: 0.0,
        drift_tau_s: 30.0,
    };
    let pose = Pose {
        position_m: [3.0, -7.0, 80.0],
        heading_deg: 131.0,
        roll_deg: 6.0,
        pitch_deg: -9.0,
    };
    let fc = render_geometry(&by_col, &model, &pose).unwrap();
    let fr = render_geometry(&by_row, &model, &pose).unwrap();
    let view = ViewGeometry {
        heading_deg: pose.heading_deg,
        altitude_m: 80.0,
        hfov_deg: 50.0,
        roll_deg: pose.roll_deg,
        pitch_deg: pose.pitch_deg,
    };
    for (i, j) in [(0, 0), (63, 0), (10, 50), (32, 32), (63, 63)] {
        let (x, y) = by_col.local_from_pixel(f64::from(fc.get(i, j)), f64::from(fr.get(i, j)));
        let (u, v) = frame_pixel_of_ground(&view, (64, 64), (x - 3.0, y + 7.0)).unwrap();
        assert!(
            (u - i as f64).abs() < 1e-3 && (v - j as f64).abs() < 1e-3,
            "({i}, {j}) → ({u}, {v})"
        );
    }
}

#[test]
fn checkpoint_and_flight_lists_take_optional_columns_and_name_bad_fields() {
    let p = temp("cps.csv");
    std::fs::write(
        &p,
        "# two named, one unnamed height\nname, y_m, x_m, z_m\na,0,0,40\nb,0,30,45\n,40,30,50\n",
    )
    .unwrap();
    let c = read_checkpoints(&p, None, 60.0).unwrap();
    assert_eq!(c.len(), 3);
    assert_eq!(
        (c[0].name.as_str(), c[0].line, c[0].checkpoint.z_m),
        ("a", 3, 40.0)
    );
    assert_eq!(c[0].checkpoint.heading_deg, 90.0);
    assert_eq!(c[1].checkpoint.heading_deg, 0.0);
    assert_eq!(
        c[2].checkpoint.heading_deg, 0.0,
        "the last: from the previous"
    );
    assert_eq!(c[2].checkpoint.distance_m, 70.0);
    std::fs::write(&p, "x_m,y_m\n0,0\n5,5\n").unwrap();
    let c = read_checkpoints(&p, None, 60.0).unwrap();
    assert_eq!((c[1].checkpoint.z_m, c[1].name.as_str()), (60.0, ""));
    std::fs::write(&p, "lat,lon\n33.7,-84.4\n").unwrap();
    let err = read_checkpoints(&p, None, 60.0).unwrap_err();
    assert!(
        err.to_string()
            .contains("cps.csv:2: lat/lon positions need a georeferenced map"),
        "{err}"
    );
    std::fs::write(&p, "x_m,y_m,z\n0,0,1\n").unwrap();
    let err = read_checkpoints(&p, None, 60.0).unwrap_err();
    assert!(
        err.to_string().contains("cps.csv:1: header \"x_m,y_m,z\""),
        "{err}"
    );

    // A lat/lon flight without a map: metres from its first frame.
    let f = temp("flight.csv");
    let dir = f.parent().unwrap();
    for n in ["a.png", "b.png"] {
        std::fs::write(dir.join(n), b"x").unwrap();
    }
    std::fs::write(&f, "image,lat,lon,alt_m,heading_deg,pitch_deg\na.png,36.0,-115.0,100,0,2\nb.png,36.001,-114.999,100,10,-1\n").unwrap();
    let flight = read_flight(&f, None).unwrap();
    assert_eq!(flight.origin_lat_lon, Some((36.0, -115.0)));
    let b = &flight.frames[1];
    assert_eq!((b.roll_deg, b.pitch_deg), (0.0, -1.0));
    // 0.001° of latitude ≈ 110.96 m at 36° N, of longitude ≈ 90.16 m.
    assert!(
        (b.y_m - 110.96).abs() < 0.05 && (b.x_m - 90.16).abs() < 0.05,
        "{b:?}"
    );
    std::fs::write(
        &f,
        "image,x_m,y_m,z_m,heading_deg,roll_deg\na.png,0,0,100,0,north\n",
    )
    .unwrap();
    let err = read_flight(&f, None).unwrap_err();
    assert!(
        err.to_string()
            .contains("flight.csv:2: column 6 (roll_deg)"),
        "{err}"
    );
}
