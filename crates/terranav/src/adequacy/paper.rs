//! The paper's published numbers and the arithmetic that connects them.
//!
//! Source: Aliyev 2026, "Adaptive terrain-referenced vision system for
//! autonomous multicopter navigation" (CC BY), §4, Tables 1–5. Only WT and FT
//! were evaluated there. The values below are copied digit for digit from
//! the paper's tables; nothing here is measured.
//!
//! What follows from what (DESIGN.md §5, "paper-compatibility checks"):
//! - Table 3 from Tables 1–2 by u_i = C_i(d2)/C_i(d1), u_k = Σ u_i
//!   ([`super::Sensitivity::between`]);
//! - Table 4 from Table 3 by w_i(m) = u_i(m)/Σ_r u_i(r)
//!   ([`super::sensitivity_weights`]): eq. (6) with Φ = 1/u and ε = 0, so the
//!   *larger* u gets the larger weight;
//! - Table 5's "Convolution" row = w·WT + (1 − w)·FT of the raw distances
//!   with w = [`CONVOLUTION_WT_WEIGHT`], a constant that no published rule
//!   derives (none of the Table 4 weights, nor their mean, gives it).
//!
//! Read lower-is-better, as eq. (4) says of Φ, Tables 1–2 favour FT: it has
//! the smaller C1 and C2 at both steps (WT the smaller C3), and its Φ is the
//! lower at each step and overall, even with C4 = 1/u_k (which favours WT)
//! included. The paper's preference for WT comes only from the u-based
//! Table 4, where a larger u is a larger weight.

use super::criteria::{Sensitivity, ShiftCriteria, sensitivity_weights};

/// Table 1 (d1 = 2): C1, C2, C3 of WT and FT.
pub const TABLE_1: [(&str, ShiftCriteria); 2] = [
    (
        "WT",
        ShiftCriteria {
            c1: 1.2656,
            c2: 0.7357,
            c3: 0.3491,
        },
    ),
    (
        "FT",
        ShiftCriteria {
            c1: 0.7019,
            c2: 0.3120,
            c3: 0.5852,
        },
    ),
];

/// Table 2 (d2 = 4): C1, C2, C3 of WT and FT.
pub const TABLE_2: [(&str, ShiftCriteria); 2] = [
    (
        "WT",
        ShiftCriteria {
            c1: 2.0951,
            c2: 0.23165,
            c3: 0.5802,
        },
    ),
    (
        "FT",
        ShiftCriteria {
            c1: 1.1253,
            c2: 0.02714,
            c3: 0.6673,
        },
    ),
];

/// Table 3: u_1, u_2, u_3, u_k of WT and FT, as printed.
pub const TABLE_3: [(&str, [f64; 4]); 2] = [
    ("WT", [1.6554, 0.31487, 1.6621, 3.6324]),
    ("FT", [1.6032, 0.08697, 1.1404, 2.8306]),
];

/// Table 4: adaptive weights, rows C1..C4, columns (WT, FT), as printed.
pub const TABLE_4: [[f64; 2]; 4] = [
    [0.50801, 0.49199],
    [0.78358, 0.21642],
    [0.59308, 0.40692],
    [0.56203, 0.43797],
];

/// Table 5: recognition distances of three test images L1–L3, rows WT, FT,
/// Convolution, as printed.
pub const TABLE_5: [(&str, [f64; 3]); 3] = [
    ("WT", [26.286, 137.53, 214.24]),
    ("FT", [18.861, 45.234, 56.916]),
    ("Convolution", [24.236, 112.05, 170.81]),
];

/// The weight of WT in Table 5's "Convolution" row: Convolution =
/// w·WT + (1 − w)·FT. Fitted to the printed row (least squares over L1–L3);
/// no rule published in the paper derives it (Table 4's WT weights are
/// 0.508, 0.784, 0.593, 0.562). An explicit input, not a result.
pub const CONVOLUTION_WT_WEIGHT: f64 = 0.72393;

/// Half a unit in the last printed digit of a Table 1–2 value: the rounding
/// the inputs already carry.
fn half_ulp(v: f64) -> f64 {
    // The tables print 4 or 5 decimals; 0.23165 and 0.02714 have 5.
    let scaled = v * 1e4;
    if (scaled - scaled.round()).abs() < 1e-6 {
        0.5e-4
    } else {
        0.5e-5
    }
}

/// One reproduced cell: what the paper printed, what the rule gives, and the
/// uncertainty the rounding of the rule's inputs leaves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    /// The value printed in the paper.
    pub printed: f64,
    /// The value the rule computes from the paper's other table.
    pub computed: f64,
    /// Worst-case effect on `computed` of the inputs' own rounding (half a
    /// unit in their last printed digit), propagated to first order.
    pub input_rounding: f64,
}

impl Cell {
    /// computed − printed.
    pub fn residual(&self) -> f64 {
        self.computed - self.printed
    }
}

/// Table 3 recomputed from Tables 1–2: one row per method (WT, FT), cells
/// u_1, u_2, u_3, u_k (u_k as the sum of the computed u_i).
pub fn table_3() -> Vec<(&'static str, [Cell; 4])> {
    TABLE_1
        .iter()
        .zip(&TABLE_2)
        .zip(&TABLE_3)
        .map(|(((name, d1), (_, d2)), (_, printed))| {
            let s = Sensitivity::between(d1, d2);
            let a = d1.as_array();
            let b = d2.as_array();
            let mut bounds = [0.0; 4];
            for i in 0..3 {
                let u = b[i] / a[i];
                bounds[i] = u * (half_ulp(a[i]) / a[i] + half_ulp(b[i]) / b[i]);
            }
            bounds[3] = bounds[0] + bounds[1] + bounds[2];
            let computed = s.as_array();
            let cells = std::array::from_fn(|i| Cell {
                printed: printed[i],
                computed: computed[i],
                input_rounding: bounds[i],
            });
            (*name, cells)
        })
        .collect()
}

