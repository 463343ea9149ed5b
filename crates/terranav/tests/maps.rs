//! Maps, routes, checkpoints and footprints, on the bundled real maps.

use std::path::{Path, PathBuf};

use terranav::Error;
use terranav::GrayImage;
use terranav::io::footprint::Camera;
use terranav::io::map::{
    Crs, Map, transverse_mercator, utm_from_lat_lon, web_mercator_from_lat_lon,
};
use terranav::io::route::{Checkpoint, Route, Waypoint, read_preliminary_flight};

fn aerial(name: &str) -> PathBuf {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/aerial")).join(name)
}

/// A unique temporary file with the given contents.
fn temp_file(name: &str, contents: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "terranav-maps-{}-{}",
        std::process::id(),
        name.replace(['/', '.'], "_")
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, contents).unwrap();
    p
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

// ---------------------------------------------------------------- GeoTIFFs

#[test]
fn atlanta_geotiff_has_the_readme_georeference() {
    let map = Map::open(&aerial("spacenet_atlanta_pan_0.5m.tif"), None).unwrap();
    assert_eq!((map.width(), map.height()), (900, 900));
    assert_eq!(map.crs().epsg(), Some(32616));
    assert!(matches!(
        map.crs(),
        Crs::Utm {
            zone: 16,
            north: true,
            ..
        }
    ));
    assert_eq!(map.pixel_scale_crs(), (0.5, 0.5));
    // Ground metres: UTM scale factor ≈ 1.0003 here.
    assert!(close(map.gsd_x_m(), 0.5, 1e-3), "{}", map.gsd_x_m());
    assert!(close(map.gsd_y_m(), map.gsd_x_m(), 1e-9));
    // Bounds in UTM: pixel edges 733601..734051, 3724689..3725139.
    let b = map.bounds_m();
    let (x0, y0) = map.crs_from_local(b[0], b[1]);
    let (x1, y1) = map.crs_from_local(b[2], b[3]);
    for (got, want) in [
        (x0, 733601.0),
        (y0, 3724689.0),
        (x1, 734051.0),
        (y1, 3725139.0),
    ] {
        assert!(close(got, want, 1e-6), "{got} vs {want}");
    }
    // The local origin is the map centre.
    let (cx, cy) = map.local_from_pixel(449.5, 449.5);
    assert!(close(cx, 0.0, 1e-9) && close(cy, 0.0, 1e-9));
    // Meridian convergence east of the central meridian (−87°) in the north.
    assert!(map.true_north_deg().abs() > 1.0 && map.true_north_deg().abs() < 2.0);
    // 16-bit values scaled into [0, 1].
    let img = map.to_image().unwrap();
    let px = img.pixels();
    assert!(px.iter().all(|&v| (0.0..=1.0).contains(&v)));
    assert!(px.iter().any(|&v| v > 0.05));
}

#[test]
fn atlanta_lon_lat_corners_map_to_the_map_corners() {
    let map = Map::from_geotiff(&aerial("spacenet_atlanta_pan_0.5m.tif")).unwrap();
    let b = map.bounds_m();
    // The corners of the UTM extent in lon/lat, by pyproj 3.7.2 (PROJ 9.5.1):
    // they must land on the map's corners.
    let corners = [
        ((33.63641803893147, -84.48141924305675), (b[0], b[1])),
        ((33.64037395284052, -84.47645330181196), (b[2], b[3])),
        ((33.64047285786513, -84.48130112016328), (b[0], b[3])),
        ((33.63631914899607, -84.4765716514725), (b[2], b[1])),
    ];
    for ((lat, lon), (cx, cy)) in corners {
        let (x, y) = map.local_from_lat_lon(lat, lon).unwrap();
        assert!((x - cx).hypot(y - cy) < 0.01, "({lat}, {lon}) → ({x}, {y})");
        let (la, lo) = map.lat_lon_from_local(x, y).unwrap();
        assert!(close(la, lat, 1e-9) && close(lo, lon, 1e-9));
    }
    // The README's lon/lat box (rounded to 1e-4° ≈ 10 m; the UTM grid is
    // turned 1.4° against it, so its corners are not the map's) lies within
    // 15 m of the map's extent.
    for lat in [33.6363, 33.6405] {
        for lon in [-84.4814, -84.4765] {
            let (x, y) = map.local_from_lat_lon(lat, lon).unwrap();
            assert!(
                x > b[0] - 15.0 && x < b[2] + 15.0 && y > b[1] - 15.0 && y < b[3] + 15.0,
                "({lat}, {lon}) → ({x:.1}, {y:.1}) outside {b:?}"
            );
        }
    }
}

#[test]
fn vegas_geographic_map_has_non_square_ground_pixels() {
    let map = Map::open(&aerial("spacenet_vegas_pan_0.3m.tif"), None).unwrap();
    assert_eq!((map.width(), map.height()), (1300, 1300));
    assert_eq!(map.crs(), Crs::Geographic { epsg: Some(4326) });
    let (sx, sy) = map.pixel_scale_crs();
    assert!(close(sx, 2.7e-6, 1e-12) && close(sy, 2.7e-6, 1e-12));
    assert!(close(map.gsd_x_m(), 0.243, 0.001), "{}", map.gsd_x_m());
    assert!(close(map.gsd_y_m(), 0.300, 0.001), "{}", map.gsd_y_m());
    assert_eq!(map.true_north_deg(), 0.0);
    // Lat/lon of the pixel-(0,0) corner: the tie point.
    let (x, y) = map.local_from_lat_lon(36.1423376998, -115.2338076).unwrap();
    let (c, r) = map.pixel_from_local(x, y);
    assert!(close(c, -0.5, 1e-6) && close(r, -0.5, 1e-6), "{c} {r}");
    // 11-bit data stored as u16: scaled by 2047, so values span [0, 1].
    let max = map
        .to_image()
        .unwrap()
        .pixels()
        .iter()
        .cloned()
        .fold(0.0f32, f32::max);
    assert!(max > 0.25 && max <= 1.0, "{max}");
}

