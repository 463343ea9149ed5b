//! The consistency check of the members (issue 11, docs/recognition.md "The
//! search"): a fix whose representations point at different checkpoints is
//! not accepted, whatever κ, and names AM-O's first. A negative of a real frame (its grey levels
//! inverted: vegetation dark in the visible, bright in near-infrared) keeps
//! its edges, so the orientation members still find its checkpoint while
//! the brightness members do not. The fix then names the checkpoint the
//! orientation members rank first.

mod common;

use common::atlanta;
use terranav::ViewGeometry;
use terranav::imagery::{GrayImage, Representation};
use terranav::io::base::{BaseParams, ReferenceBase};
use terranav::io::footprint::Camera;
use terranav::io::map::Map;
use terranav::localization::{Consistency, Recognizer, SearchOptions};

/// The grid base of 116 px frames at 50 m with `representations`.
fn base(map: &Map, representations: &[Representation]) -> ReferenceBase {
    let mut params = BaseParams::new(60.0, (116, 116), 50.0).unwrap();
    params.representations = representations.to_vec();
    common::grid_base(map, &params)
}

fn negative(frame: &GrayImage) -> GrayImage {
    let (lo, hi) = frame
        .pixels()
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let data = frame.pixels().iter().map(|&v| hi + lo - v).collect();
    GrayImage::new(frame.width(), frame.height(), data).unwrap()
}

#[test]
fn representations_that_disagree_make_the_fix_unaccepted() {
    let map = atlanta();
    let both = base(&map, &Representation::ALL);
    let orientation = base(&map, &[Representation::Orientation]);
    let p = both.params.clone();
    let camera = Camera::new(p.hfov_deg, p.frame_width_px, p.frame_height_px).unwrap();
    let rec_both = Recognizer::new(both, SearchOptions::default()).unwrap();
    let rec_o = Recognizer::new(orientation, SearchOptions::default()).unwrap();
    let mut flagged = 0;
    for (i, heading) in [(4, 30.0), (0, 200.0), (8, 95.0), (2, 310.0)] {
        let c = rec_both.base().checkpoints[i].checkpoint;
        let frame = map
            .camera_view(&camera, c.x_m + 3.0, c.y_m - 2.0, p.altitude_m, heading)
            .unwrap();
        let view = ViewGeometry::level(heading, p.altitude_m, p.hfov_deg);
        // The frame as the map sees it: accepted, consistent, right.
        let (fix, _) = rec_both
            .locate(&rec_both.query(&frame, &view).unwrap())
            .unwrap();
        assert_eq!(fix.index, i);
        assert!(fix.accepted && fix.consistent, "{fix:?}");
        // Its negative: the orientation members alone accept it, right.
        let neg = negative(&frame);
        let (fix_o, _) = rec_o.locate(&rec_o.query(&neg, &view).unwrap()).unwrap();
        assert_eq!(fix_o.index, i, "{fix_o:?}");
        assert!(fix_o.accepted && fix_o.consistent, "{fix_o:?}");
        // With brightness too, the representations mostly disagree: such a
        // fix is not accepted, and its P* is AM-O's first, the right one.
        // Where brightness happens to rank the right one first too, the
        // fix is right and may be accepted.
        let (fix_b, _) = rec_both
            .locate(&rec_both.query(&neg, &view).unwrap())
            .unwrap();
        assert_eq!(fix_b.index, i, "{fix_b:?}");
        if !fix_b.consistent {
            flagged += 1;
            assert!(!fix_b.accepted, "{fix_b:?}");
        }
    }
    // The check, not a low κ, flagged them.
    assert!(flagged >= 2, "{flagged} of 4 flagged inconsistent");
}

