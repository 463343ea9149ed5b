//! The reliability threshold calibrated on decoys (issue 11 item 4,
//! docs/recognition.md "Reliability"): on fresh decoys of the same real map
//! (another seed), the threshold accepts the share of decoys it was set for,
//! within the calibration's own 95 % interval; the calibration is stored in
//! the base and read back.

mod common;

use common::atlanta;
use terranav::eval::{CalibrationConfig, calibrate};
use terranav::io::base::{BaseParams, ReferenceBase, clopper_pearson};
use terranav::localization::{Recognizer, SearchOptions};

fn recognizer() -> (terranav::io::map::Map, Recognizer) {
    let map = atlanta();
    let params = BaseParams::new(60.0, (116, 116), 50.0).unwrap();
    let base = common::grid_base(&map, &params);
    let rec = Recognizer::new(base, SearchOptions::default()).unwrap();
    (map, rec)
}

#[test]
fn the_calibrated_threshold_reproduces_its_false_fix_rate_on_fresh_decoys() {
    let (map, rec) = recognizer();
    // A rate the decoys can resolve (≥ 10 of 200 accepted), no floor: the
    // threshold is the decoys' own.
    let config = CalibrationConfig {
        decoys: 200,
        false_fix_rate: 0.1,
        floor: 0.0,
        seed: 1,
    };
    let c = calibrate(&map, &rec, &config, |_, _| {}).unwrap().unwrap();
    assert_eq!(c.decoys(), 200);
    assert_eq!(c.threshold, c.decoy_threshold);
    let k = c.accepted_at(c.threshold);
    assert!(k <= 20, "{k} of 200 decoys accepted at a 10 % rate");
    // Not a degenerate threshold: a little lower accepts more than 20.
    assert!(
        c.accepted_at(c.threshold - 0.02) > k,
        "threshold {} is not at the decoys' tail",
        c.threshold
    );
    let (rate, lo, hi) = c.rate_interval();
    // Fresh decoys: another seed.
    let fresh = calibrate(
        &map,
        &rec,
        &CalibrationConfig { seed: 2, ..config },
        |_, _| {},
    )
    .unwrap()
    .unwrap();
    let k2 = fresh.accepted_at(c.threshold);
    let rate2 = k2 as f64 / fresh.decoys() as f64;
    assert!(
        (lo..=hi).contains(&rate2),
        "fresh decoys: {k2} of {} accepted at κ ≥ {:.3} ({:.1} %), outside the calibration's \
         95 % interval {:.1}–{:.1} % (its estimate {:.1} %)",
        fresh.decoys(),
        c.threshold,
        100.0 * rate2,
        100.0 * lo,
        100.0 * hi,
        100.0 * rate
    );
    // And the stated rate lies within the fresh decoys' own interval.
    let (lo2, hi2) = clopper_pearson(k2, fresh.decoys(), 0.05);
    assert!(
        (lo2..=hi2).contains(&config.false_fix_rate),
        "stated 10 % outside the fresh interval {lo2}–{hi2}"
    );
}

#[test]
fn the_calibration_is_stored_in_the_base() {
    let (map, rec) = recognizer();
    let config = CalibrationConfig {
        decoys: 20,
        false_fix_rate: 0.05,
        floor: 0.15,
        seed: 3,
    };
    let c = calibrate(&map, &rec, &config, |_, _| {}).unwrap().unwrap();
    assert!(c.threshold >= 0.15);
    let mut base = rec.base().clone();
    base.calibration = Some(c.clone());
    let dir = common::temp_dir("calibration");
    let path = dir.join("cal.tnav");
    base.write(&path).unwrap();
    let back = ReferenceBase::open(&path, None).unwrap();
    assert_eq!(back.calibration.as_ref(), Some(&c));
    assert_eq!(back.calibrated_threshold(), Some(c.threshold));
    // Zero decoys or a rate out of (0, 1) are refused naming the value.
    for bad in [
        CalibrationConfig {
            decoys: 0,
            ..config
        },
        CalibrationConfig {
            false_fix_rate: 1.5,
            ..config
        },
    ] {
        let e = calibrate(&map, &rec, &bad, |_, _| {})
            .unwrap_err()
            .to_string();
        assert!(e.contains("decoys") || e.contains("false-fix-rate"), "{e}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}
