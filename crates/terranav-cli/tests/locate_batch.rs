//! `terranav locate` on a batch of frames cut from the bundled Atlanta
//! orthophoto at known places: one row per frame in input order, failures
//! in their rows, the poses CSV and its errors, the atomic CSV, and
//! sequential localisation against single-frame calls.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

mod common;
use common::{ATLANTA, fails_with, stderr, stdout, temp_dir, terranav};
use terranav::io::base::ReferenceBase;
use terranav::io::footprint::Camera;
use terranav::io::map::Map;

const ROUTE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../data/routes/atlanta_lawnmower.csv"
);

/// One base for every test of this file: the lawnmower route at 50 m,
/// checkpoints every 60 m, all six methods.
fn base() -> &'static (PathBuf, ReferenceBase) {
    static BASE: OnceLock<(PathBuf, ReferenceBase)> = OnceLock::new();
    BASE.get_or_init(|| {
        let dir = temp_dir("batch-base");
        let path = dir.join("atl.tnav");
        let out = terranav(&[
            "base",
            "build",
            "--decoys",
            "0",
            "--map",
            ATLANTA,
            "--route",
            ROUTE,
            "--spacing-m",
            "60",
            "--altitude-m",
            "50",
            "--out",
            path.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        let b = ReferenceBase::open(&path, None).unwrap();
        (path, b)
    })
}

fn base_arg() -> &'static str {
    base().0.to_str().unwrap()
}

/// A test's temporary folder, removed when the test passes (kept for a
/// look when it fails).
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Scratch {
        Scratch(temp_dir(name))
    }
}

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// Where a frame was cut: checkpoint, true position, heading.
#[derive(Clone, Copy, Debug)]
struct Cut {
    seq: usize,
    x_m: f64,
    y_m: f64,
    heading_deg: f64,
}

/// Writes the camera's view at checkpoint `index` shifted by (`dx`, `dy`) m
/// with `heading_deg` as `dir/name` (PNG).
fn cut(dir: &Path, name: &str, index: usize, (dx, dy): (f64, f64), heading_deg: f64) -> Cut {
    static MAP: OnceLock<Map> = OnceLock::new();
    let map = MAP.get_or_init(|| Map::open(Path::new(ATLANTA), None).unwrap());
    let b = &base().1;
    let c = b.checkpoints[index].checkpoint;
    let camera = Camera::new(60.0, b.params.frame_width_px, b.params.frame_height_px).unwrap();
    let frame = map
        .camera_view(&camera, c.x_m + dx, c.y_m + dy, 50.0, heading_deg)
        .unwrap();
    terranav::io::frame::write_gray_png(&dir.join(name), &frame).unwrap();
    Cut {
        seq: c.seq,
        x_m: c.x_m + dx,
        y_m: c.y_m + dy,
        heading_deg,
    }
}

