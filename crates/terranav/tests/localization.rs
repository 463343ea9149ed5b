//! Checkpoint localisation: pruned search equals brute force; fixes land on
//! the true position on a synthetic map.

mod common;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use terranav::ViewGeometry;
use terranav::imagery::{PoseHypothesis, Representation};
use terranav::io::footprint::Camera;
use terranav::localization::{Candidate, Recognizer, SearchOptions};
use terranav::method::{Member, Method};

/// One candidate's answer: checkpoint index and sequence number, D_A
/// (bits), offset and pose.
type Answer = (usize, usize, u64, (i32, i32), PoseHypothesis);

/// What a top-k answers, in order.
fn answer(c: &[Candidate]) -> Vec<Answer> {
    c.iter()
        .map(|c| (c.index, c.seq, c.d_a.to_bits(), c.offset_px, c.pose))
        .collect()
}

/// Brute force and the pruned search with `options` otherwise.
fn brute_and_pruned(
    base: &terranav::io::base::ReferenceBase,
    options: &SearchOptions,
) -> (Recognizer, Recognizer) {
    let brute = SearchOptions {
        pruning: false,
        ..options.clone()
    };
    (
        Recognizer::new(base.clone(), brute).unwrap(),
        Recognizer::new(base.clone(), options.clone()).unwrap(),
    )
}

/// Six seeded queries of `rec`: frames at random checkpoints of `base`,
/// shifted by `shift` metres, at random headings (reported exactly).
fn seeded_queries(
    map: &terranav::io::map::Map,
    base: &terranav::io::base::ReferenceBase,
    rec: &Recognizer,
    seed: u64,
    shift: (f64, f64),
) -> Vec<terranav::localization::Query> {
    let p = &base.params;
    let camera = Camera::new(p.hfov_deg, p.frame_width_px, p.frame_height_px).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..6)
        .map(|_| {
            let c = &base.checkpoints[rng.random_range(0..base.checkpoints.len())].checkpoint;
            let heading = rng.random_range(0.0..360.0);
            let frame = map
                .camera_view(
                    &camera,
                    c.x_m + shift.0,
                    c.y_m + shift.1,
                    p.altitude_m,
                    heading,
                )
                .unwrap();
            let view = ViewGeometry::level(heading, p.altitude_m, p.hfov_deg);
            rec.query(&frame, &view).unwrap()
        })
        .collect()
}

#[test]
fn pruned_search_returns_the_brute_force_top_k_on_seeded_random_bases() {
    // Within the same search (the same shortlist of stage 1, or none), the
    // pruned top-k equals brute force, for the default shortlist (smaller
    // than the base), a short one, and the one-stage search.
    let mut total_pruned = 0;
    for seed in 0..3u64 {
        let (map, base) = common::small_base(10 + seed);
        assert!(base.checkpoints.len() > 16, "{}", base.checkpoints.len());
        let p = base.params.clone();
        let camera = Camera::new(p.hfov_deg, p.frame_width_px, p.frame_height_px).unwrap();
        for shortlist in [SearchOptions::default().shortlist, 5, 0] {
            let options = SearchOptions {
                shortlist,
                ..SearchOptions::default()
            };
            let (brute, pruned) = brute_and_pruned(&base, &options);
            let parallel = Recognizer::new(
                base.clone(),
                SearchOptions {
                    parallel: true,
                    ..options
                },
            )
            .unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            for _ in 0..6 {
                let c = &base.checkpoints[rng.random_range(0..base.checkpoints.len())].checkpoint;
                let (x, y) = (
                    c.x_m + rng.random_range(-5.0..5.0),
                    c.y_m + rng.random_range(-5.0..5.0),
                );
                let heading = rng.random_range(0.0..360.0);
                let frame = map
                    .camera_view(&camera, x, y, p.altitude_m, heading)
                    .unwrap();
                let view = ViewGeometry::level(heading, p.altitude_m, p.hfov_deg);
                let q = brute.query(&frame, &view).unwrap();
                let a = brute.recognize(&q);
                let b = pruned.recognize(&q);
                // Every member has weight: the same answer and the same
                // distances, bit for bit (NaN for the base's non-members).
                let bits = |c: &[Candidate]| {
                    c.iter()
                        .map(|c| {
                            let d: Vec<u64> =
                                Member::select(&Method::ALL, &Method::ALL, &Representation::ALL)
                                    .iter()
                                    .map(|&m| c.distances.get(m).to_bits())
                                    .collect();
                            (answer(std::slice::from_ref(c)), d)
                        })
                        .collect::<Vec<_>>()
                };
                assert_eq!(
                    bits(&a.candidates),
                    bits(&b.candidates),
                    "shortlist {shortlist}"
                );
                assert_eq!(a.reliability, b.reliability);
                assert_eq!(
                    bits(&parallel.recognize(&q).candidates),
                    bits(&b.candidates)
                );
                let expected = if shortlist == 0 {
                    base.checkpoints.len()
                } else {
                    shortlist.min(base.checkpoints.len())
                };
                assert_eq!(b.stats.shortlisted, expected);
                assert_eq!(b.stats.checkpoints, base.checkpoints.len());
                // The brute-force table agrees: its D_A ranking over the
                // shortlisted rows is the top-k, the other rows are ∞.
                let table = brute.table(&q);
                assert_eq!(table.len(), base.checkpoints.len());
                let finite = table
                    .iter()
                    .filter(|r| r.distances.brightness.am.is_finite())
                    .count();
                assert_eq!(finite, expected);
                let mut ranked: Vec<(f64, usize)> = table
                    .iter()
                    .filter(|r| r.distances.brightness.am.is_finite())
                    .map(|r| (brute.integral_metric(r.index, &r.distances), r.index))
                    .collect();
                ranked.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
                let top: Vec<usize> = b.candidates.iter().map(|c| c.index).collect();
                let want: Vec<usize> = ranked.iter().take(top.len()).map(|r| r.1).collect();
                assert_eq!(top, want);
                total_pruned += b.stats.pruned + b.stats.abandoned;
            }
        }
    }
    assert!(total_pruned > 0, "pruning never pruned anything");
}

