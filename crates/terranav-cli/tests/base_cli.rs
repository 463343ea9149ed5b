//! `terranav base build`, `base info`, `locate` and `eval` end to end on the
//! bundled Atlanta orthophoto, and their errors on bad input.

use std::process::{Command, Output};

mod common;
use common::{AERO1, ATLANTA, temp_dir, terranav};

const ROUTE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../data/routes/atlanta_lawnmower.csv"
);
fn text(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn build(out: &str, extra: &[&str]) -> Output {
    build_spaced(out, "60", extra)
}

/// `base build` over the bundled lawnmower route at 50 m with checkpoints
/// every `spacing_m`.
fn build_spaced(out: &str, spacing_m: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "base",
        "build",
        "--decoys",
        "0",
        "--map",
        ATLANTA,
        "--route",
        ROUTE,
        "--spacing-m",
        spacing_m,
        "--altitude-m",
        "50",
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    terranav(&args)
}

#[test]
fn a_base_whose_checkpoints_are_not_assessed_says_so() {
    let dir = temp_dir("unassessed");
    // 40×40 px frames (1.4 m/px): a 46 px reference, the adequacy family's
    // steps 1 and 2 px (assessed, no warning); 24×24 px: a 27 px
    // reference, too small even for those (equal weights, a warning).
    for (frame, warned) in [("40x40", false), ("24x24", true)] {
        let base = dir.join(format!("b{frame}.tnav"));
        let out = build(base.to_str().unwrap(), &["--frame-px", frame]);
        let (_, e) = text(&out);
        assert!(out.status.success(), "{e}");
        assert_eq!(
            e.contains("warning: adequacy not assessed at"),
            warned,
            "{frame}: {e}"
        );
        let info = terranav(&["base", "info", base.to_str().unwrap()]);
        let (o, _) = text(&info);
        let n = terranav::io::base::ReferenceBase::open(&base, None)
            .unwrap()
            .checkpoints
            .len();
        let assessed = if warned { 0 } else { n };
        assert!(
            o.contains(&format!("mean Φ of {assessed} of {n} checkpoint profiles")),
            "{o}"
        );
    }
}

#[test]
fn build_info_and_locate_a_frame_cut_from_the_map() {
    let dir = temp_dir("ok");
    let base = dir.join("atl.tnav");
    let base_s = base.to_str().unwrap();
    let out = build(base_s, &["--methods", "am,dtw,ft"]);
    let (o, e) = text(&out);
    assert!(out.status.success(), "{e}");
    assert!(o.contains("checkpoints"), "{o}");
    let out = terranav(&["base", "info", base_s]);
    let (o, e) = text(&out);
    assert!(out.status.success(), "{e}");
    assert!(
        o.contains("AM") && o.contains("DTW") && o.contains("FT") && !o.contains("DDTW"),
        "{o}"
    );

    // A frame at a known place: checkpoint 2 of the route, shifted 4 m east,
    // heading 30°, written as PNG.
    use terranav::io::footprint::Camera;
    let map = terranav::io::map::Map::open(std::path::Path::new(ATLANTA), None).unwrap();
    let b = terranav::io::base::ReferenceBase::open(&base, None).unwrap();
    let c = b.checkpoints[2].checkpoint;
    let camera = Camera::new(60.0, b.params.frame_width_px, b.params.frame_height_px).unwrap();
    let frame = map
        .camera_view(&camera, c.x_m + 4.0, c.y_m, 50.0, 30.0)
        .unwrap();
    let png = dir.join("frame.png");
    terranav::io::frame::write_gray_png(&png, &frame).unwrap();
    let out = terranav(&[
        "locate",
        base_s,
        png.to_str().unwrap(),
        "--heading-deg",
        "30",
        "--altitude-m",
        "50",
        "--json",
    ]);
    let (o, e) = text(&out);
    assert!(out.status.success(), "{e}");
    let v: serde_json::Value = serde_json::from_str(&o).unwrap();
    assert_eq!(v["fix"]["seq"], c.seq);
    assert_eq!(v["fix"]["accepted"], true);
    let (x, y) = (
        v["fix"]["x_m"].as_f64().unwrap(),
        v["fix"]["y_m"].as_f64().unwrap(),
    );
    assert!((x - c.x_m - 4.0).hypot(y - c.y_m) < 1.0, "{o}");
    // Gated near a far-away checkpoint, the true one cannot be chosen.
    let far = b.checkpoints.last().unwrap().checkpoint;
    let near = format!("{},{}", far.x_m, far.y_m);
    let out = terranav(&[
        "locate",
        base_s,
        png.to_str().unwrap(),
        "--heading-deg",
        "30",
        "--altitude-m",
        "50",
        "--near",
        &near,
        "--sigma-m",
        "5",
        "--json",
    ]);
    let (o, e) = text(&out);
    assert!(out.status.success(), "{e}");
    let v: serde_json::Value = serde_json::from_str(&o).unwrap();
    assert_ne!(v["fix"]["seq"], c.seq);
}

#[test]
fn bad_inputs_give_clear_errors_and_leave_no_file() {
    let dir = temp_dir("bad");
    let out_path = dir.join("x.tnav");
    let out_s = out_path.to_str().unwrap();
    let expect = |out: Output, needle: &str| {
        let (_, e) = text(&out);
        assert!(!out.status.success());
        assert!(e.contains(needle), "expected {needle:?} in {e}");
        assert!(!e.contains("panicked"), "{e}");
    };
    // Indexed below: 3 the map, 5 the route, 7 the spacing.
    let mut args = vec![
        "base",
        "build",
        "--map",
        ATLANTA,
        "--route",
        ROUTE,
        "--spacing-m",
        "0",
        "--altitude-m",
        "50",
        "--out",
        out_s,
        "--decoys",
        "0",
    ];
    expect(terranav(&args), "--spacing-m");
    args[7] = "-5";
    expect(terranav(&args), "--spacing-m");
    args[7] = "50";
    for bad in ["-1", "nan"] {
        let mut with = args.clone();
        with.extend(["--min-separation-m", bad]);
        expect(terranav(&with), "--min-separation-m");
    }
    // A route outside the map.
    let far = dir.join("far.csv");
    std::fs::write(&far, "x_m,y_m,z_m\n0,0,50\n5000,0,50\n").unwrap();
    args[5] = far.to_str().unwrap();
    args[7] = "50";
    expect(terranav(&args), "leaves map");
    // An empty route.
    let empty = dir.join("empty.csv");
    std::fs::write(&empty, "x_m,y_m,z_m\n").unwrap();
    args[5] = empty.to_str().unwrap();
    expect(terranav(&args), "no waypoints");
    // A map without georeference and no --gsd-m.
    args[3] = AERO1;
    args[5] = ROUTE;
    expect(terranav(&args), "--gsd-m");
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        2,
        "only the two CSVs remain"
    );
    // A base that does not exist.
    expect(
        terranav(&["base", "info", "/nonexistent/base.tnav"]),
        "/nonexistent/base.tnav",
    );
    expect(
        terranav(&[
            "locate",
            "/nonexistent/base.tnav",
            AERO1,
            "--heading-deg",
            "0",
            "--altitude-m",
            "50",
        ]),
        "/nonexistent/base.tnav",
    );
}

