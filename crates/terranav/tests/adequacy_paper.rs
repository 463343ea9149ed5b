//! The paper's own arithmetic (Aliyev 2026, §4, Tables 1–5) reproduced from
//! its published numbers.

use terranav::adequacy::paper;

#[test]
fn table_3_follows_from_tables_1_and_2_to_every_printed_digit() {
    let t3 = paper::table_3();
    assert_eq!(t3.len(), 2);
    let mut worst: f64 = 0.0;
    for (name, cells) in &t3 {
        for (i, c) in cells.iter().enumerate() {
            let r = c.residual().abs();
            worst = worst.max(r);
            // The printed value must lie within 1e-4 of the computed one, or
            // at most within what the rounding of Tables 1–2's own printed
            // digits allows (FT's u_3 = 0.6673/0.5852 = 1.14029 is printed
            // 1.1404: a residual of 1.07e-4 against a rounding bound of
            // 1.8e-4).
            let tol = 1e-4_f64.max(c.input_rounding);
            assert!(
                r <= tol,
                "{name} u_{}: computed {} printed {} (residual {r:.2e}, bound {tol:.2e})",
                i + 1,
                c.computed,
                c.printed
            );
        }
    }
    // Five of the eight cells within 1e-4 outright, none beyond 1.3e-4.
    let within = t3
        .iter()
        .flat_map(|(_, c)| c.iter())
        .filter(|c| c.residual().abs() <= 1e-4)
        .count();
    assert!(within >= 5, "{within}");
    assert!(worst < 1.3e-4, "{worst}");
}

#[test]
fn table_4_follows_from_table_3_to_every_printed_digit() {
    for (i, row) in paper::table_4().iter().enumerate() {
        for (m, c) in row.iter().enumerate() {
            assert!(
                c.residual().abs() <= 1e-5,
                "C{} column {m}: computed {} printed {}",
                i + 1,
                c.computed,
                c.printed
            );
        }
        assert!((row[0].computed + row[1].computed - 1.0).abs() < 1e-12);
    }
}

#[test]
fn table_5_convolution_row_is_the_wt_ft_mix_with_the_explicit_weight() {
    for (l, c) in paper::table_5_convolution().iter().enumerate() {
        assert!(
            c.residual().abs() <= 0.01,
            "L{}: computed {} printed {}",
            l + 1,
            c.computed,
            c.printed
        );
    }
    let fitted = paper::fitted_convolution_weight();
    assert!(
        (fitted - paper::CONVOLUTION_WT_WEIGHT).abs() < 1e-3,
        "{fitted}"
    );
    // None of Table 4's WT weights, nor their mean, is that constant.
    let wt: Vec<f64> = paper::TABLE_4.iter().map(|r| r[0]).collect();
    let mean = wt.iter().sum::<f64>() / 4.0;
    for w in wt.iter().chain([&mean]) {
        assert!((w - paper::CONVOLUTION_WT_WEIGHT).abs() > 0.05, "{w}");
    }
}

#[test]
fn read_lower_is_better_tables_1_and_2_favour_ft() {
    let r = paper::project_reading();
    // Index 0 is WT, 1 is FT.
    assert!(r.phi_d1[1] < r.phi_d1[0], "{:?}", r.phi_d1);
    assert!(r.phi_d2[1] < r.phi_d2[0], "{:?}", r.phi_d2);
    assert!(r.phi_all[1] < r.phi_all[0], "{:?}", r.phi_all);
    assert!(r.weights[1] > r.weights[0]);
    assert!((r.weights[0] + r.weights[1] - 1.0).abs() < 1e-12);
}