#[test]
fn where_one_member_carries_the_weight_only_the_top_k_get_the_others() {
    // The adequacy profile often gives one or two members nearly all the
    // weight (eq. 6; ~1e-8 for the rest). The first pass compares the
    // leading member everywhere, the second completes the checkpoints by
    // increasing bound: the answer stays brute force's, bit for bit, and
    // DTW runs at about the top-k only.
    let (map, base) = common::small_base(12);
    let members = base.params.members();
    let lead = Member::from(Method::Amplitude);
    assert!(members.contains(&lead) && members.len() > 2);
    let mut weights = terranav::method::PerMember::from_fn(|_| 1e-8);
    *weights.get_mut(lead) = 1.0;
    let options = SearchOptions {
        weights: Some(weights),
        ..SearchOptions::default()
    };
    let (brute, pruned) = brute_and_pruned(&base, &options);
    for q in seeded_queries(&map, &base, &brute, 12, (3.0, -2.0)) {
        let (a, b) = (brute.recognize(&q), pruned.recognize(&q));
        assert_eq!(answer(&a.candidates), answer(&b.candidates));
        for (x, y) in a.candidates.iter().zip(&b.candidates) {
            for &m in &members {
                assert_eq!(x.distances.get(m).to_bits(), y.distances.get(m).to_bits());
            }
        }
        assert_eq!(a.reliability.to_bits(), b.reliability.to_bits());
        // DTW and DDTW over at most nine windows at the top-k (and one
        // near-tie), every other shortlisted checkpoint stopped by its bound.
        let k = options.top_k;
        assert!(b.stats.shortlisted > k + 1, "{:?}", b.stats);
        assert!(b.stats.dtw_evaluations <= 2 * 9 * (k + 1), "{:?}", b.stats);
        assert!(
            b.stats.pruned + k + 1 >= b.stats.shortlisted,
            "{:?}",
            b.stats
        );
    }
}

