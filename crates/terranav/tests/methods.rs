//! One harness for all six methods (STYLE habit 9): properties every
//! distance D_k must have, run over `Method::ALL` on seeded random signals.

use proptest::prelude::*;
use terranav::{Method, MethodConfig, Methods, Signal};

fn methods() -> Methods {
    Methods::new(&MethodConfig::default()).unwrap()
}

fn signal_strategy() -> impl Strategy<Value = Vec<f64>> {
    (8usize..300).prop_flat_map(|n| prop::collection::vec(-3.0f64..3.0, n))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn distance_of_a_signal_to_itself_is_zero(values in signal_strategy()) {
        let ms = methods();
        let s = Signal::new(values).unwrap();
        for m in Method::ALL {
            let f = ms.get(m).prepare(&s);
            prop_assert_eq!(ms.get(m).distance(&f, &f), 0.0, "{}", m);
        }
    }

    #[test]
    fn distances_are_finite_non_negative_and_symmetric(a in signal_strategy(), b in signal_strategy()) {
        let ms = methods();
        let (a, b) = (Signal::new(a).unwrap(), Signal::new(b).unwrap());
        for m in Method::ALL {
            let (fa, fb) = (ms.get(m).prepare(&a), ms.get(m).prepare(&b));
            let (dab, dba) = (ms.get(m).distance(&fa, &fb), ms.get(m).distance(&fb, &fa));
            prop_assert!(dab.is_finite() && dab >= 0.0, "{} gave {}", m, dab);
            prop_assert!((dab - dba).abs() <= 1e-12 * dab.max(1.0), "{}: {} vs {}", m, dab, dba);
        }
    }

    #[test]
    fn fourier_is_unchanged_by_a_circular_shift(values in signal_strategy(), k in 0usize..1000) {
        let ms = methods();
        let n = values.len();
        let shifted: Vec<f64> = (0..n).map(|t| values[(t + k) % n]).collect();
        let d = ms.get(Method::Fourier).distance_signals(&Signal::new(values).unwrap(), &Signal::new(shifted).unwrap());
        prop_assert!(d < 1e-9, "FT distance after circular shift {}: {}", k, d);
    }

    #[test]
    fn a_constant_offset_of_a_signal_is_seen_by_amplitude_but_not_by_derivative(values in signal_strategy(), c in 0.5f64..2.0) {
        let ms = methods();
        let a = Signal::new(values.clone()).unwrap();
        let b = Signal::new(values.iter().map(|v| v + c).collect()).unwrap();
        prop_assert!((ms.get(Method::Amplitude).distance_signals(&a, &b) - c).abs() < 1e-9);
        prop_assert!(ms.get(Method::Derivative).distance_signals(&a, &b) < 1e-9);
        prop_assert!(ms.get(Method::Ddtw).distance_signals(&a, &b) < 1e-9);
    }
}

#[test]
fn different_signals_have_a_positive_distance_under_every_method() {
    let ms = methods();
    let a = Signal::new((0..64).map(|t| (t as f64 * 0.3).sin()).collect()).unwrap();
    let b = Signal::new(
        (0..64)
            .map(|t| (t as f64 * 0.3).sin() + if t == 20 { 2.0 } else { 0.0 })
            .collect(),
    )
    .unwrap();
    for m in Method::ALL {
        assert!(ms.get(m).distance_signals(&a, &b) > 0.0, "{m}");
    }
}