/// Table 4 recomputed from the printed Table 3: rows C1..C4, columns
/// (WT, FT). Input rounding is half a unit of Table 3's last digit.
pub fn table_4() -> [[Cell; 2]; 4] {
    let sens: Vec<Sensitivity> = TABLE_3
        .iter()
        .map(|(_, u)| Sensitivity {
            u1: u[0],
            u2: u[1],
            u3: u[2],
            uk: u[3],
        })
        .collect();
    // Two methods with positive coefficients: the sums are positive.
    let w = sensitivity_weights(&sens).unwrap_or_default();
    std::array::from_fn(|i| {
        std::array::from_fn(|m| {
            let (a, b) = (TABLE_3[0].1[i], TABLE_3[1].1[i]);
            let du = if i == 1 { 0.5e-5 } else { 0.5e-4 };
            // w = a/(a+b): |∂w/∂a| + |∂w/∂b| = (b + a)/(a+b)² = 1/(a+b).
            Cell {
                printed: TABLE_4[i][m],
                computed: w.get(m).map_or(f64::NAN, |row| row[i]),
                input_rounding: du / (a + b),
            }
        })
    })
}

/// Table 5's "Convolution" row recomputed as w·WT + (1 − w)·FT with
/// w = [`CONVOLUTION_WT_WEIGHT`]: cells L1, L2, L3.
pub fn table_5_convolution() -> [Cell; 3] {
    let w = CONVOLUTION_WT_WEIGHT;
    std::array::from_fn(|l| Cell {
        printed: TABLE_5[2].1[l],
        computed: w * TABLE_5[0].1[l] + (1.0 - w) * TABLE_5[1].1[l],
        input_rounding: w * 0.5e-3 + (1.0 - w) * 0.5e-3,
    })
}

/// The least-squares weight w of WT that best reproduces the printed
/// Convolution row from the WT and FT rows (≈ [`CONVOLUTION_WT_WEIGHT`]).
pub fn fitted_convolution_weight() -> f64 {
    // Conv − FT = w (WT − FT): w = Σ x y / Σ x².
    let (mut xy, mut xx) = (0.0, 0.0);
    for l in 0..3 {
        let x = TABLE_5[0].1[l] - TABLE_5[1].1[l];
        let y = TABLE_5[2].1[l] - TABLE_5[1].1[l];
        xy += x * y;
        xx += x * x;
    }
    xy / xx
}

/// What the project's own lower-is-better pipeline (eq. 3–6, sum
/// normalisation, α = (1/3, 1/3, 1/3) over C1–C3 at each step) makes of
/// Tables 1–2: Φ per method (WT, FT) at d1 and at d2, and with C4 = 1/u_k
/// added (the paper's α = 0.25 each).
#[derive(Clone, Debug, PartialEq)]
pub struct ProjectReading {
    /// Φ of (WT, FT) from Table 1 alone (C1–C3, α = 1/3 each).
    pub phi_d1: [f64; 2],
    /// Φ of (WT, FT) from Table 2 alone.
    pub phi_d2: [f64; 2],
    /// Φ of (WT, FT) with C1–C3 the mean of both steps and C4 = 1/u_k, the
    /// paper's α = (0.25, 0.25, 0.25, 0.25).
    pub phi_all: [f64; 2],
    /// w_k (eq. 6, ε = 1e-9) of (WT, FT) from `phi_all`.
    pub weights: [f64; 2],
}

/// The project pipeline on the paper's Tables 1–2 (see [`ProjectReading`]).
pub fn project_reading() -> ProjectReading {
    use super::score::{Alpha, CriterionNormalization, integral_scores, weights};
    let third = Alpha::new(&[1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0, 0.0]).unwrap_or(Alpha::PAPER);
    let rows = |t: &[(&str, ShiftCriteria); 2]| -> Vec<[Option<f64>; 5]> {
        t.iter()
            .map(|(_, c)| [Some(c.c1), Some(c.c2), Some(c.c3), None, None])
            .collect()
    };
    let two = |v: Vec<f64>| {
        [
            v.first().copied().unwrap_or(f64::NAN),
            v.get(1).copied().unwrap_or(f64::NAN),
        ]
    };
    let sum = CriterionNormalization::Sum;
    let phi_d1 = two(integral_scores(&rows(&TABLE_1), &third, sum).unwrap_or_default());
    let phi_d2 = two(integral_scores(&rows(&TABLE_2), &third, sum).unwrap_or_default());
    let all: Vec<[Option<f64>; 5]> = TABLE_1
        .iter()
        .zip(&TABLE_2)
        .map(|((_, a), (_, b))| {
            let s = Sensitivity::between(a, b);
            [
                Some((a.c1 + b.c1) / 2.0),
                Some((a.c2 + b.c2) / 2.0),
                Some((a.c3 + b.c3) / 2.0),
                Some(s.c4()),
                None,
            ]
        })
        .collect();
    let phi_all = two(integral_scores(&all, &Alpha::PAPER, sum).unwrap_or_default());
    let w = two(weights(&phi_all, 1e-9).unwrap_or_default());
    ProjectReading {
        phi_d1,
        phi_d2,
        phi_all,
        weights: w,
    }
}