/// The check reads the distances the search already has (every member of
/// the top-k compared, pruned or not): the same decision as on distances
/// computed afresh, and the pruned search's distances equal brute force's.
#[test]
fn the_check_on_the_searchs_distances_equals_the_check_on_fresh_ones() {
    let map = atlanta();
    let both = base(&map, &Representation::ALL);
    let p = both.params.clone();
    let camera = Camera::new(p.hfov_deg, p.frame_width_px, p.frame_height_px).unwrap();
    let pruned = Recognizer::new(both.clone(), SearchOptions::default()).unwrap();
    let brute = Recognizer::new(
        both,
        SearchOptions {
            pruning: false,
            ..SearchOptions::default()
        },
    )
    .unwrap();
    let (mut agree, mut disagree, mut oriented) = (0, 0, 0);
    for (i, heading) in [(4, 30.0), (0, 200.0), (8, 95.0), (2, 310.0), (6, 140.0)] {
        let c = pruned.base().checkpoints[i].checkpoint;
        let frame = map
            .camera_view(&camera, c.x_m - 2.0, c.y_m + 4.0, p.altitude_m, heading)
            .unwrap();
        let view = ViewGeometry::level(heading, p.altitude_m, p.hfov_deg);
        for f in [frame.clone(), negative(&frame)] {
            let q = pruned.query(&f, &view).unwrap();
            let rp = pruned.recognize(&q);
            let rb = brute.recognize(&q);
            assert_eq!(rp.candidates.len(), rb.candidates.len());
            for (a, b) in rp.candidates.iter().zip(&rb.candidates) {
                assert_eq!(
                    (a.index, a.offset_px, a.pose),
                    (b.index, b.offset_px, b.pose)
                );
                for &m in &pruned.base().params.members() {
                    assert_eq!(
                        a.distances.get(m).to_bits(),
                        b.distances.get(m).to_bits(),
                        "{m:?} at checkpoint {}",
                        a.index
                    );
                }
            }
            // The appearance-invariant member's ranking of the shortlist:
            // the same first and κ, pruned or not.
            let (ip, ib) = (
                rp.invariant.as_ref().unwrap(),
                rb.invariant.as_ref().unwrap(),
            );
            assert_eq!(
                (
                    ip.candidate.index,
                    ip.candidate.offset_px,
                    ip.candidate.pose
                ),
                (
                    ib.candidate.index,
                    ib.candidate.offset_px,
                    ib.candidate.pose
                )
            );
            assert_eq!(ip.distance.to_bits(), ib.distance.to_bits());
            assert_eq!(ip.reliability.to_bits(), ib.reliability.to_bits());
            // The same decision (the first's distances may be partial where
            // the pruned search stopped early: compare what decides).
            let key = |c: Consistency| match c {
                Consistency::Agree {
                    orientation_reliability,
                } => orientation_reliability.map(|k| (usize::MAX, (0, 0), k.to_bits(), 0)),
                Consistency::Disagree {
                    first,
                    reliability,
                    score,
                } => Some((
                    first.index,
                    first.offset_px,
                    reliability.to_bits(),
                    score.to_bits(),
                )),
            };
            let kept = pruned.consistency(&q, &rp);
            assert_eq!(key(kept.clone()), key(brute.consistency(&q, &rb)));
            // κ_O by its definition, from the brute-force candidates' own
            // distances: the orientation members' mean D_k / s_k, sorted.
            if let Consistency::Agree {
                orientation_reliability: Some(k),
            } = brute.consistency(&q, &rb)
            {
                let members: Vec<_> = brute
                    .base()
                    .params
                    .members()
                    .into_iter()
                    .filter(|m| m.representation == Representation::Orientation)
                    .collect();
                let scales = &brute.base().scales;
                let mut means: Vec<f64> = rb
                    .candidates
                    .iter()
                    .map(|c| {
                        members
                            .iter()
                            .map(|&m| c.distances.get(m) / scales.get(m))
                            .sum::<f64>()
                            / members.len() as f64
                    })
                    .collect();
                means.sort_by(f64::total_cmp);
                let want = (means[1] - means[0]) / means[1];
                assert!(
                    (k - want.clamp(0.0, 1.0)).abs() < 1e-12,
                    "κ_O {k} vs {want}"
                );
                let (fix, _) = brute.locate(&q).unwrap();
                assert_eq!(fix.orientation_reliability, Some(k));
                oriented += 1;
            }
            let mut fresh = rp.clone();
            for c in &mut fresh.candidates {
                c.distances = terranav::method::PerMember::from_fn(|_| f64::NAN);
            }
            let kept = matches!(kept, Consistency::Agree { .. });
            assert_eq!(kept, pruned.members_agree(&q, &fresh));
            if kept {
                agree += 1;
            } else {
                disagree += 1;
            }
        }
    }
    // Both outcomes occur, so the comparison decides something.
    assert!(
        agree >= 3 && disagree >= 1,
        "{agree} agree, {disagree} disagree"
    );
    assert!(oriented >= 3, "κ_O checked on {oriented} frames");
}
