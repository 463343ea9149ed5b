//! Adequacy on real aerial images (data/aerial): finite criteria, valid
//! weights, landscape-dependent results, and non-circular families.

use terranav::adequacy::{self, AdequacyConfig, Alpha, CriterionNormalization};
use terranav::family::{self, FamilyKind, ShiftAxis, ShiftMode, Windows};
use terranav::io::frame::read_gray;
use terranav::recognition::prepare_image;
use terranav::{Error, GrayImage, Method, MethodConfig, Methods, SignalConfig};

fn base(name: &str, side: usize) -> GrayImage {
    let path = format!("{}/../../data/aerial/{name}", env!("CARGO_MANIFEST_DIR"));
    let img = read_gray(std::path::Path::new(&path)).unwrap();
    let s = img.width().min(img.height());
    let sq = family::crop(&img, (img.width() - s) / 2, (img.height() - s) / 2, s, s).unwrap();
    family::resize_area(&sq, side, side).unwrap()
}

const LANDSCAPES: [&str; 4] = [
    "spacenet_atlanta_pan_0.5m.tif",
    "spacenet_vegas_pan_0.3m.tif",
    "spacenet_rotterdam_pan_0.5m.tif",
    "landsat7_sfbay_30m.tif",
];

#[test]
fn adequacy_of_real_landscapes_is_finite_and_weights_are_a_distribution() {
    let methods = Methods::new(&MethodConfig::default()).unwrap();
    let signal = SignalConfig::default();
    let mut weight_vectors = Vec::new();
    for name in LANDSCAPES {
        let p = adequacy::assess(
            &base(name, 96),
            &signal,
            &methods,
            &AdequacyConfig::default(),
        )
        .unwrap();
        assert_eq!(p.rows.len(), 6);
        for r in &p.rows {
            for c in r.criteria {
                let c = c.expect("every criterion measured");
                assert!(c.is_finite() && c >= 0.0, "{name} {}: {c}", r.member);
            }
            assert!(r.phi.is_finite() && r.weight > 0.0 && r.scale > 0.0);
            for s in &r.steps {
                assert!(s.criteria.c2 <= 1.0 && s.criteria.c3 <= 1.0 + 1e-12);
            }
        }
        let total: f64 = p.rows.iter().map(|r| r.weight).sum();
        assert!((total - 1.0).abs() < 1e-9);
        // M* has the largest weight (equal Φ, e.g. C5 = 0 for several
        // methods, give equal weights).
        let max_w = p.rows.iter().map(|r| r.weight).fold(0.0, f64::max);
        let w_sel = p.row(p.selected).unwrap().weight;
        assert!(w_sel >= max_w - 1e-12, "{name}: {w_sel} < {max_w}");
        weight_vectors.push(p.rows.iter().map(|r| r.weight).collect::<Vec<_>>());
        let mut paper = p.clone();
        paper
            .rescore(Alpha::PAPER, CriterionNormalization::Max, 1e-9)
            .unwrap();
        assert!(paper.rows.iter().all(|r| r.phi.is_finite()));
    }
    // The landscapes differ: the weights are not the same everywhere.
    let spread = (0..6)
        .map(|k| {
            let v: Vec<f64> = weight_vectors.iter().map(|w| w[k]).collect();
            v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
        })
        .fold(0.0, f64::max);
    assert!(
        spread > 0.02,
        "weights identical across landscapes: {weight_vectors:?}"
    );
}

#[test]
fn shift_family_distances_grow_from_zero_on_a_real_image() {
    let methods = Methods::new(&MethodConfig::default()).unwrap();
    let signal = SignalConfig::default();
    let b = base("spacenet_rotterdam_pan_0.5m.tif", 96);
    let win = Windows::for_base(&b, 5, 4).unwrap();
    let fam = family::build(&b, &win, FamilyKind::default(), 4.0, 5).unwrap();
    let all: Vec<terranav::method::Member> = Method::ALL.iter().map(|&m| m.into()).collect();
    let f0 = prepare_image(&fam.base, &signal, &methods, &all).unwrap();
    let f1 = prepare_image(&fam.right[0], &signal, &methods, &all).unwrap();
    let f5 = prepare_image(&fam.right[4], &signal, &methods, &all).unwrap();
    for (k, m) in all.iter().enumerate() {
        let d = methods.get(m.method);
        assert_eq!(d.distance(&f0[k], &f0[k]), 0.0, "{m}");
        let (near, far) = (d.distance(&f0[k], &f1[k]), d.distance(&f0[k], &f5[k]));
        assert!(
            near > 0.0,
            "{m}: a non-circular shift must change the signal"
        );
        // The derivative-based methods decorrelate within a few pixels and
        // then fluctuate; the others grow with the shift.
        if matches!(
            m.method,
            Method::Amplitude | Method::Dtw | Method::Fourier | Method::Wavelet
        ) {
            assert!(
                far > near,
                "{m}: 20 px ({far}) should be farther than 4 px ({near})"
            );
        }
    }
}

