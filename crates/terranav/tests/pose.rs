//! The pose search on a real orthophoto: a known heading and altitude error
//! of a frame is recovered (docs/design.md §10); bad σ values are refused.

mod common;

use common::atlanta;
use terranav::ViewGeometry;
use terranav::io::base::{BaseParams, ReferenceBase};
use terranav::io::footprint::Camera;
use terranav::io::map::Map;
use terranav::localization::{PoseUncertainty, Recognizer, SearchOptions};

/// The grid base of 116 px frames at 50 m, as the bundled scenario.
fn base(map: &Map) -> ReferenceBase {
    common::grid_base(map, &BaseParams::new(60.0, (116, 116), 50.0).unwrap())
}

#[test]
fn a_known_heading_and_altitude_error_of_a_real_frame_is_recovered_to_1_degree_and_1_percent() {
    let map = atlanta();
    let base = base(&map);
    let p = base.params.clone();
    let camera = Camera::new(p.hfov_deg, p.frame_width_px, p.frame_height_px).unwrap();
    let rec = Recognizer::new(base.clone(), SearchOptions::default()).unwrap();
    // (checkpoint, heading, heading error of the report, true altitude
    // factor): the report says heading + error and the nominal altitude.
    let cases = [
        (4, 30.0, 7.0, 1.0),
        (0, 200.0, -11.0, 1.06),
        (8, 95.0, 3.0, 0.93),
        (2, 310.0, -13.5, 1.1),
        (6, 0.0, 0.0, 1.0),
    ];
    for (i, heading, err, factor) in cases {
        let c = base.checkpoints[i].checkpoint;
        let frame = map
            .camera_view(
                &camera,
                c.x_m + 4.0,
                c.y_m - 3.0,
                p.altitude_m * factor,
                heading,
            )
            .unwrap();
        let view = ViewGeometry::level(heading + err, p.altitude_m, p.hfov_deg);
        let q = rec.query(&frame, &view).unwrap();
        let (fix, _) = rec.locate(&q).unwrap();
        assert_eq!(fix.index, i, "case {heading}° {err:+}° ×{factor}");
        assert!(
            (fix.heading_correction_deg - (-err)).abs() <= 1.0,
            "heading correction {} for an error of {err:+}°",
            fix.heading_correction_deg
        );
        assert!(
            (fix.scale_correction - factor).abs() <= 0.01,
            "scale correction {} for a factor {factor}",
            fix.scale_correction
        );
        assert!(fix.heading_sigma_deg.is_some() && fix.scale_sigma.is_some());
        let err_m = (fix.x_m - (c.x_m + 4.0)).hypot(fix.y_m - (c.y_m - 3.0));
        assert!(err_m < 0.5, "fix {err_m} m off");
    }
}

#[test]
fn without_the_pose_search_a_large_heading_error_is_not_corrected() {
    // The same frame with σ = 0: no correction is reported, and the fix is
    // worse than with the search (the test above can fail).
    let map = atlanta();
    let base = base(&map);
    let p = base.params.clone();
    let camera = Camera::new(p.hfov_deg, p.frame_width_px, p.frame_height_px).unwrap();
    let c = base.checkpoints[4].checkpoint;
    let frame = map
        .camera_view(&camera, c.x_m + 4.0, c.y_m - 3.0, p.altitude_m, 30.0)
        .unwrap();
    let view = ViewGeometry::level(42.0, p.altitude_m, p.hfov_deg);
    let fixed = |pose: PoseUncertainty| {
        let rec = Recognizer::new(
            base.clone(),
            SearchOptions {
                pose,
                ..SearchOptions::default()
            },
        )
        .unwrap();
        rec.locate(&rec.query(&frame, &view).unwrap()).unwrap().0
    };
    let plain = fixed(PoseUncertainty::NONE);
    let searched = fixed(PoseUncertainty::default());
    assert_eq!(plain.heading_correction_deg, 0.0);
    assert_eq!(plain.heading_sigma_deg, None);
    assert!((searched.heading_correction_deg + 12.0).abs() <= 1.0);
    assert!(searched.reliability > plain.reliability);
}

#[test]
fn bad_sigma_values_are_refused_naming_the_field() {
    for (pose, field) in [
        (
            PoseUncertainty {
                heading_sigma_deg: -1.0,
                altitude_sigma: 0.05,
            },
            "heading_sigma_deg",
        ),
        (
            PoseUncertainty {
                heading_sigma_deg: f64::NAN,
                altitude_sigma: 0.05,
            },
            "heading_sigma_deg",
        ),
        (
            PoseUncertainty {
                heading_sigma_deg: 46.0,
                altitude_sigma: 0.05,
            },
            "heading_sigma_deg",
        ),
        (
            PoseUncertainty {
                heading_sigma_deg: 5.0,
                altitude_sigma: -0.1,
            },
            "altitude_sigma",
        ),
        (
            PoseUncertainty {
                heading_sigma_deg: 5.0,
                altitude_sigma: f64::INFINITY,
            },
            "altitude_sigma",
        ),
    ] {
        let err = pose.validate().unwrap_err().to_string();
        assert!(err.contains(field), "{err}");
    }
}