#[test]
fn eval_prints_a_row_per_method_the_ensemble_and_ncc() {
    let dir = temp_dir("eval");
    let base = dir.join("atl.tnav");
    let out = build(base.to_str().unwrap(), &["--methods", "am,dm"]);
    assert!(out.status.success(), "{}", text(&out).1);
    let out = terranav(&[
        "eval",
        "--base",
        base.to_str().unwrap(),
        "--map",
        ATLANTA,
        "--trials",
        "6",
        "--seed",
        "2",
    ]);
    let (o, e) = text(&out);
    assert!(out.status.success(), "{e}");
    for row in ["| AM |", "| DM |", "| ensemble |", "| NCC |"] {
        assert!(o.contains(row), "{o}");
    }
    // The shift is a fraction of the footprint: --shift-frac; the old
    // --shift-m (which never was metres) is refused.
    let eval = |extra: &[&str]| {
        let mut a = vec![
            "eval",
            "--base",
            base.to_str().unwrap(),
            "--map",
            ATLANTA,
            "--trials",
            "4",
            "--json",
        ];
        a.extend_from_slice(extra);
        terranav(&a)
    };
    let out = eval(&["--shift-frac", "0.1", "--weighting", "per-checkpoint"]);
    let (o, e) = text(&out);
    assert!(out.status.success(), "{e}");
    let v: serde_json::Value = serde_json::from_str(&o).unwrap();
    assert!(v["shortlisted_fraction"].as_f64().unwrap() > 0.0, "{o}");
    let out = eval(&["--shift-m", "0.1"]);
    assert!(!out.status.success());
    assert!(text(&out).1.contains("--shift-m"), "{}", text(&out).1);
    let out = eval(&["--weighting", "sideways"]);
    assert!(!out.status.success());
}