#[test]
fn circular_and_oversized_families_are_refused_on_real_images() {
    let methods = Methods::new(&MethodConfig::default()).unwrap();
    let signal = SignalConfig::default();
    let b = base("opencv_aero1.jpg", 64);
    let circular = AdequacyConfig {
        kind: FamilyKind::Shift {
            axis: ShiftAxis::Xy,
            mode: ShiftMode::Circular,
        },
        ..AdequacyConfig::default()
    };
    assert!(matches!(
        adequacy::assess(&b, &signal, &methods, &circular),
        Err(Error::CircularShiftFamily)
    ));
    let big = AdequacyConfig {
        steps: vec![4.0, 8.0],
        ..AdequacyConfig::default()
    };
    let err = adequacy::assess(&b, &signal, &methods, &big).unwrap_err();
    assert!(err.to_string().contains("margin"), "{err}");
}

#[test]
fn other_transformation_families_assess_without_error() {
    let methods = Methods::new(&MethodConfig::default()).unwrap();
    let signal = SignalConfig::default();
    let b = base("spacenet_vegas_pan_0.3m.tif", 96);
    for (kind, steps) in [
        (FamilyKind::Rotation, vec![1.0, 2.0]),
        (FamilyKind::Scale, vec![0.01, 0.02]),
        (FamilyKind::Brightness, vec![0.05, 0.1]),
        (FamilyKind::Noise { seed: 3 }, vec![0.01, 0.02]),
        (FamilyKind::Elastic { seed: 3 }, vec![0.5, 1.0]),
    ] {
        let cfg = AdequacyConfig {
            kind,
            steps,
            n: 3,
            alpha: Alpha::PAPER,
            ..AdequacyConfig::default()
        };
        let p = adequacy::assess(&b, &signal, &methods, &cfg)
            .unwrap_or_else(|e| panic!("{kind:?}: {e}"));
        assert!(p.rows.iter().all(|r| r.phi.is_finite()), "{kind:?}");
    }
}

/// The Rotterdam multispectral square in band `band` (1-based: blue, green,
/// red, near-infrared as stored).
fn rotterdam_ms(band: usize) -> terranav::io::map::Map {
    let path = format!(
        "{}/../../data/aerial/spacenet_rotterdam_ms4_1m.tif",
        env!("CARGO_MANIFEST_DIR")
    );
    let options = terranav::io::geotiff::RasterOptions {
        band: Some(terranav::io::tiff::Band::Index(band)),
        ..Default::default()
    };
    terranav::io::map::Map::open_with(std::path::Path::new(&path), None, &options).unwrap()
}

fn corr(a: &GrayImage, b: &GrayImage) -> f64 {
    let z = |g: &GrayImage| {
        let v: Vec<f64> = g.pixels().iter().map(|&x| f64::from(x)).collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let s = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
        v.into_iter().map(move |x| (x - m) / s)
    };
    z(a).zip(z(b)).map(|(x, y)| x * y).sum::<f64>() / a.pixels().len() as f64
}

#[test]
fn a_band_swap_member_is_the_other_bands_centre_window_of_the_same_ground() {
    // Red (3) as the reference, green (2) as the swap: the same 80 m of
    // Rotterdam, cut from one multispectral file in two bands.
    let (red, green) = (rotterdam_ms(3), rotterdam_ms(2));
    let cut = |m: &terranav::io::map::Map, x: f64| m.cut_north_up((x, 0.0), (80.0, 80.0), (80, 80));
    let base = cut(&red, 0.0).unwrap();
    let swap = cut(&green, 0.0).unwrap();
    let config = AdequacyConfig::default();
    let windows = Windows::for_base(&base, config.n, 4).unwrap();
    let plain = adequacy::discrimination_queries(&base, &[], &windows, &[2, 4], 1).unwrap();
    let with =
        adequacy::discrimination_queries(&base, std::slice::from_ref(&swap), &windows, &[2, 4], 1)
            .unwrap();
    let k = family::Perturbation::standard_set(1).len();
    assert_eq!(with.len(), plain.len() + 1);
    assert_eq!(with[..k], plain[..k]);
    assert_eq!(with[k + 1..], plain[k..]);
    let member = &with[k];
    assert_eq!(member, &windows.centre(&swap).unwrap());
    // Another band of the same ground: related to the reference's centre
    // window, not a copy of it, and related less where the ground differs.
    let centre = windows.centre(&base).unwrap();
    let same = corr(member, &centre);
    let elsewhere = corr(
        &windows.centre(&cut(&green, 30.0).unwrap()).unwrap(),
        &centre,
    );
    assert!(
        same < 0.999 && same > elsewhere + 0.1,
        "same ground {same}, 30 m off {elsewhere}"
    );
    // It enters C5: the profile moves.
    let methods = Methods::new(&MethodConfig::default()).unwrap();
    let signal = SignalConfig::default();
    let p0 = adequacy::assess(&base, &signal, &methods, &config).unwrap();
    let p1 = adequacy::assess_with_appearance(&base, &[swap], &signal, &methods, &config).unwrap();
    assert_ne!(p0.rows, p1.rows);
    // An image of another size is refused.
    let small = cut(&green, 0.0)
        .map(|g| family::crop(&g, 0, 0, 40, 40).unwrap())
        .unwrap();
    let err = adequacy::assess_with_appearance(&base, &[small], &signal, &methods, &config);
    assert!(matches!(err, Err(Error::LengthMismatch { .. })), "{err:?}");
}
