//! The consistency check of the members (issue 11, docs/recognition.md "The
//! search"): a fix whose representations point at different checkpoints is
//! not accepted, whatever κ. A negative of a real frame (its grey levels
//! inverted: vegetation dark in the visible, bright in near-infrared) keeps
//! its edges, so the orientation members still find its checkpoint while
//! the brightness members do not.

mod common;

use common::atlanta;
use terranav::ViewGeometry;
use terranav::imagery::{GrayImage, Representation};
use terranav::io::base::{BaseParams, ReferenceBase};
use terranav::io::footprint::Camera;
use terranav::io::map::Map;
use terranav::localization::{Recognizer, SearchOptions};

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
        // With brightness too, the representations disagree: not accepted.
        let (fix_b, _) = rec_both
            .locate(&rec_both.query(&neg, &view).unwrap())
            .unwrap();
        assert!(!fix_b.accepted, "{fix_b:?}");
        if !fix_b.consistent {
            flagged += 1;
        }
    }
    // The check, not a low κ, rejected them.
    assert!(flagged >= 3, "{flagged} of 4 flagged inconsistent");
}