#[test]
fn base_info_shows_global_and_per_checkpoint_adequacy() {
    let dir = temp_dir("info");
    let base = dir.join("atl.tnav");
    let out = build(base.to_str().unwrap(), &[]);
    assert!(out.status.success(), "{}", text(&out).1);
    let out = terranav(&["base", "info", base.to_str().unwrap()]);
    let (o, e) = text(&out);
    assert!(out.status.success(), "{e}");
    let b = terranav::io::base::ReferenceBase::open(&base, None).unwrap();
    let n = b.checkpoints.len();
    assert!(o.contains(&format!("of {n} checkpoint profiles")), "{o}");
    let global = b.global().unwrap();
    assert!(global.assessed, "{global:?}");
    // Measured weights, not the equal placeholder of schema 1.
    let members = b.params.members();
    assert_eq!(
        members.len(),
        9,
        "six methods on brightness, AM, DM, FT on orientation"
    );
    let w: Vec<f64> = members.iter().map(|&m| *global.weights.get(m)).collect();
    assert!(w.iter().any(|&x| (x - 1.0 / 9.0).abs() > 1e-3), "{w:?}");
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9, "{w:?}");
    for m in members {
        assert!(
            o.contains(&format!("{:<6}  {:.4}", m.label(), global.weights.get(m))),
            "{o}"
        );
    }
}

#[test]
fn a_frame_of_another_size_is_resampled_with_a_note() {
    let dir = temp_dir("resample");
    let base = dir.join("atl.tnav");
    let base_s = base.to_str().unwrap();
    let out = build(base_s, &["--methods", "am,ft"]);
    assert!(out.status.success(), "{}", text(&out).1);
    let b = terranav::io::base::ReferenceBase::open(&base, None).unwrap();
    let c = b.checkpoints[3].checkpoint;
    let map = terranav::io::map::Map::open(std::path::Path::new(ATLANTA), None).unwrap();
    // The same ground with a camera of 3/4 the resolution.
    let (w, h) = (
        b.params.frame_width_px * 3 / 4,
        b.params.frame_height_px * 3 / 4,
    );
    let camera = terranav::io::footprint::Camera::new(60.0, w, h).unwrap();
    let frame = map.camera_view(&camera, c.x_m, c.y_m, 50.0, 0.0).unwrap();
    let png = dir.join("small.png");
    terranav::io::frame::write_gray_png(&png, &frame).unwrap();
    let out = terranav(&[
        "locate",
        base_s,
        png.to_str().unwrap(),
        "--heading-deg",
        "0",
        "--altitude-m",
        "50",
        "--json",
    ]);
    let (o, e) = text(&out);
    assert!(out.status.success(), "{e}");
    assert!(
        e.contains(&format!("frame is {w}×{h} px")) && e.contains("resampled"),
        "{e}"
    );
    let v: serde_json::Value = serde_json::from_str(&o).unwrap();
    assert_eq!(v["fix"]["seq"], c.seq, "{o}");
    assert!(v["note"].as_str().unwrap().contains("resampled"), "{o}");
}