#[test]
fn rotterdam_pan_map_is_utm_31n() {
    let map = Map::open(&aerial("spacenet_rotterdam_pan_0.5m.tif"), None).unwrap();
    assert_eq!((map.width(), map.height()), (600, 600));
    assert_eq!(map.crs().epsg(), Some(32631));
    assert!(close(map.pixel_scale_crs().0, 0.499993, 1e-6));
    assert!(close(map.gsd_x_m(), 0.5, 1e-3));
    // Rotterdam (≈ 51.9° N, 4.4° E) is on the map.
    let (lat, lon) = map.lat_lon_from_local(0.0, 0.0).unwrap();
    assert!(close(lat, 51.9, 0.2) && close(lon, 4.4, 0.3), "{lat} {lon}");
}

#[test]
fn landsat_web_mercator_map_reads_three_deflate_tiled_bands() {
    let map = Map::open(&aerial("landsat7_sfbay_30m.tif"), None).unwrap();
    assert_eq!((map.width(), map.height()), (2181, 1917));
    assert_eq!(map.crs(), Crs::WebMercator { epsg: 3857 });
    assert_eq!(map.pixel_scale_crs(), (30.0, 30.0));
    // Web Mercator metres shrink by cos φ on the ground (φ ≈ 37.5°).
    let (lat, _) = map.lat_lon_from_local(0.0, 0.0).unwrap();
    let want = 30.0 * lat.to_radians().cos();
    assert!(
        close(map.gsd_x_m(), want, 0.2),
        "{} vs {want}",
        map.gsd_x_m()
    );
    assert!(
        close(map.gsd_y_m(), want, 0.2),
        "{} vs {want}",
        map.gsd_y_m()
    );
    // Map centre in lat/lon, by pyproj 3.7.2 (PROJ 9.5.1), EPSG:3857 → 4326.
    let (lat_c, lon_c) = map.lat_lon_from_local(0.0, 0.0).unwrap();
    assert!(close(lat_c, 37.773_903_408_053_29, 1e-9), "{lat_c}");
    assert!(close(lon_c, -122.340_974_639_302_94, 1e-9), "{lon_c}");
    let whole = map.read_window(0, 0, map.width(), map.height()).unwrap();
    let px = &whole.values;
    assert!(px.iter().all(|&v| (0.0..=1.0).contains(&v)));
    // Nodata 0 in all bands only at the tilted scene's borders, if at all.
    if let Some(mask) = &whole.nodata {
        let frac = mask.iter().filter(|&&m| m).count() as f64 / mask.len() as f64;
        assert!(frac < 0.6, "{frac}");
    }
}

#[test]
fn jpeg_map_needs_a_ground_sampling_distance() {
    let p = aerial("opencv_aero1.jpg");
    let err = Map::open(&p, None).unwrap_err();
    assert!(matches!(err, Error::NoGeoreference { .. }));
    assert!(err.to_string().contains("opencv_aero1.jpg"));
    assert!(err.to_string().contains("--gsd-m"));
    let map = Map::open(&p, Some(0.25)).unwrap();
    assert_eq!((map.width(), map.height()), (640, 480));
    assert_eq!(map.crs(), Crs::Unreferenced);
    assert_eq!((map.gsd_x_m(), map.gsd_y_m()), (0.25, 0.25));
    assert_eq!(map.bounds_m(), [-80.0, -60.0, 80.0, 60.0]);
    assert!(matches!(
        map.local_from_lat_lon(0.0, 0.0),
        Err(Error::Crs { .. })
    ));
    for bad in [0.0, -1.0, f64::NAN] {
        assert!(matches!(
            Map::open(&p, Some(bad)),
            Err(Error::InvalidParameter { .. })
        ));
    }
}

#[test]
fn gsd_for_a_georeferenced_map_is_refused() {
    let err = Map::open(&aerial("spacenet_atlanta_pan_0.5m.tif"), Some(0.5)).unwrap_err();
    assert!(matches!(err, Error::InvalidParameter { .. }), "{err}");
}

#[test]
fn garbage_tiff_is_a_geotiff_error_naming_the_file() {
    let p = temp_file("broken.tif", b"II*\0garbage");
    let err = Map::open(&p, None).unwrap_err();
    assert!(matches!(err, Error::GeoTiff { .. }), "{err}");
    assert!(err.to_string().contains("broken.tif"));
    let missing = Map::open(Path::new("/nonexistent/map.png"), Some(1.0)).unwrap_err();
    assert!(matches!(missing, Error::Io { .. }), "{missing}");
}

// ------------------------------------------------------------- projections

