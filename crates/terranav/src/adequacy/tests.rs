//! Unit tests of the parent module.

use super::*;

fn meas(method: Method, seqs: &[(&[f64], &[f64])], c5: Option<f64>) -> Measurements {
    let member = Member::from(method);
    Measurements {
        member,
        sequences: seqs
            .iter()
            .enumerate()
            .map(|(i, (r, l))| {
                (
                    2.0 * (i + 1) as f64,
                    DistanceSequence::new(r.to_vec(), l.to_vec()).unwrap(),
                )
            })
            .collect(),
        discrimination: c5,
    }
}

#[test]
fn a_profile_selects_the_lowest_phi_and_gives_it_the_largest_weight() {
    let lin: &[f64] = &[1.0, 2.0, 3.0];
    let lin2: &[f64] = &[2.0, 4.0, 6.0];
    let bad: &[f64] = &[2.0, 2.1, 3.0];
    let bad_l: &[f64] = &[0.5, 2.9, 3.0];
    let m = vec![
        meas(Method::Wavelet, &[(bad, bad_l), (bad_l, bad)], Some(0.5)),
        meas(Method::Fourier, &[(lin, lin), (lin2, lin2)], Some(0.1)),
    ];
    let p = AdequacyProfile::from_measurements(
        m,
        FamilyKind::default(),
        Alpha::PAPER,
        CriterionNormalization::Sum,
        DEFAULT_EPSILON,
    )
    .unwrap();
    assert_eq!(p.selected, Method::Fourier.into());
    assert_eq!(
        p.ranking(),
        vec![Member::from(Method::Fourier), Method::Wavelet.into()]
    );
    let w: f64 = p.rows.iter().map(|r| r.weight).sum();
    assert!((w - 1.0).abs() < 1e-12);
    assert!(p.rows.iter().all(|r| r.weight > 0.0));
    assert!(p.row(Method::Fourier).unwrap().weight > p.row(Method::Wavelet).unwrap().weight);
    let sw = p
        .rows
        .iter()
        .map(|r| r.sensitivity_weights.unwrap()[0])
        .sum::<f64>();
    assert!((sw - 1.0).abs() < 1e-12);
    assert_eq!(p.row(Method::Fourier).unwrap().scale, 2.5);
    let json = serde_json::to_string(&p).unwrap();
    let back: AdequacyProfile = serde_json::from_str(&json).unwrap();
    assert_eq!(back.selected, p.selected);
    assert_eq!(back.rows.len(), 2);
}

#[test]
fn an_all_zero_family_names_the_method_and_step() {
    let zero = DistanceSequence {
        zero: 0.0,
        right: vec![0.0; 2],
        left: vec![0.0; 2],
    };
    let m = vec![Measurements {
        member: Method::Fourier.into(),
        sequences: vec![(4.0, zero)],
        discrimination: None,
    }];
    let err = AdequacyProfile::from_measurements(
        m,
        FamilyKind::default(),
        Alpha::new(&[0.5, 0.25, 0.25, 0.0]).unwrap(),
        CriterionNormalization::Sum,
        DEFAULT_EPSILON,
    )
    .unwrap_err();
    let text = err.to_string();
    assert!(text.contains("FT") && text.contains("step 4"), "{text}");
}

#[test]
fn configs_refuse_unordered_steps_zero_n_duplicates_and_bad_epsilon() {
    let ok = AdequacyConfig::default();
    assert!(ok.validate().is_ok());
    let bad = [
        AdequacyConfig {
            steps: vec![4.0, 2.0],
            ..ok.clone()
        },
        AdequacyConfig {
            steps: vec![2.0, 2.0],
            ..ok.clone()
        },
        AdequacyConfig { n: 0, ..ok.clone() },
        AdequacyConfig {
            methods: vec![Method::Fourier, Method::Fourier],
            ..ok.clone()
        },
        AdequacyConfig {
            epsilon: 0.0,
            ..ok.clone()
        },
    ];
    for c in bad {
        assert!(c.validate().is_err(), "{c:?}");
    }
    let e = AdequacyConfig {
        steps: vec![4.0, 2.0],
        ..ok
    }
    .validate()
    .unwrap_err();
    assert!(e.to_string().contains("increasing"), "{e}");
}
