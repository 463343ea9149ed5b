//! The reliability threshold calibrated on decoys end to end: `base build`
//! calibrates and says so, `base info` (text and JSON) prints it, `eval`
//! uses it unless `--min-reliability` is given and draws the calibration
//! curve; bad flags are refused naming them, with no file left; `base
//! verify` checks the whole base; where the route covers the map, the
//! decoys and eval's negatives are cut with their neighbours held out, and
//! both say so.

mod common;
use common::{ATLANTA, fails_with, stderr, stdout, temp_dir, terranav};

const ROUTE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../data/routes/atlanta_lawnmower.csv"
);

fn build_args<'a>(out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "base",
        "build",
        "--map",
        ATLANTA,
        "--route",
        ROUTE,
        "--spacing-m",
        "60",
        "--altitude-m",
        "50",
        "--methods",
        "am,ft",
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    args
}

#[test]
fn build_calibrates_info_prints_and_eval_uses_the_threshold() {
    let dir = temp_dir("calibration-cli");
    let base = dir.join("atl.tnav");
    let b = base.to_str().unwrap();
    let out = terranav(&build_args(
        b,
        &["--decoys", "40", "--false-fix-rate", "0.05"],
    ));
    assert!(out.status.success(), "{}", stderr(&out));
    let o = stdout(&out);
    assert!(
        o.contains("calibrated on 40 decoys for a false-fix rate of 5 %"),
        "{o}"
    );
    let info = stdout(&terranav(&["base", "info", b]));
    assert!(info.contains("calibrated on 40 decoys"), "{info}");
    // `base verify` reads and checks everything.
    let out = terranav(&["base", "verify", b]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stdout(&out).contains(": ok ("), "{}", stdout(&out));
    let json: serde_json::Value =
        serde_json::from_str(&stdout(&terranav(&["base", "info", b, "--json"]))).unwrap();
    let c = &json["calibration"];
    assert_eq!(
        c["kappas"].as_array().unwrap().len() + c["inconsistent"].as_u64().unwrap() as usize,
        40
    );
    assert_eq!(c["places"], "off-route");
    assert!(!o.contains("held out"), "{o}");
    let threshold = json["min_reliability"].as_f64().unwrap();
    assert_eq!(threshold, c["threshold"].as_f64().unwrap());
    assert!(threshold >= 0.15, "{threshold}");
    // eval uses the base's threshold, or the flag's; --curve draws a PNG.
    let curve = dir.join("curve.png");
    let eval = |extra: &[&str]| {
        let mut a = vec![
            "eval", "--base", b, "--map", ATLANTA, "--trials", "6", "--json",
        ];
        a.extend_from_slice(extra);
        let out = terranav(&a);
        assert!(out.status.success(), "{}", stderr(&out));
        serde_json::from_str::<serde_json::Value>(&stdout(&out)).unwrap()
    };
    let v = eval(&["--curve", curve.to_str().unwrap()]);
    assert_eq!(v["min_reliability"].as_f64().unwrap(), threshold);
    let png = std::fs::read(&curve).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // Not a base: refused naming the file.
    fails_with(&["base", "verify", curve.to_str().unwrap()], &["curve.png"]);
    // 61 thresholds for each of the ensemble and NCC.
    assert_eq!(v["curve"].as_array().unwrap().len(), 122);
    let v = eval(&["--min-reliability", "0.5"]);
    assert_eq!(v["min_reliability"].as_f64().unwrap(), 0.5);
    // --trials-csv: one row per trial, in order, agreeing with the report.
    let trials = dir.join("trials.csv");
    let v = eval(&["--trials-csv", trials.to_str().unwrap()]);
    let text = std::fs::read_to_string(&trials).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 22, "{header:?}");
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 6);
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), header.len(), "{r:?}");
        assert_eq!(r[col("trial")], k.to_string());
        // The appended columns: κ_O never for an inconsistent fix, else a
        // κ in [0, 1]; the pose corrections always with a fix.
        if !r[col("ensemble_seq")].is_empty() {
            let o = r[col("ensemble_orientation_reliability")];
            if r[col("ensemble_consistent")] != "true" {
                assert!(o.is_empty(), "{r:?}");
            } else if !o.is_empty() {
                assert!((0.0..=1.0).contains(&o.parse::<f64>().unwrap()), "{r:?}");
            }
            r[col("ensemble_heading_correction_deg")]
                .parse::<f64>()
                .unwrap();
            assert!(r[col("ensemble_scale_correction")].parse::<f64>().unwrap() > 0.0);
        }
    }
    let positives = rows.iter().filter(|r| !r[col("seq")].is_empty()).count();
    assert_eq!(positives as u64, v["positives"].as_u64().unwrap());
    let ensemble = v["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == "ensemble")
        .unwrap();
    let top1 = rows
        .iter()
        .filter(|r| !r[col("seq")].is_empty() && r[col("seq")] == r[col("ensemble_seq")])
        .count();
    assert_eq!(
        top1 as f64 / positives.max(1) as f64,
        ensemble["top1"].as_f64().unwrap()
    );
    let accepted = rows
        .iter()
        .filter(|r| !r[col("seq")].is_empty() && r[col("ensemble_accepted")] == "true")
        .count();
    assert_eq!(
        accepted as f64 / positives.max(1) as f64,
        ensemble["accepted"].as_f64().unwrap()
    );
    // An unwritable path is refused naming the flag.
    fails_with(
        &[
            "eval",
            "--base",
            b,
            "--map",
            ATLANTA,
            "--trials",
            "1",
            "--trials-csv",
            "/nonexistent/dir/t.csv",
        ],
        &["--trials-csv"],
    );
    // Without decoys: the default, said so.
    let plain = dir.join("plain.tnav");
    let out = terranav(&build_args(plain.to_str().unwrap(), &["--decoys", "0"]));
    assert!(stdout(&out).contains("κ ≥ 0.15 (the default; --decoys 0)"));
    let info = stdout(&terranav(&["base", "info", plain.to_str().unwrap()]));
    assert!(info.contains("built without decoys"), "{info}");
    // A bad rate is refused by name, and no file is written.
    let bad = dir.join("bad.tnav");
    let bad_s = bad.to_str().unwrap();
    fails_with(
        &build_args(bad_s, &["--false-fix-rate", "0"]),
        &["--false-fix-rate 0", "(0, 1)"],
    );
    assert!(!bad.exists());
    fails_with(&build_args(bad_s, &["--decoys", "-3"]), &["-3"]);
    assert!(!bad.exists());
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_route_that_covers_the_map_is_calibrated_and_evaluated_with_neighbours_held_out() {
    let dir = temp_dir("calibration-cli-covering");
    // A 3 × 3 grid every 150 m at 100 m (a 115 m footprint) over the
    // 450 m map: no place 1.5 footprints from every checkpoint.
    let cps = dir.join("cps.csv");
    let rows: String = (0..9)
        .map(|i| format!("{},{}\n", -150 + 150 * (i % 3), -150 + 150 * (i / 3)))
        .collect();
    std::fs::write(&cps, format!("x_m,y_m\n{rows}")).unwrap();
    let base = dir.join("grid.tnav");
    let b = base.to_str().unwrap();
    let out = terranav(&[
        "base",
        "build",
        "--map",
        ATLANTA,
        "--checkpoints",
        cps.to_str().unwrap(),
        "--altitude-m",
        "100",
        "--methods",
        "am,ft",
        "--decoys",
        "20",
        "--out",
        b,
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let o = stdout(&out);
    assert!(
        o.contains("calibrated on 20 decoys (the route covers the map: each searched with the checkpoints near it held out)"),
        "{o}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&stdout(&terranav(&["base", "info", b, "--json"]))).unwrap();
    assert_eq!(json["calibration"]["places"], "held-out");
    // eval's negatives too: every trial one, none refused.
    let args = [
        "eval",
        "--base",
        b,
        "--map",
        ATLANTA,
        "--trials",
        "6",
        "--negatives",
        "1",
    ];
    let out = terranav(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    let o = stdout(&out);
    assert!(
        o.contains("0 positives, 6 negatives (the route covers the map: each with the checkpoints near it held out)"),
        "{o}"
    );
    let out = terranav(&[&args[..], &["--json"]].concat());
    let v: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(v["negative_places"], "held-out");
    std::fs::remove_dir_all(dir).unwrap();
}