/// The JSON lines of stdout, each parsed.
fn json_lines(text: &str) -> Vec<serde_json::Value> {
    text.lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

fn run_ok(args: &[&str]) -> (String, String) {
    let out = terranav(args);
    assert!(out.status.success(), "{args:?}: {}", stderr(&out));
    (stdout(&out), stderr(&out))
}

/// A fix at the right checkpoint, accepted, within 1 m of the truth.
fn assert_fixed(row: &serde_json::Value, truth: &Cut) {
    assert_eq!(row["status"], "ok", "{row}");
    assert_eq!(row["seq"], truth.seq, "{row}");
    assert_eq!(row["accepted"], true, "{row}");
    let (x, y) = (row["x_m"].as_f64().unwrap(), row["y_m"].as_f64().unwrap());
    assert!(
        (x - truth.x_m).hypot(y - truth.y_m) < 1.0,
        "{row} vs {truth:?}"
    );
    assert!(row["time_ms"].as_f64().unwrap() > 0.0, "{row}");
    // Frames cut with their exact pose: the pose search finds no error.
    let heading = row["heading_correction_deg"].as_f64().unwrap();
    let scale = row["scale_correction"].as_f64().unwrap();
    assert!(heading.abs() < 1.0 && (scale - 1.0).abs() < 0.02, "{row}");
}

#[test]
fn a_folder_a_glob_and_a_list_give_one_row_per_frame_in_input_order() {
    let dir = Scratch::new("batch-order");
    // Written in another order than their names sort in.
    let c = cut(&dir, "f3.png", 7, (4.0, -3.0), 0.0);
    let a = cut(&dir, "f1.png", 2, (-5.0, 2.0), 0.0);
    let b = cut(&dir, "f2.png", 12, (0.0, 6.0), 0.0);
    std::fs::write(dir.join("notes.txt"), "not a frame").unwrap();
    let d = dir.to_str().unwrap();
    let view = ["--heading-deg", "0", "--altitude-m", "50"];
    let with = |extra: &[&str]| {
        let mut args = vec!["locate", base_arg()];
        args.extend_from_slice(extra);
        args.extend_from_slice(&view);
        json_lines(&run_ok(&args).0)
    };
    // A folder: its images sorted by file name (notes.txt is no image).
    let rows = with(&["--frames", d]);
    assert_eq!(rows.len(), 3, "{rows:?}");
    for (row, (name, truth)) in rows
        .iter()
        .zip([("f1.png", a), ("f2.png", b), ("f3.png", c)])
    {
        assert!(row["image"].as_str().unwrap().ends_with(name), "{row}");
        assert_fixed(row, &truth);
        assert!(row["error_m"].is_null(), "no truth given: {row}");
    }
    // A glob: matching files, sorted.
    let rows = with(&["--frames", &format!("{d}/f?.png")]);
    assert_eq!(rows.len(), 3);
    let rows = with(&["--frames", &format!("{d}/*3.png")]);
    assert_eq!(rows.len(), 1);
    assert_fixed(&rows[0], &c);
    // FRAME arguments: in the order given.
    let (p3, p1) = (dir.join("f3.png"), dir.join("f1.png"));
    let rows = with(&[p3.to_str().unwrap(), p1.to_str().unwrap()]);
    assert_eq!(rows.len(), 2);
    assert_fixed(&rows[0], &c);
    assert_fixed(&rows[1], &a);
    // One FRAME without batch flags: today's report, not a row.
    let (o, _) = run_ok(&[
        "locate",
        base_arg(),
        p1.to_str().unwrap(),
        "--heading-deg",
        "0",
        "--altitude-m",
        "50",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&o).unwrap();
    assert_eq!(v["fix"]["seq"], a.seq, "{o}");
    assert!(v["candidates"].is_array(), "{o}");
    // Nothing to locate.
    let jpg = format!("{d}/*.jpg");
    let mut args = vec!["locate", base_arg(), "--frames", &jpg];
    args.extend_from_slice(&view);
    fails_with(&args, &["no file matches"]);
    let empty = Scratch::new("batch-empty");
    fails_with(
        &[
            "locate",
            base_arg(),
            "--frames",
            empty.to_str().unwrap(),
            "--heading-deg",
            "0",
            "--altitude-m",
            "50",
        ],
        &["no frames in the folder"],
    );
}

#[test]
fn an_unreadable_or_flat_frame_is_reported_in_its_row_and_the_batch_goes_on() {
    let dir = Scratch::new("batch-bad");
    let a = cut(&dir, "a.png", 3, (2.0, 2.0), 0.0);
    std::fs::write(dir.join("b.png"), b"this is not a PNG").unwrap();
    let p = &base().1.params;
    let flat = terranav::GrayImage::new(
        p.frame_width_px,
        p.frame_height_px,
        vec![0.5; p.frame_width_px * p.frame_height_px],
    )
    .unwrap();
    terranav::io::frame::write_gray_png(&dir.join("c.png"), &flat).unwrap();
    let d = cut(&dir, "d.png", 9, (-3.0, 0.0), 0.0);
    let (o, e) = run_ok(&[
        "locate",
        base_arg(),
        "--frames",
        dir.to_str().unwrap(),
        "--heading-deg",
        "0",
        "--altitude-m",
        "50",
    ]);
    let rows = json_lines(&o);
    assert_eq!(rows.len(), 4, "{o}");
    assert_fixed(&rows[0], &a);
    let bad = rows[1]["status"].as_str().unwrap();
    assert!(
        bad.starts_with("unreadable: ") && bad.contains("b.png"),
        "{bad}"
    );
    assert!(rows[1]["seq"].is_null() && rows[1]["time_ms"].is_null());
    let flat = rows[2]["status"].as_str().unwrap();
    assert!(flat.starts_with("flat terrain"), "{flat}");
    assert_fixed(&rows[3], &d);
    assert!(
        e.contains("locate: 4 frames, 2 accepted, 0 rejected, 2 failed, median time_ms"),
        "{e}"
    );
}

#[test]
fn poses_give_each_frame_its_view_and_the_error_of_its_fix() {
    let dir = Scratch::new("batch-poses");
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let a = cut(&frames, "a.png", 4, (3.0, -4.0), 30.0);
    let b = cut(&frames, "b.png", 10, (-2.0, 5.0), 200.0);
    let line = |name: &str, c: &Cut| format!("{name},{},50,{},{}\n", c.heading_deg, c.x_m, c.y_m);
    let poses = dir.join("poses.csv");
    let text = format!(
        "# a flight\nimage,heading_deg,altitude_m,x_m,y_m\n{}{}frames/gone.png,0,50,0,0\n",
        line("frames/a.png", &a),
        line("frames/b.png", &b)
    );
    std::fs::write(&poses, &text).unwrap();
    let poses_s = poses.to_str().unwrap();
    // --poses alone: its rows are the frames, in its order.
    let rows = json_lines(&run_ok(&["locate", base_arg(), "--poses", poses_s]).0);
    assert_eq!(rows.len(), 3, "{rows:?}");
    assert_fixed(&rows[0], &a);
    assert_fixed(&rows[1], &b);
    for (row, c) in rows.iter().zip([a, b]) {
        let (x, y) = (row["x_m"].as_f64().unwrap(), row["y_m"].as_f64().unwrap());
        let err = row["error_m"].as_f64().unwrap();
        assert!((err - (x - c.x_m).hypot(y - c.y_m)).abs() < 1e-9, "{row}");
    }
    let gone = rows[2]["status"].as_str().unwrap();
    assert!(
        gone.starts_with("missing: no such file") && gone.contains("line 5"),
        "{gone}"
    );
    // With --frames: each frame takes the pose of its file name; a listed
    // frame not on disk gets its row after them.
    let rows = json_lines(
        &run_ok(&[
            "locate",
            base_arg(),
            "--frames",
            frames.to_str().unwrap(),
            "--poses",
            poses_s,
        ])
        .0,
    );
    assert_eq!(rows.len(), 3);
    assert_fixed(&rows[0], &a);
    assert_fixed(&rows[1], &b);
    assert!(
        rows[2]["status"]
            .as_str()
            .unwrap()
            .contains("not among the frames"),
        "{}",
        rows[2]
    );
    // A frame on disk without a pose is an error naming it.
    cut(&frames, "extra.png", 5, (0.0, 0.0), 0.0);
    let frames_s = frames.to_str().unwrap();
    fails_with(
        &[
            "locate",
            base_arg(),
            "--frames",
            frames_s,
            "--poses",
            poses_s,
        ],
        &["extra.png", "no row in --poses", "poses.csv"],
    );
    // Errors of the file name the file, the line and the field.
    let bad = |name: &str, text: &str, needles: &[&str]| {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let mut all = vec![name];
        all.extend_from_slice(needles);
        fails_with(
            &["locate", base_arg(), "--poses", path.to_str().unwrap()],
            &all,
        );
    };
    let head = "image,heading_deg,altitude_m\n";
    bad(
        "num.csv",
        &format!("{head}frames/a.png,30,50\nframes/b.png,north,50\n"),
        &["line 3", "field heading_deg", "\"north\" is not a number"],
    );
    bad(
        "alt.csv",
        &format!("{head}frames/a.png,30,-5\n"),
        &["line 2", "field altitude_m", "positive"],
    );
    bad(
        "col.csv",
        "image,heading_deg\nframes/a.png,30\n",
        &["line 1", "no column \"altitude_m\""],
    );
    bad(
        "xy.csv",
        "image,heading_deg,altitude_m,x_m\nframes/a.png,30,50,1\n",
        &["line 1", "x_m and y_m"],
    );
    bad(
        "fields.csv",
        &format!("{head}frames/a.png,30\n"),
        &["line 2", "2 fields, the header has 3"],
    );
    bad(
        "twice.csv",
        &format!("{head}frames/a.png,30,50\n\nframes/a.png,30,50\n"),
        &["line 4", "listed again (first at line 2)"],
    );
    bad("empty.csv", "# nothing\n", &["empty"]);
    fails_with(
        &["locate", base_arg(), "--poses", "/nonexistent/poses.csv"],
        &["/nonexistent/poses.csv"],
    );
    // --poses and a view for every frame exclude each other.
    fails_with(
        &[
            "locate",
            base_arg(),
            "--poses",
            poses_s,
            "--heading-deg",
            "0",
        ],
        &["--heading-deg"],
    );
}

/// The files of `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn the_csv_is_written_whole_at_the_end_and_not_at_all_by_a_failed_run() {
    let dir = Scratch::new("batch-csv");
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let a = cut(&frames, "a.png", 1, (1.0, 1.0), 0.0);
    let b = cut(&frames, "b,comma.png", 6, (-4.0, 3.0), 0.0);
    let out = dir.join("out.csv");
    let out_s = out.to_str().unwrap();
    let frames_s = frames.to_str().unwrap();
    let view = ["--heading-deg", "0", "--altitude-m", "50"];
    let mut args = vec!["locate", base_arg(), "--frames", frames_s, "--csv", out_s];
    args.extend_from_slice(&view);
    let (o, e) = run_ok(&args);
    assert!(o.is_empty(), "--csv without --json prints no rows: {o}");
    assert!(e.contains("2 frames, 2 accepted"), "{e}");
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "image,seq,reliability,accepted,x_m,y_m,heading_correction_deg,scale_correction,error_m,time_ms,status"
    );
    assert_eq!(lines.len(), 3, "{text}");
    for (line, truth) in lines[1..].iter().zip([a, b]) {
        // The comma in a file name is quoted: split after the image field.
        let (image, rest) = if let Some(stripped) = line.strip_prefix('"') {
            let end = stripped.find("\",").unwrap();
            (&stripped[..end], &stripped[end + 2..])
        } else {
            line.split_once(',').unwrap()
        };
        let f: Vec<&str> = rest.split(',').collect();
        assert_eq!(f.len(), 10, "{line}");
        assert!(image.starts_with(frames_s), "{line}");
        assert_eq!(f[0], truth.seq.to_string(), "{line}");
        assert_eq!(f[2], "true", "{line}");
        let (x, y): (f64, f64) = (f[3].parse().unwrap(), f[4].parse().unwrap());
        assert!((x - truth.x_m).hypot(y - truth.y_m) < 1.0, "{line}");
        // Heading and scale corrections (the exact pose: about 0 and 1), no
        // truth for error_m.
        let heading: f64 = f[5].parse().unwrap();
        let scale: f64 = f[6].parse().unwrap();
        assert!(heading.abs() < 1.0 && (scale - 1.0).abs() < 0.02, "{line}");
        assert_eq!(f[7], "", "{line}");
        assert!(f[8].parse::<f64>().unwrap() > 0.0, "{line}");
        assert_eq!(f[9], "ok", "{line}");
    }
    // --json as well: the same rows on stdout.
    let mut with_json = args.clone();
    with_json.push("--json");
    assert_eq!(json_lines(&run_ok(&with_json).0).len(), 2);
    // Failed runs leave the previous file byte for byte, and no temporary.
    let before = std::fs::read(&out).unwrap();
    let poses = dir.join("poses.csv");
    std::fs::write(&poses, "image,heading_deg,altitude_m\na.png,0,oops\n").unwrap();
    fails_with(
        &[
            "locate",
            base_arg(),
            "--frames",
            frames_s,
            "--poses",
            poses.to_str().unwrap(),
            "--csv",
            out_s,
        ],
        &["line 2", "altitude_m"],
    );
    let mut bad_base = vec![
        "locate",
        "/nonexistent/base.tnav",
        "--frames",
        frames_s,
        "--csv",
        out_s,
    ];
    bad_base.extend_from_slice(&view);
    fails_with(&bad_base, &["/nonexistent/base.tnav"]);
    assert_eq!(std::fs::read(&out).unwrap(), before);
    assert_eq!(listing(&dir), ["frames", "out.csv", "poses.csv"]);
    // Without a previous file, a failed run leaves none.
    let fresh = dir.join("fresh.csv");
    bad_base[5] = fresh.to_str().unwrap();
    fails_with(&bad_base, &["/nonexistent/base.tnav"]);
    assert!(!fresh.exists());
    assert_eq!(listing(&dir), ["frames", "out.csv", "poses.csv"]);
}