#[test]
fn utm_matches_known_points() {
    // Central meridian on the equator: (500000, 0).
    let (e, n) = utm_from_lat_lon(0.0, -87.0, 16, true);
    assert!(close(e, 500_000.0, 1e-6) && close(n, 0.0, 1e-6));
    // Meridian arc to 45° N on WGS-84 (k0 = 1).
    let (_, n) = transverse_mercator(45.0, 3.0, 3.0, 1.0);
    assert!(close(n, 4_984_944.377_977_743, 1e-3), "{n}");
    // Reference values by pyproj 3.7.2 (PROJ 9.5.1), EPSG:4326 → 326xx/327xx.
    let (e, n) = utm_from_lat_lon(40.5, -73.5, 18, true);
    assert!(close(e, 627_103.087_305_462_9, 1e-3), "{e}");
    assert!(close(n, 4_484_335.401_661_348, 1e-3), "{n}");
    let (e2, n2) = utm_from_lat_lon(-37.2, 177.3, 60, false);
    assert!(close(e2, 526_622.777_924_737_1, 1e-3), "{e2}");
    assert!(close(n2, 5_882_898.464_637_753, 1e-3), "{n2}");
    let (e3, n3) = utm_from_lat_lon(51.9, 4.4, 31, true);
    assert!(close(e3, 596_322.493_604_396_5, 1e-3), "{e3}");
    assert!(close(n3, 5_750_842.170_553_321, 1e-3), "{n3}");
    // Southern hemisphere: false northing 10 000 km, symmetric.
    let (es, ns) = utm_from_lat_lon(-40.5, -73.5, 18, false);
    assert!(close(es, e, 1e-6) && close(ns, 10_000_000.0 - n, 1e-6));
}

#[test]
fn web_mercator_matches_known_points() {
    let (x, y) = web_mercator_from_lat_lon(0.0, 180.0);
    assert!(close(x, 20_037_508.342_789_244, 1e-6) && close(y, 0.0, 1e-6));
    // 85.051128779806° is the latitude of y = x_max.
    let (_, y) = web_mercator_from_lat_lon(85.051_128_779_806_59, 0.0);
    assert!(close(y, 20_037_508.342_789_244, 1e-3), "{y}");
    // pyproj 3.7.2 (PROJ 9.5.1), EPSG:4326 → 3857.
    let (x, y) = web_mercator_from_lat_lon(37.8, -122.4);
    assert!(close(x, -13_625_505.673_096_687, 1e-3), "{x}");
    assert!(close(y, 4_551_210.919_691_89, 1e-3), "{y}");
}

// ------------------------------------------------------------------ routes

fn square_map() -> Map {
    // 200×100 px at 1 m, so x −100..100, y −50..50; value = col + 1000·row.
    let (w, h) = (200, 100);
    let data = (0..w * h)
        .map(|k| ((k % w) + 1000 * (k / w)) as f32)
        .collect();
    Map::from_image("square", GrayImage::new(w, h, data).unwrap(), None, 1.0).unwrap()
}

#[test]
fn route_csv_parses_comments_blank_lines_and_whitespace() {
    let text = "# test route\n\n x_m , y_m , z_m \n0,0,100 # start\n\n 30, 40 ,100\n30,-10,120\n";
    let route = Route::parse_csv(text, Path::new("r.csv"), None).unwrap();
    assert_eq!(route.waypoints().len(), 3);
    assert_eq!(
        route.waypoints()[1],
        Waypoint {
            x_m: 30.0,
            y_m: 40.0,
            z_m: 100.0
        }
    );
    assert!(close(route.length_m(), 100.0, 1e-12));
    // Columns in any order.
    let r2 = Route::parse_csv("z_m,x_m,y_m\n1,2,3\n1,5,7\n", Path::new("r.csv"), None).unwrap();
    assert_eq!(r2.waypoints()[1].x_m, 5.0);
    assert_eq!(r2.waypoints()[1].z_m, 1.0);
}

#[test]
fn route_csv_errors_name_file_line_and_column() {
    let p = Path::new("route.csv");
    let cases: [(&str, &str); 7] = [
        (
            "x_m,y_m,z_m\n0,0,1\n1,abc,1\n",
            "route.csv:3: column 2 (y_m)",
        ),
        ("x_m,y_m,z_m\n0,0,1\n1,1\n", "route.csv:3: 2 fields"),
        ("x,y,z\n0,0,1\n", "route.csv:1: header"),
        ("x_m,y_m,z_m\n", "no waypoints"),
        ("# nothing\n\n", "empty file"),
        (
            "x_m,y_m,z_m\n\n0,0,1\n",
            "route.csv:3: route has a single waypoint",
        ),
        (
            "x_m,y_m,z_m\n0,0,inf\n1,1,1\n",
            "route.csv:2: column 3 (z_m)",
        ),
    ];
    for (text, want) in cases {
        let err = Route::parse_csv(text, p, None).unwrap_err();
        assert!(matches!(err, Error::Csv { .. }), "{err}");
        assert!(err.to_string().contains(want), "{err:?} lacks {want:?}");
    }
    // lat/lon needs a georeferenced map.
    let err = Route::parse_csv("lat,lon,alt_m\n1,2,3\n1,3,3\n", p, None).unwrap_err();
    assert!(err.to_string().contains("georeferenced map"), "{err}");
    let err =
        Route::parse_csv("lat,lon,alt_m\n1,2,3\n1,3,3\n", p, Some(&square_map())).unwrap_err();
    assert!(err.to_string().contains("route.csv:2"), "{err}");
    // All waypoints at one point.
    let err = Route::parse_csv("x_m,y_m,z_m\n1,1,1\n1,1,5\n", p, None).unwrap_err();
    assert!(matches!(err, Error::InvalidParameter { .. }), "{err}");
    // Missing file.
    let err = Route::read_csv(Path::new("/nonexistent/route.csv"), None).unwrap_err();
    assert!(matches!(err, Error::Io { .. }));
}