#[test]
fn the_two_stage_search_finds_what_the_one_stage_search_finds() {
    // Accuracy of the shortlist on the synthetic map: frames near
    // checkpoints, perturbed in heading; the default shortlist recognises
    // the same checkpoint as the full one-stage search.
    let (map, base) = common::small_base(31);
    let p = base.params.clone();
    let camera = Camera::new(p.hfov_deg, p.frame_width_px, p.frame_height_px).unwrap();
    let two = Recognizer::new(base.clone(), SearchOptions::default()).unwrap();
    let one = Recognizer::new(
        base.clone(),
        SearchOptions {
            shortlist: 0,
            ..SearchOptions::default()
        },
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (mut same, mut right, mut right_one) = (0, 0, 0);
    let trials = 12;
    for _ in 0..trials {
        let i = rng.random_range(0..base.checkpoints.len());
        let c = base.checkpoints[i].checkpoint;
        let (x, y) = (
            c.x_m + rng.random_range(-4.0..4.0),
            c.y_m + rng.random_range(-4.0..4.0),
        );
        let heading = rng.random_range(0.0..360.0);
        let frame = map
            .camera_view(
                &camera,
                x,
                y,
                p.altitude_m,
                heading + rng.random_range(-3.0..3.0),
            )
            .unwrap();
        let q = two
            .query(
                &frame,
                &ViewGeometry::level(heading, p.altitude_m, p.hfov_deg),
            )
            .unwrap();
        let a = two.recognize(&q).candidates[0].index;
        let b = one.recognize(&q).candidates[0].index;
        same += usize::from(a == b);
        right += usize::from(a == i);
        right_one += usize::from(b == i);
    }
    assert!(same >= trials - 1, "{same} of {trials} agree");
    assert!(
        right >= right_one,
        "two-stage {right}, one-stage {right_one} right"
    );
    assert!(right >= trials / 2, "{right} of {trials} right");
}

#[test]
fn a_shifted_rotated_frame_is_fixed_within_a_metre_of_its_true_position() {
    let (map, base) = common::small_base(21);
    let p = base.params.clone();
    let camera = Camera::new(p.hfov_deg, p.frame_width_px, p.frame_height_px).unwrap();
    let rec = Recognizer::new(base.clone(), SearchOptions::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut errors = Vec::new();
    for _ in 0..10 {
        let i = rng.random_range(0..base.checkpoints.len());
        let c = base.checkpoints[i].checkpoint;
        let (x, y) = (
            c.x_m + rng.random_range(-5.0..5.0),
            c.y_m + rng.random_range(-5.0..5.0),
        );
        let heading = rng.random_range(0.0..360.0);
        let frame = map
            .camera_view(&camera, x, y, p.altitude_m, heading)
            .unwrap();
        let q = rec
            .query(
                &frame,
                &ViewGeometry::level(heading, p.altitude_m, p.hfov_deg),
            )
            .unwrap();
        let (fix, _) = rec.locate(&q).unwrap();
        let err = (fix.x_m - x).hypot(fix.y_m - y);
        errors.push(err);
        assert!(err < 1.0, "fix {fix:?} vs true ({x}, {y}): {err} m");
    }
    let ncc = rec
        .locate_ncc(
            &rec.query(
                &map.camera_view(
                    &camera,
                    base.checkpoints[2].checkpoint.x_m + 2.0,
                    base.checkpoints[2].checkpoint.y_m,
                    p.altitude_m,
                    0.0,
                )
                .unwrap(),
                &ViewGeometry::level(0.0, p.altitude_m, p.hfov_deg),
            )
            .unwrap(),
        )
        .unwrap();
    assert_eq!(ncc.index, 2);
    assert!(
        (ncc.x_m - base.checkpoints[2].checkpoint.x_m - 2.0).abs() < 1.0,
        "{ncc:?}"
    );
}

#[test]
fn a_frame_of_another_size_is_resampled_and_noted() {
    let (map, base) = common::small_base(22);
    let p = base.params.clone();
    let camera = Camera::new(p.hfov_deg, 96, 96).unwrap();
    let rec = Recognizer::new(base.clone(), SearchOptions::default()).unwrap();
    let c = base.checkpoints[4].checkpoint;
    let frame = map
        .camera_view(&camera, c.x_m, c.y_m, p.altitude_m, 30.0)
        .unwrap();
    let q = rec
        .query(&frame, &ViewGeometry::level(30.0, p.altitude_m, p.hfov_deg))
        .unwrap();
    assert_eq!(q.resampled_from, Some((96, 96)));
    let (fix, _) = rec.locate(&q).unwrap();
    assert_eq!(fix.index, 4);
}

#[test]
fn the_localizer_gates_out_distant_checkpoints_in_flight_order() {
    use terranav::localization::{Direction, Localizer, LocalizerOptions};
    let (map, base) = common::small_base(23);
    let p = base.params.clone();
    let camera = Camera::new(p.hfov_deg, p.frame_width_px, p.frame_height_px).unwrap();
    let frame_at = |i: usize, dx: f64| {
        let c = base.checkpoints[i].checkpoint;
        let f = map
            .camera_view(&camera, c.x_m + dx, c.y_m, p.altitude_m, 10.0)
            .unwrap();
        (f, ViewGeometry::level(10.0, p.altitude_m, p.hfov_deg))
    };
    let rec = || Recognizer::new(base.clone(), SearchOptions::default()).unwrap();
    let mut loc = Localizer::new(rec(), LocalizerOptions::default());
    assert_eq!(loc.gate().len(), base.checkpoints.len());
    for i in 2..5 {
        let (f, v) = frame_at(i, 1.0);
        let q = loc.recognizer().query(&f, &v).unwrap();
        let (fix, _) = loc.step(&q).unwrap();
        assert_eq!(fix.index, i);
        assert!(fix.accepted);
    }
    let gate = loc.gate();
    assert!(
        gate.contains(&5) && !gate.contains(&1) && !gate.contains(&12),
        "{gate:?}"
    );
    // A frame over a far checkpoint: alone it is recognised, in flight it
    // is not chosen.
    let far = base.checkpoints.len() - 2;
    let (f, v) = frame_at(far, 0.0);
    let q = loc.recognizer().query(&f, &v).unwrap();
    assert_eq!(rec().locate(&q).unwrap().0.index, far);
    let (fix, _) = loc.step(&q).unwrap();
    assert_ne!(fix.index, far);
    // Return order T⁻¹ looks backwards.
    let mut back = Localizer::new(
        rec(),
        LocalizerOptions {
            direction: Direction::Return,
            ..LocalizerOptions::default()
        },
    );
    let (f, v) = frame_at(8, 0.0);
    let q = back.recognizer().query(&f, &v).unwrap();
    back.step(&q).unwrap();
    let gate = back.gate();
    assert!(gate.contains(&7) && !gate.contains(&10), "{gate:?}");
}

#[test]
fn pruned_search_with_zero_weight_members_returns_the_brute_force_top_k() {
    // Members of zero weight are never prepared by the pruned search (only
    // those that count in D_A are): the answer is still brute force's. The
    // weights of the Atlanta base (AM-O and FT-O half each, the rest 0).
    use terranav::imagery::Representation;
    use terranav::method::{Method, PerMember};
    let weights = PerMember::from_fn(|m| {
        let on = m.representation == Representation::Orientation
            && matches!(m.method, Method::Amplitude | Method::Fourier);
        if on { 0.5 } else { 0.0 }
    });
    let (map, base) = common::small_base(21);
    let options = SearchOptions {
        weights: Some(weights),
        ..SearchOptions::default()
    };
    let (brute, pruned) = brute_and_pruned(&base, &options);
    for q in seeded_queries(&map, &base, &brute, 21, (2.0, -3.0)) {
        let (a, b) = (brute.recognize(&q), pruned.recognize(&q));
        assert!(!a.candidates.is_empty());
        // The same answer; the pruned search leaves the zero-weight
        // members' distances NaN (it never compares them).
        assert_eq!(answer(&a.candidates), answer(&b.candidates));
        assert_eq!(a.reliability, b.reliability);
    }
}

#[test]
fn a_base_large_enough_for_stage_zero_finds_the_frame_under_pose_error_as_brute_force_does() {
    // More than STAGE0_MIN_CHECKPOINTS checkpoints (0.8 m apart on the
    // synthetic map): stage 0 ranks them on the f = 4 level over the pose
    // search's coarse rotations, and stage 1 compares each kept one under
    // the rotation stage 0 found best for it. Frames with heading errors up
    // to ±10° (the default σ covers ±15°) are fixed near their true place,
    // and the pruned search answers as brute force over the same shortlist.
    let map = common::synthetic_map(300, 21);
    let cps = common::checkpoints(&map, 0.8, 30.0);
    assert!(
        cps.len() > terranav::localization::STAGE0_MIN_CHECKPOINTS,
        "{}",
        cps.len()
    );
    let p = common::small_params();
    let base = terranav::io::base::ReferenceBase::build(&map, &cps, &p, |_, _| {}).unwrap();
    let (brute, pruned) = brute_and_pruned(&base, &SearchOptions::default());
    let camera = Camera::new(p.hfov_deg, p.frame_width_px, p.frame_height_px).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..4 {
        let c = base.checkpoints[rng.random_range(0..base.checkpoints.len())].checkpoint;
        let (x, y) = (
            c.x_m + rng.random_range(-2.0..2.0),
            c.y_m + rng.random_range(-2.0..2.0),
        );
        let heading = rng.random_range(0.0..360.0);
        let error = rng.random_range(-10.0..10.0);
        let frame = map
            .camera_view(&camera, x, y, p.altitude_m, heading)
            .unwrap();
        // The reported heading is off by `error`: true = reported + error.
        let view = ViewGeometry::level(heading - error, p.altitude_m, p.hfov_deg);
        let q = pruned.query(&frame, &view).unwrap();
        let (fix, r) = pruned.locate(&q).unwrap();
        assert_eq!(r.stats.checkpoints, base.checkpoints.len());
        assert_eq!(r.stats.shortlisted, SearchOptions::default().shortlist);
        assert_eq!(
            answer(&brute.recognize(&q).candidates),
            answer(&r.candidates)
        );
        let miss = (fix.x_m - x).hypot(fix.y_m - y);
        assert!(
            miss < 1.0,
            "fix {miss:.2} m from the truth (heading error {error:.1}°)"
        );
        assert!(
            (fix.heading_correction_deg - error).abs() < 2.0,
            "heading correction {:.2}° for an error of {error:.2}°",
            fix.heading_correction_deg
        );
    }
}

#[test]
fn ft_is_compared_at_the_guides_offset_only_the_other_methods_at_nine_windows() {
    // FT members are compared at the guide's offset itself, every other
    // member at the 3×3 windows around it (their minimum). The query: a
    // checkpoint's window at a known offset with noise, so the guide lands
    // there and the nine windows differ. Expected values from the public
    // pieces: the z-scored window, its linearisation, the method.
    use terranav::imagery::{GrayImage, window};
    use terranav::method::Methods;
    use terranav::signal::Signal;
    // A brightness-only base: the query is a brightness window.
    let map = common::synthetic_map(300, 31);
    let mut params = common::small_params();
    params.representations = vec![Representation::Brightness];
    let cps = common::checkpoints(&map, 12.0, 30.0);
    let base = terranav::io::base::ReferenceBase::build(&map, &cps, &params, |_, _| {}).unwrap();
    let rec = Recognizer::new(base.clone(), SearchOptions::default()).unwrap();
    let p = &base.params;
    let (n, r) = (p.window_px(), p.search_radius_px() as i32);
    let methods = Methods::new(&p.method_config).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let mut ft_below_centre = 0;
    for index in 0..base.checkpoints.len() {
        let image = &base.checkpoints[index].structural;
        let at = |(x, y): (i32, i32)| window(image, (x + r) as usize, (y + r) as usize, n);
        // Between two windows (a sub-pixel shift) with noise: the nine
        // windows' distances differ, and the best is not always the same.
        let truth = (2, -1);
        let (a, b) = (at(truth).unwrap(), at((truth.0 + 1, truth.1)).unwrap());
        let blend: Vec<f32> = a
            .pixels()
            .iter()
            .zip(b.pixels())
            .map(|(u, v)| 0.6 * u + 0.4 * v + rng.random_range(-0.2..0.2))
            .collect();
        // The query's structural image, z-scored as the base's windows are.
        let qz = window(&GrayImage::new(n, n, blend).unwrap(), 0, 0, n).unwrap();
        let q = rec.query_from_structural(qz.clone()).unwrap();
        let row = rec.checkpoint_distances(&q, index);
        let guide = row.offset_px;
        assert!((guide.0 - truth.0).abs() <= 1 && (guide.1 - truth.1).abs() <= 1);
        for method in [Method::Amplitude, Method::Derivative, Method::Fourier] {
            let m = methods.get(method);
            let op = *p.signal.linearization.get(method);
            let f = |img: &GrayImage| m.prepare(&Signal::linearize(img, op));
            let fq = f(&qz);
            let d = |off: (i32, i32)| m.distance(&fq, &f(&at(off).unwrap()));
            let nine = (-1..=1)
                .flat_map(|dy| (-1..=1).map(move |dx| (guide.0 + dx, guide.1 + dy)))
                .map(d)
                .fold(f64::INFINITY, f64::min);
            let got = *row.distances.get(method);
            let want = if method == Method::Fourier {
                d(guide)
            } else {
                nine
            };
            // To a relative 1e-6: the search z-scores its windows in f32
            // (imagery::Windows), the public `window` in f64; the query is
            // made so that the nine windows' distances differ.
            assert!(
                (got - want).abs() <= 1e-6 * want.max(1.0),
                "{method:?} at #{index}: {got} vs {want} (nine windows {nine})"
            );
            if method == Method::Fourier && nine < d(guide) {
                ft_below_centre += 1;
            }
        }
    }
    // The rule is visible: somewhere a neighbour's FT distance is smaller.
    assert!(ft_below_centre > 0);
}