#[test]
fn a_batch_killed_after_its_first_row_leaves_no_csv() {
    use std::io::BufRead;
    let dir = Scratch::new("batch-kill");
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    cut(&frames, "f0000.png", 2, (1.0, 1.0), 0.0);
    for i in 1..200 {
        std::fs::copy(
            frames.join("f0000.png"),
            frames.join(format!("f{i:04}.png")),
        )
        .unwrap();
    }
    let out = dir.join("out.csv");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_terranav"))
        .args([
            "locate",
            base_arg(),
            "--frames",
            frames.to_str().unwrap(),
            "--heading-deg",
            "0",
            "--altitude-m",
            "50",
            "--csv",
            out.to_str().unwrap(),
            "--json",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // The first JSON line: the batch is under way, 199 frames to go.
    let mut first = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success(), "the batch finished before the kill");
    let row: serde_json::Value = serde_json::from_str(&first).unwrap();
    assert_eq!(row["status"], "ok", "{first}");
    assert_eq!(listing(&dir), ["frames"], "no CSV and no temporary");
}

#[test]
fn sequential_gives_the_fixes_of_single_frame_calls_where_the_gate_holds_the_truth() {
    let dir = Scratch::new("batch-seq");
    // Along the first leg of the route (checkpoints 0–5, 60 m apart, east),
    // one frame per checkpoint with a small shift.
    let shifts = [
        (2.0, 1.0),
        (-3.0, 2.0),
        (4.0, -2.0),
        (1.0, 3.0),
        (-2.0, -3.0),
        (3.0, 0.0),
    ];
    let cuts: Vec<Cut> = shifts
        .iter()
        .enumerate()
        .map(|(i, &s)| cut(&dir, &format!("{i:02}.png"), i, s, 0.0))
        .collect();
    let view = ["--heading-deg", "0", "--altitude-m", "50"];
    let mut args = vec![
        "locate",
        base_arg(),
        "--frames",
        dir.to_str().unwrap(),
        "--sequential",
    ];
    args.extend_from_slice(&view);
    let (o, e) = run_ok(&args);
    let rows = json_lines(&o);
    assert_eq!(rows.len(), cuts.len(), "{o}");
    assert!(e.contains("6 frames, 6 accepted"), "{e}");
    for (i, (row, truth)) in rows.iter().zip(&cuts).enumerate() {
        assert_fixed(row, truth);
        let frame = dir.join(format!("{i:02}.png"));
        let mut single = vec!["locate", base_arg(), frame.to_str().unwrap(), "--json"];
        single.extend_from_slice(&view);
        let v: serde_json::Value = serde_json::from_str(&run_ok(&single).0).unwrap();
        let fix = &v["fix"];
        assert_eq!(row["seq"], fix["seq"], "frame {i}");
        for k in ["x_m", "y_m"] {
            let (s, b) = (row[k].as_f64().unwrap(), fix[k].as_f64().unwrap());
            assert!((s - b).abs() < 1e-9, "frame {i} {k}: {s} vs {b}");
        }
    }
    // The gate is applied: after two fixes at the start of the route, a
    // frame of the route's last checkpoint is outside it (an independent
    // batch finds it).
    let jump = Scratch::new("batch-jump");
    cut(&jump, "0.png", 0, (0.0, 0.0), 0.0);
    cut(&jump, "1.png", 1, (0.0, 0.0), 0.0);
    let last = base().1.checkpoints.len() - 1;
    let far = cut(&jump, "2.png", last, (0.0, 0.0), 0.0);
    let mut on_jump = vec!["locate", base_arg(), "--frames", jump.to_str().unwrap()];
    on_jump.extend_from_slice(&view);
    let rows = json_lines(&run_ok(&on_jump).0);
    assert_fixed(&rows[2], &far);
    on_jump.push("--sequential");
    let rows = json_lines(&run_ok(&on_jump).0);
    assert_eq!(rows[1]["seq"], 1, "{}", rows[1]);
    assert_ne!(rows[2]["seq"], far.seq, "{}", rows[2]);
    // --near gates every frame alike, so it does not go with --sequential.
    let mut near = args.clone();
    near.extend(["--near", "0,0"]);
    fails_with(&near, &["--near"]);
}

/// A negative frame (its grey levels inverted, as vegetation between the
/// visible and near-infrared): where brightness and AM-O disagree, the
/// single-frame report says why the fix is rejected, and names AM-O's
/// first, the right checkpoint.
#[test]
fn a_fix_whose_representations_disagree_is_reported_as_such() {
    let dir = Scratch::new("batch-negative");
    let mut flagged = 0;
    for (k, index) in [1usize, 4, 7, 10, 13, 16].into_iter().enumerate() {
        let name = format!("neg{k}.png");
        let truth = cut(&dir, &name, index, (2.0, -3.0), 0.0);
        let path = dir.join(&name);
        let img = terranav::io::frame::read_gray(&path).unwrap();
        let neg = terranav::GrayImage::new(
            img.width(),
            img.height(),
            img.pixels().iter().map(|v| 1.0 - v).collect(),
        )
        .unwrap();
        terranav::io::frame::write_gray_png(&path, &neg).unwrap();
        let args = [
            "locate",
            base_arg(),
            path.to_str().unwrap(),
            "--heading-deg",
            "0",
            "--altitude-m",
            "50",
        ];
        let json: serde_json::Value =
            serde_json::from_str(&run_ok(&[&args[..], &["--json"]].concat()).0).unwrap();
        let fix = &json["fix"];
        if fix["consistent"] == false {
            flagged += 1;
            assert_eq!(fix["accepted"], false, "{fix}");
            assert_eq!(fix["seq"], truth.seq, "{fix}");
            let (text, _) = run_ok(&args);
            assert!(
                text.contains("REJECTED (the representations disagree"),
                "{text}"
            );
            assert!(
                text.contains(&format!("checkpoint #{}", truth.seq)),
                "{text}"
            );
        }
    }
    assert!(flagged >= 1, "no negative frame was flagged");
}