/// Files of `dir` other than hidden temporaries of a killed build.
fn visible_files(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[cfg(unix)]
#[test]
fn a_build_killed_by_sigkill_leaves_the_previous_base_intact_and_no_stray_files() {
    let dir = temp_dir("sigkill");
    let base = dir.join("atl.tnav");
    let base_s = base.to_str().unwrap();
    // The previous base: every 60 m.
    let out = build(base_s, &["--methods", "am"]);
    assert!(out.status.success(), "{}", text(&out).1);
    let before = std::fs::read(&base).unwrap();
    let mut killed_while_writing = 0;
    for _attempt in 0..4 {
        // A larger build (every 20 m) over the same file, killed with
        // SIGKILL (Child::kill on Unix) as soon as its temporary file
        // appears, i.e. while it writes.
        let mut child = Command::new(env!("CARGO_BIN_EXE_terranav"))
            .args([
                "base",
                "build",
                "--decoys",
                "0",
                "--map",
                ATLANTA,
                "--route",
                ROUTE,
                "--spacing-m",
                "20",
                "--altitude-m",
                "50",
                "--out",
                base_s,
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let started = std::time::Instant::now();
        loop {
            if visible_files(&dir).iter().any(|f| f.ends_with(".tmp")) {
                killed_while_writing += 1;
                break;
            }
            if child.try_wait().unwrap().is_some()
                || started.elapsed() > std::time::Duration::from_secs(600)
            {
                break;
            }
            std::thread::sleep(std::time::Duration::from_micros(100));
        }
        let _ = child.kill();
        let status = child.wait().unwrap();
        let opened = terranav::io::base::ReferenceBase::open(&base, None)
            .expect("the base opens after the kill");
        // Killed before the rename: the previous base, byte for byte; killed
        // after it (or finished): the whole new base. Never anything else.
        if std::fs::read(&base).unwrap() != before {
            assert!(
                opened.checkpoints.len() > 40,
                "neither the previous nor the new base ({status:?})"
            );
        }
        // Only the base and (if killed while writing) its hidden temporary.
        for f in visible_files(&dir) {
            assert!(
                f == "atl.tnav" || (f.starts_with(".atl.tnav.") && f.contains(".tmp")),
                "stray file {f}"
            );
        }
        if killed_while_writing > 0 {
            break;
        }
    }
    assert!(
        killed_while_writing > 0,
        "the build was never caught while writing"
    );
    // A later build is not tripped by the leftovers and removes them.
    let out = build(base_s, &["--methods", "am"]);
    assert!(out.status.success(), "{}", text(&out).1);
    assert_eq!(visible_files(&dir), vec!["atl.tnav".to_string()]);
    assert_eq!(std::fs::read(&base).unwrap(), before);
}

#[test]
fn info_names_near_duplicate_checkpoints_and_min_separation_skips_them() {
    let dir = temp_dir("separation");
    let (all, sep) = (dir.join("all.tnav"), dir.join("sep.tnav"));
    let spaced = |out: &std::path::Path, extra: &[&str]| {
        let mut args = vec!["--methods", "am"];
        args.extend_from_slice(extra);
        let o = build_spaced(out.to_str().unwrap(), "30", &args);
        assert!(o.status.success(), "{}", text(&o).1);
        text(&o).0
    };
    // Every 30 m along the lawnmower: each of its four 90° turns leaves two
    // checkpoints 21.2 m apart, inside each other's ±25.3 m search reach.
    let o = spaced(&all, &[]);
    assert!(
        o.contains("62 checkpoints") && !o.contains("skipped"),
        "{o}"
    );
    let info = text(&terranav(&["base", "info", all.to_str().unwrap()])).0;
    assert!(
        info.contains("min 21.2 m") && info.contains("4 pairs within ±25.3 m"),
        "{info}"
    );
    let o = spaced(&sep, &["--min-separation-m", "27"]);
    assert!(
        o.contains("58 checkpoints") && o.contains("4 skipped"),
        "{o}"
    );
    let info = text(&terranav(&["base", "info", sep.to_str().unwrap()])).0;
    assert!(
        info.contains("min 30.0 m") && !info.contains("pairs"),
        "{info}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