#[test]
fn lat_lon_route_on_atlanta_converts_to_local_metres() {
    let map = Map::from_geotiff(&aerial("spacenet_atlanta_pan_0.5m.tif")).unwrap();
    let (lat0, lon0) = map.lat_lon_from_local(-100.0, -50.0).unwrap();
    let (lat1, lon1) = map.lat_lon_from_local(120.0, 80.0).unwrap();
    let text = format!("lat,lon,alt_m\n{lat0:.10},{lon0:.10},100\n{lat1:.10},{lon1:.10},100\n");
    let p = temp_file("atl_route.csv", text.as_bytes());
    let route = Route::read_csv(&p, Some(&map)).unwrap();
    let w = route.waypoints();
    assert!(close(w[0].x_m, -100.0, 1e-3) && close(w[0].y_m, -50.0, 1e-3));
    assert!(close(w[1].x_m, 120.0, 1e-3) && close(w[1].y_m, 80.0, 1e-3));
    route.check_inside(&map).unwrap();
}

#[test]
fn route_outside_the_map_is_an_error_naming_the_line() {
    let map = square_map();
    let p = temp_file(
        "outside.csv",
        b"x_m,y_m,z_m\n0,0,50\n# far away\n500,0,50\n",
    );
    let route = Route::read_csv(&p, None).unwrap();
    let err = route.check_inside(&map).unwrap_err();
    assert!(matches!(err, Error::OutsideMap { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("line 4") && msg.contains("outside.csv") && msg.contains("square"),
        "{msg}"
    );
}

#[test]
fn checkpoints_are_spaced_along_the_route_with_headings() {
    let route = Route::new(vec![
        Waypoint {
            x_m: 0.0,
            y_m: 0.0,
            z_m: 100.0,
        },
        Waypoint {
            x_m: 0.0,
            y_m: 250.0,
            z_m: 100.0,
        },
        Waypoint {
            x_m: 100.0,
            y_m: 250.0,
            z_m: 200.0,
        },
    ])
    .unwrap();
    let cps = route.checkpoints(100.0).unwrap();
    let d: Vec<f64> = cps.iter().map(|c| c.distance_m).collect();
    assert_eq!(d, vec![0.0, 100.0, 200.0, 300.0, 350.0]);
    assert_eq!(
        cps.iter().map(|c| c.seq).collect::<Vec<_>>(),
        vec![0, 1, 2, 3, 4]
    );
    assert_eq!(
        (cps[0].x_m, cps[0].y_m, cps[0].heading_deg),
        (0.0, 0.0, 0.0)
    );
    assert_eq!((cps[2].x_m, cps[2].y_m), (0.0, 200.0));
    assert!(close(cps[3].x_m, 50.0, 1e-9) && close(cps[3].y_m, 250.0, 1e-9));
    assert!(close(cps[3].z_m, 150.0, 1e-9));
    assert_eq!(cps[3].heading_deg, 90.0);
    assert_eq!((cps[4].x_m, cps[4].y_m, cps[4].z_m), (100.0, 250.0, 200.0));
    assert_eq!(cps[4].heading_deg, 90.0);
    // With a minimum separation of 90 m the regular checkpoint 50 m before
    // the end is skipped; the end is kept and renumbered.
    let thinned = route.checkpoints_separated(100.0, 90.0).unwrap();
    let d: Vec<f64> = thinned.iter().map(|c| c.distance_m).collect();
    assert_eq!(d, vec![0.0, 100.0, 200.0, 350.0]);
    assert_eq!(thinned[3].seq, 3);
    assert_eq!(thinned[3], Checkpoint { seq: 3, ..cps[4] });
    // An exact multiple: no duplicate end checkpoint.
    assert_eq!(route.checkpoints(50.0).unwrap().len(), 8);
    // Spacing longer than the route: start and end.
    assert_eq!(route.checkpoints(1000.0).unwrap().len(), 2);
    for bad in [0.0, -5.0, f64::NAN, f64::INFINITY] {
        let err = route.checkpoints(bad).unwrap_err();
        assert!(matches!(err, Error::InvalidParameter { .. }), "{err}");
    }
}

#[test]
fn checkpoints_closer_than_the_minimum_separation_are_skipped() {
    let wp = |x_m, y_m| Waypoint {
        x_m,
        y_m,
        z_m: 50.0,
    };
    // A lawnmower turn: 330 m east, 45 m north, 315 m back west (690 m, a
    // multiple of the spacing). At 30 m spacing the checkpoints 360 m and
    // 390 m along it are (330, 30) and (315, 45): 21.2 m apart.
    let route = Route::new(vec![
        wp(0.0, 0.0),
        wp(330.0, 0.0),
        wp(330.0, 45.0),
        wp(15.0, 45.0),
    ])
    .unwrap();
    let every = route.checkpoints(30.0).unwrap();
    assert_eq!(every, route.checkpoints_separated(30.0, 0.0).unwrap());
    let at = |c: &[Checkpoint], x: f64, y: f64| {
        c.iter()
            .any(|p| close(p.x_m, x, 1e-9) && close(p.y_m, y, 1e-9))
    };
    assert!(at(&every, 330.0, 30.0) && at(&every, 315.0, 45.0));
    let min_gap = |c: &[Checkpoint]| {
        let mut m = f64::INFINITY;
        for (i, a) in c.iter().enumerate() {
            for b in &c[i + 1..] {
                m = m.min((a.x_m - b.x_m).hypot(a.y_m - b.y_m));
            }
        }
        m
    };
    assert!(
        close(min_gap(&every), 450f64.sqrt(), 1e-9),
        "{}",
        min_gap(&every)
    );
    let thinned = route.checkpoints_separated(30.0, 27.0).unwrap();
    assert_eq!(thinned.len(), every.len() - 1);
    assert!(at(&thinned, 330.0, 30.0) && !at(&thinned, 315.0, 45.0));
    assert!(min_gap(&thinned) >= 27.0, "{}", min_gap(&thinned));
    assert_eq!(
        thinned.iter().map(|c| c.seq).collect::<Vec<_>>(),
        (0..thinned.len()).collect::<Vec<_>>()
    );
    assert!(
        thinned
            .windows(2)
            .all(|w| w[0].distance_m < w[1].distance_m)
    );
    // A closed loop ends on its start: the end duplicates it and is skipped.
    let square = Route::new(vec![
        wp(0.0, 0.0),
        wp(90.0, 0.0),
        wp(90.0, 90.0),
        wp(0.0, 90.0),
        wp(0.0, 0.0),
    ])
    .unwrap();
    assert_eq!(square.checkpoints(30.0).unwrap().len(), 13);
    assert_eq!(square.checkpoints_separated(30.0, 27.0).unwrap().len(), 12);
    // A larger minimum thins a straight leg too; a bad one is refused.
    assert_eq!(
        route.checkpoints_separated(30.0, 61.0).unwrap()[1].distance_m,
        90.0
    );
    for bad in [-1.0, f64::NAN, f64::INFINITY] {
        let err = route.checkpoints_separated(30.0, bad).unwrap_err();
        assert!(err.to_string().contains("separation"), "{err}");
    }
}

#[test]
fn reversed_route_runs_backwards_with_opposite_headings() {
    let route = Route::new(vec![
        Waypoint {
            x_m: 0.0,
            y_m: 0.0,
            z_m: 10.0,
        },
        Waypoint {
            x_m: 30.0,
            y_m: 40.0,
            z_m: 20.0,
        },
        Waypoint {
            x_m: 30.0,
            y_m: 0.0,
            z_m: 30.0,
        },
    ])
    .unwrap();
    let back = route.reversed();
    assert_eq!(back.waypoints()[0], route.waypoints()[2]);
    assert_eq!(back.waypoints()[2], route.waypoints()[0]);
    assert_eq!(back.reversed(), route);
    assert!(close(back.length_m(), route.length_m(), 1e-12));
    let f = route.checkpoints(10.0).unwrap();
    let b = back.checkpoints(10.0).unwrap();
    assert_eq!(f.len(), b.len());
    // Heading on the first leg northeast-ish; on the reversed last leg the
    // opposite direction.
    let h_fwd = f[1].heading_deg;
    let h_back = b[b.len() - 1].heading_deg;
    assert!(close((h_fwd - h_back).rem_euclid(360.0), 180.0, 1e-9));
    assert!(close(h_fwd, 36.869_897_645_844, 1e-9));
}

#[test]
fn empty_and_single_point_routes_are_errors() {
    assert!(matches!(
        Route::new(vec![]),
        Err(Error::InvalidParameter { .. })
    ));
    let one = vec![Waypoint {
        x_m: 0.0,
        y_m: 0.0,
        z_m: 1.0,
    }];
    assert!(matches!(
        Route::new(one),
        Err(Error::InvalidParameter { .. })
    ));
}

#[test]
fn preliminary_flight_csv_resolves_images_against_its_folder() {
    let csv = temp_file(
        "flight.csv",
        b"image,x_m,y_m,z_m,heading_deg\nf0.png,0,0,100,0\nf1.png, 10, 0, 100, 90\n",
    );
    let dir = csv.parent().unwrap();
    std::fs::write(dir.join("f0.png"), b"x").unwrap();
    std::fs::write(dir.join("f1.png"), b"x").unwrap();
    let frames = read_preliminary_flight(&csv).unwrap();
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[1].image, dir.join("f1.png"));
    assert_eq!(
        (frames[1].x_m, frames[1].heading_deg, frames[1].line),
        (10.0, 90.0, 3)
    );

    let bad = temp_file(
        "flight_bad.csv",
        b"image,x_m,y_m,z_m,heading_deg\nnope.png,0,0,100,0\n",
    );
    let err = read_preliminary_flight(&bad).unwrap_err();
    assert!(
        err.to_string()
            .contains("flight_bad.csv:2: column 1 (image)"),
        "{err}"
    );
}

// -------------------------------------------------------------- footprints

#[test]
fn camera_footprint_follows_field_of_view_and_aspect() {
    let cam = Camera::new(90.0, 640, 480).unwrap();
    let (w, h) = cam.footprint_m(50.0).unwrap();
    assert!(close(w, 100.0, 1e-9) && close(h, 75.0, 1e-9));
    assert!(close(cam.gsd_m(50.0).unwrap(), 100.0 / 640.0, 1e-12));
    assert!(Camera::new(0.0, 640, 480).is_err());
    assert!(Camera::new(180.0, 640, 480).is_err());
    assert!(Camera::new(60.0, 0, 480).is_err());
    assert!(cam.footprint_m(0.0).is_err());
    assert!(cam.footprint_m(f64::NAN).is_err());
}

#[test]
fn north_up_cut_at_the_maps_gsd_reproduces_its_pixels() {
    let map = Map::from_geotiff(&aerial("spacenet_atlanta_pan_0.5m.tif")).unwrap();
    let (c0, r0, w, h) = (100usize, 250usize, 64usize, 48usize);
    let centre = map.local_from_pixel(
        c0 as f64 + (w as f64 - 1.0) / 2.0,
        r0 as f64 + (h as f64 - 1.0) / 2.0,
    );
    let size = (w as f64 * map.gsd_x_m(), h as f64 * map.gsd_y_m());
    let cut = map.cut_north_up(centre, size, (w, h)).unwrap();
    let img = map.to_image().unwrap();
    for j in 0..h {
        for i in 0..w {
            assert_eq!(cut.get(i, j), img.get(c0 + i, r0 + j), "({i}, {j})");
        }
    }
    // Same on the non-square geographic map.
    let vegas = Map::from_geotiff(&aerial("spacenet_vegas_pan_0.3m.tif")).unwrap();
    let centre = vegas.local_from_pixel(c0 as f64 + 31.5, r0 as f64 + 23.5);
    let size = (w as f64 * vegas.gsd_x_m(), h as f64 * vegas.gsd_y_m());
    let cut = vegas.cut_north_up(centre, size, (w, h)).unwrap();
    let img = vegas.to_image().unwrap();
    assert_eq!(cut.get(5, 7), img.get(c0 + 5, r0 + 7));
    assert_eq!(cut.get(63, 47), img.get(c0 + 63, r0 + 47));
}

#[test]
fn cut_rotated_by_90_degrees_is_the_rotated_crop() {
    let map = square_map();
    let n = 20usize;
    let (c0, r0) = (50usize, 30usize);
    let centre = map.local_from_pixel(c0 as f64 + 9.5, r0 as f64 + 9.5);
    let size = (n as f64, n as f64);
    let east_up = map.cut(centre, 90.0, size, (n, n)).unwrap();
    let img = map.to_image().unwrap();
    // Heading east: output up = east, output right = south.
    for j in 0..n {
        for i in 0..n {
            let want = img.get(c0 + (n - 1 - j), r0 + i);
            assert_eq!(east_up.get(i, j), want, "({i}, {j})");
        }
    }
    let south_up = map.cut(centre, 180.0, size, (n, n)).unwrap();
    assert_eq!(south_up.get(0, 0), img.get(c0 + n - 1, r0 + n - 1));
    let west_up = map.cut(centre, 270.0, size, (n, n)).unwrap();
    assert_eq!(west_up.get(0, 0), img.get(c0, r0 + n - 1));
}

#[test]
fn cut_bilinear_interpolates_between_pixels() {
    let map = square_map();
    // Half a pixel right of a pixel centre: the mean of two neighbours.
    let (x, y) = map.local_from_pixel(10.5, 20.0);
    let cut = map.cut_north_up((x, y), (1.0, 1.0), (1, 1)).unwrap();
    let img = map.to_image().unwrap();
    let want = (img.get(10, 20) + img.get(11, 20)) / 2.0;
    assert!((cut.get(0, 0) - want).abs() < 1e-3);
}

#[test]
fn cut_leaving_the_map_is_an_error_naming_the_point() {
    let map = square_map();
    let err = map
        .cut_north_up((95.0, 0.0), (20.0, 20.0), (20, 20))
        .unwrap_err();
    assert!(
        matches!(err, Error::OutsideMap { x_m, .. } if x_m == 95.0),
        "{err}"
    );
    assert!(err.to_string().contains("(95.00, 0.00)"), "{err}");
    // Exactly the whole map is fine; rotating it by 45° is not.
    map.cut_north_up((0.0, 0.0), (200.0, 100.0), (200, 100))
        .unwrap();
    assert!(map.cut((0.0, 0.0), 45.0, (200.0, 100.0), (50, 25)).is_err());
    assert!(map.cut_north_up((0.0, 0.0), (0.0, 10.0), (10, 10)).is_err());
    assert!(map.cut_north_up((0.0, 0.0), (10.0, 10.0), (0, 10)).is_err());
}

#[test]
fn cut_over_nodata_is_an_error() {
    let (w, h) = (50usize, 50usize);
    let img = GrayImage::new(w, h, vec![0.5; w * h]).unwrap();
    let mask: Vec<bool> = (0..w * h).map(|k| k % w < 10).collect();
    let map = Map::from_image("holes", img, Some(mask), 1.0).unwrap();
    let err = map
        .cut_north_up((-18.0, 0.0), (10.0, 10.0), (10, 10))
        .unwrap_err();
    assert!(matches!(err, Error::NoData { .. }), "{err}");
    map.cut_north_up((10.0, 0.0), (10.0, 10.0), (10, 10))
        .unwrap();
}

#[test]
fn camera_view_of_a_checkpoint_on_a_real_map() {
    let map = Map::from_geotiff(&aerial("spacenet_atlanta_pan_0.5m.tif")).unwrap();
    let route = Route::new(vec![
        Waypoint {
            x_m: -150.0,
            y_m: -150.0,
            z_m: 80.0,
        },
        Waypoint {
            x_m: 150.0,
            y_m: 150.0,
            z_m: 80.0,
        },
    ])
    .unwrap();
    route.check_inside(&map).unwrap();
    let cam = Camera::new(60.0, 64, 48).unwrap();
    for cp in route.checkpoints(100.0).unwrap() {
        let view = map
            .camera_view(&cam, cp.x_m, cp.y_m, cp.z_m, cp.heading_deg)
            .unwrap();
        assert_eq!((view.width(), view.height()), (64, 48));
    }
    // Far too high: the footprint leaves the map.
    assert!(matches!(
        map.camera_view(&cam, 0.0, 0.0, 1000.0, 0.0),
        Err(Error::OutsideMap { .. })
    ));
}

// ------------------------------------------------ GeoTIFF pixels, synthetic

#[test]
fn geotiff_pixels_are_the_files_raw_values_scaled() {
    use terranav::io::geotiff::read_geotiff;
    // Raw u16 values read independently (a plain struct-based TIFF strip
    // reader in Python): (col, row) → value, and the file's maximum.
    type Pixels = [((usize, usize), u16); 4];
    let cases: [(&str, u16, Pixels); 3] = [
        (
            "spacenet_atlanta_pan_0.5m.tif",
            6615,
            [
                ((0, 0), 132),
                ((450, 450), 686),
                ((899, 899), 949),
                ((456, 123), 579),
            ],
        ),
        (
            "spacenet_vegas_pan_0.3m.tif",
            2047,
            [
                ((0, 0), 632),
                ((650, 650), 398),
                ((1299, 1299), 721),
                ((456, 123), 706),
            ],
        ),
        (
            "spacenet_rotterdam_pan_0.5m.tif",
            1848,
            [
                ((0, 0), 252),
                ((300, 300), 157),
                ((599, 599), 136),
                ((456, 123), 153),
            ],
        ),
    ];
    for (name, max, pixels) in cases {
        let tif = read_geotiff(&aerial(name)).unwrap();
        assert_eq!((tif.bands, tif.bits_per_sample), (1, 16));
        let k = 16 - max.leading_zeros();
        assert_eq!(tif.value_scale, f64::from((1u32 << k) - 1), "{name}");
        for ((c, r), raw) in pixels {
            let got = f64::from(tif.image.get(c, r)) * tif.value_scale;
            assert_eq!(got.round(), f64::from(raw), "{name} ({c}, {r})");
        }
        // No pixel equals the nodata value 0 in these files.
        assert!(tif.nodata_mask.is_none(), "{name}");
    }
}

fn write_tiff(name: &str, write: impl FnOnce(&mut std::fs::File)) -> PathBuf {
    let p = temp_file(name, b"");
    let mut f = std::fs::File::create(&p).unwrap();
    write(&mut f);
    p
}

#[test]
fn four_band_float64_geotiff_is_bt601_of_the_first_three_with_nodata() {
    use tiff::encoder::{TiffEncoder, colortype::RGBA64Float};
    use tiff::tags::Tag;
    let (w, h) = (40u32, 30u32);
    let mut data = Vec::new();
    for k in 0..(w * h) as usize {
        let v = (k % 7) as f64 + 1.0;
        if k == 5 {
            data.extend_from_slice(&[0.0, 0.0, 0.0, 9.0]); // nodata: first 3 bands 0
        } else {
            data.extend_from_slice(&[v, 2.0 * v, 3.0 * v, 100.0]);
        }
    }
    let p = write_tiff("ms4.tif", |f| {
        let mut enc = TiffEncoder::new(f).unwrap();
        let mut img = enc.new_image::<RGBA64Float>(w, h).unwrap();
        let e = img.encoder();
        e.write_tag(Tag::ModelPixelScaleTag, &[2.0f64, 2.0, 0.0][..])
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
        e.write_tag(Tag::GdalNodata, "0").unwrap();
        img.write_data(&data).unwrap();
    });
    // The max rule (the percentile stretch, the default, is tested in
    // gis_values.rs).
    let max_rule = terranav::io::geotiff::RasterOptions {
        rule: terranav::io::geotiff::StretchRule::Max,
        ..Default::default()
    };
    let map = Map::open_with(&p, None, &max_rule).unwrap();
    assert_eq!(map.crs().epsg(), Some(32616));
    assert_eq!((map.width(), map.height()), (40, 30));
    assert_eq!(map.origin_crs(), (733_601.0, 3_725_139.0));
    assert!(close(map.gsd_x_m(), 2.0, 2e-3));
    assert!(map.is_nodata(5, 0).unwrap() && !map.is_nodata(6, 0).unwrap());
    let img = map.to_image().unwrap();
    // Luma of (v, 2v, 3v) = 1.815 v; floats scaled by the largest |sample|.
    let scale = 100.0;
    let v = 3.0; // pixel k = 2
    let want = (0.299 * v + 0.587 * 2.0 * v + 0.114 * 3.0 * v) / scale;
    assert!((f64::from(img.get(2, 0)) - want).abs() < 1e-6);
    assert_eq!(img.get(5, 0), 0.0);
}

#[test]
fn tiff_without_georeference_needs_a_gsd() {
    use tiff::encoder::{TiffEncoder, colortype::Gray16};
    let p = write_tiff("plain16.tif", |f| {
        let data: Vec<u16> = (0..100u16).map(|k| k * 600).collect();
        TiffEncoder::new(f)
            .unwrap()
            .write_image::<Gray16>(10, 10, &data)
            .unwrap();
    });
    let err = Map::open(&p, None).unwrap_err();
    assert!(matches!(err, Error::NoGeoreference { .. }));
    assert_eq!(
        err.to_string(),
        format!("map {} has no georeference; pass --gsd-m", p.display())
    );
    assert!(matches!(
        Map::from_geotiff(&p),
        Err(Error::NoGeoreference { .. })
    ));
    let max_rule = terranav::io::geotiff::RasterOptions {
        rule: terranav::io::geotiff::StretchRule::Max,
        ..Default::default()
    };
    let map = Map::open_with(&p, Some(2.0), &max_rule).unwrap();
    assert_eq!(map.crs(), Crs::Unreferenced);
    assert_eq!(map.bounds_m(), [-10.0, -10.0, 10.0, 10.0]);
    // Full 16-bit range by the max rule: divided by 65535.
    let img = map.to_image().unwrap();
    assert!((f64::from(img.get(9, 9)) - 99.0 * 600.0 / 65535.0).abs() < 1e-6);
}

#[test]
fn pixel_is_point_geographic_tiff_ties_the_pixel_centre() {
    use tiff::encoder::{TiffEncoder, colortype::Gray8};
    use tiff::tags::Tag;
    let p = write_tiff("point.tif", |f| {
        let mut enc = TiffEncoder::new(f).unwrap();
        let mut img = enc.new_image::<Gray8>(20, 20).unwrap();
        let e = img.encoder();
        e.write_tag(Tag::ModelPixelScaleTag, &[1e-5f64, 1e-5, 0.0][..])
            .unwrap();
        e.write_tag(
            Tag::ModelTiepointTag,
            &[0.0f64, 0.0, 0.0, 10.0, 50.0, 0.0][..],
        )
        .unwrap();
        e.write_tag(
            Tag::GeoKeyDirectoryTag,
            &[
                1u16, 1, 0, 3, 1024, 0, 1, 2, 1025, 0, 1, 2, 2048, 0, 1, 4326,
            ][..],
        )
        .unwrap();
        img.write_data(&[128u8; 400]).unwrap();
    });
    let map = Map::open(&p, None).unwrap();
    assert_eq!(map.crs(), Crs::Geographic { epsg: Some(4326) });
    assert_eq!(map.origin_crs(), (10.0, 50.0));
    let (x, y) = map.local_from_lat_lon(50.0, 10.0).unwrap();
    let (c, r) = map.pixel_from_local(x, y);
    assert!(close(c, 0.0, 1e-6) && close(r, 0.0, 1e-6));
    // 1e-5° at 50° N: ≈ 0.717 m E–W, ≈ 1.112 m N–S.
    assert!(close(map.gsd_x_m(), 0.7169, 1e-3), "{}", map.gsd_x_m());
    assert!(close(map.gsd_y_m(), 1.1122, 1e-3), "{}", map.gsd_y_m());
    let img = map.to_image().unwrap();
    assert!((img.get(3, 3) - 128.0 / 255.0).abs() < 1e-6);
}

#[test]
fn home_can_be_moved_to_a_local_point_or_lat_lon() {
    let map = Map::from_geotiff(&aerial("spacenet_atlanta_pan_0.5m.tif")).unwrap();
    let (lat, lon) = map.lat_lon_from_local(100.0, -40.0).unwrap();
    let moved = map.clone().with_home_lat_lon(lat, lon).unwrap();
    let (x, y) = moved.local_from_pixel(449.5, 449.5);
    assert!(close(x, -100.0, 1e-6) && close(y, 40.0, 1e-6), "{x} {y}");
    let shifted = map.with_home_local(10.0, 20.0);
    let (x, y) = shifted.local_from_pixel(449.5, 449.5);
    assert!(close(x, -10.0, 1e-9) && close(y, -20.0, 1e-9));
}

#[test]
fn a_map_read_by_window_gives_the_pixels_of_the_whole_file_decoded() {
    use terranav::io::geotiff::read_geotiff;
    use terranav::sim::camera::{CameraModel, Pose, render_geometry};
    for name in [
        "spacenet_atlanta_pan_0.5m.tif",
        "spacenet_vegas_pan_0.3m.tif",
    ] {
        let path = aerial(name);
        // read_geotiff scales by the max rule; the windowed map the same.
        let max_rule = terranav::io::geotiff::RasterOptions {
            rule: terranav::io::geotiff::StretchRule::Max,
            ..Default::default()
        };
        let windowed = Map::open_with(&path, None, &max_rule).unwrap();
        let whole = Map::from_decoded_geotiff(&path, read_geotiff(&path).unwrap()).unwrap();
        assert_eq!(windowed.to_image().unwrap(), whole.to_image().unwrap());
        // Rotated cuts and tilted camera frames sample the same pixels.
        let cut = |m: &Map| m.cut((12.3, -20.7), 33.0, (60.0, 45.0), (90, 70)).unwrap();
        assert_eq!(cut(&windowed), cut(&whole), "{name}");
        let model = CameraModel {
            hfov_deg: 60.0,
            resolution_px: 96,
            blur_sigma_px: 0.0,
            noise_sigma: 0.0,
            brightness_drift: 0.0,
            contrast_drift: 0.0,
            drift_tau_s: 30.0,
        };
        let pose = Pose {
            position_m: [-15.0, 22.0, 60.0],
            heading_deg: 117.0,
            roll_deg: 8.0,
            pitch_deg: -11.0,
        };
        assert_eq!(
            render_geometry(&windowed, &model, &pose).unwrap(),
            render_geometry(&whole, &model, &pose).unwrap(),
            "{name}"
        );
        let block = windowed.read_window(100, 200, 7, 5).unwrap();
        let img = whole.to_image().unwrap();
        assert_eq!((block.width, block.height), (7, 5));
        assert_eq!(block.values[2 * 7 + 3], img.get(103, 202));
    }
}
