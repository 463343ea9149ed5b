//! The reliability threshold calibrated on decoys (issue 11 item 4,
//! docs/recognition.md "Reliability"): on fresh decoys of the same real map
//! (another seed), the threshold accepts the share of decoys it was set for,
//! within the calibration's own 95 % interval; the calibration is stored in
//! the base and read back; where the route covers the map, decoys and
//! negatives are searched with their neighbouring checkpoints held out.

mod common;

use common::atlanta;
use terranav::eval::{
    CalibrationConfig, DecoyPlaces, EvalConfig, Perturbation, calibrate, evaluate,
};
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
    // A rate the decoys can resolve (8 of 200 accepted; 15 of them pass
    // the consistency check at 282c63b, the others are never accepted), no
    // floor: the threshold is the decoys' own.
    let config = CalibrationConfig {
        decoys: 200,
        false_fix_rate: 0.04,
        floor: 0.0,
        seed: 1,
    };
    let c = calibrate(&map, &rec, &config, |_, _| {}).unwrap().unwrap();
    assert_eq!(c.decoys(), 200);
    assert_eq!(c.threshold, c.decoy_threshold);
    let k = c.accepted_at(c.threshold);
    assert!(k <= 8, "{k} of 200 decoys accepted at a 4 % rate");
    // Not a degenerate threshold: a little lower accepts more.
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
        "stated 4 % outside the fresh interval {lo2}–{hi2}"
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

/// A 3 × 3 grid every 150 m over the 450 m Atlanta map at 100 m: a
/// footprint of 115 m, so no place of the map is 1.5 footprints from every
/// checkpoint (a survey route that covers its map).
fn covering_recognizer() -> (terranav::io::map::Map, Recognizer, f64) {
    let map = atlanta();
    let params = BaseParams::new(60.0, (116, 116), 100.0).unwrap();
    let cps = common::grid_checkpoints(150.0, 100.0);
    let base = ReferenceBase::build(&map, &cps, &params, |_, _| {}).unwrap();
    let footprint = 116.0 * params.gsd_m();
    let rec = Recognizer::new(base, SearchOptions::default()).unwrap();
    (map, rec, footprint)
}

#[test]
fn a_route_that_covers_its_map_gets_decoys_with_their_neighbours_held_out() {
    let (map, rec) = recognizer();
    let footprint = 116.0 * rec.base().params.gsd_m();
    assert_eq!(
        DecoyPlaces::for_map(&map, rec.base(), footprint),
        DecoyPlaces::OffRoute
    );
    let (map, rec, footprint) = covering_recognizer();
    assert_eq!(
        DecoyPlaces::for_map(&map, rec.base(), footprint),
        DecoyPlaces::HeldOut
    );
    let config = CalibrationConfig {
        decoys: 40,
        false_fix_rate: 0.05,
        floor: 0.15,
        seed: 1,
    };
    let c = calibrate(&map, &rec, &config, |_, _| {}).unwrap().unwrap();
    assert_eq!(c.places, DecoyPlaces::HeldOut);
    assert_eq!(c.decoys(), 40);
    assert!(c.threshold >= 0.15);
}

#[test]
fn negatives_on_a_covering_route_are_never_placed_at_a_held_out_checkpoint() {
    let (map, rec, footprint) = covering_recognizer();
    let config = EvalConfig {
        trials: 30,
        seed: 4,
        negative_fraction: 1.0,
        perturbation: Perturbation::default(),
    };
    let report = evaluate(&map, &map, &rec, &config, |_, _| {}).unwrap();
    assert_eq!(report.negative_places, DecoyPlaces::HeldOut);
    assert_eq!(report.negatives, 30);
    let cps = &rec.base().checkpoints;
    let mut near = 0;
    for t in &report.trials {
        assert!(t.truth.is_none());
        let distance = |i: usize| {
            let c = &cps[i].checkpoint;
            (c.x_m - t.x_m).hypot(c.y_m - t.y_m)
        };
        // Every negative has a checkpoint near it (the route covers the
        // map) — the one a search over all of them could find.
        if cps
            .iter()
            .enumerate()
            .any(|(i, _)| distance(i) < 1.5 * footprint)
        {
            near += 1;
        }
        for fix in [&t.ensemble, &t.ncc].into_iter().flatten() {
            assert!(
                distance(fix.index) >= 1.5 * footprint,
                "trial {}: fix at checkpoint {} only {:.0} m from the frame, which was held out",
                t.trial,
                fix.index,
                distance(fix.index)
            );
            assert!(!fix.right);
        }
    }
    assert_eq!(near, 30);
}
