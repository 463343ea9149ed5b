//! `terranav paper`: the paper's arithmetic from its own published numbers.

use crate::out::outln;
use terranav::adequacy::paper;

/// Reproduce the paper's Tables 3, 4 and 5 (Convolution row) from its
/// Tables 1–2 and 5, check them against the printed values, and show what
/// the project's lower-is-better pipeline selects from the same numbers.
#[derive(clap::Args)]
pub struct Args {
    /// Exit with an error if any reproduced value misses its printed value
    /// by more than the tolerance (Table 3: 1e-4 or the inputs' rounding,
    /// Table 4: 1e-5, Table 5: 0.01).
    #[arg(long)]
    pub check: bool,
}

/// Runs `terranav paper`.
pub fn run(args: Args) -> anyhow::Result<()> {
    outln!("Aliyev 2026, §4: Tables 1–2 (C1, C2, C3 of WT and FT at d1 = 2 and d2 = 4)")?;
    outln!(
        "{:<6}{:>10}{:>10}{:>10}   {:>10}{:>10}{:>10}",
        "",
        "C1(d1)",
        "C2(d1)",
        "C3(d1)",
        "C1(d2)",
        "C2(d2)",
        "C3(d2)"
    )?;
    for ((name, a), (_, b)) in paper::TABLE_1.iter().zip(&paper::TABLE_2) {
        outln!(
            "{name:<6}{:>10}{:>10}{:>10}   {:>10}{:>10}{:>10}",
            a.c1,
            a.c2,
            a.c3,
            b.c1,
            b.c2,
            b.c3
        )?;
    }
    let mut failures = 0;

    outln!("\nTable 3 = C_i(d2)/C_i(d1), u_k = Σ u_i: computed | printed | residual")?;
    for (name, cells) in paper::table_3() {
        for (label, c) in ["u_1", "u_2", "u_3", "u_k"].iter().zip(cells) {
            let tol = 1e-4_f64.max(c.input_rounding);
            let ok = c.residual().abs() <= tol;
            failures += usize::from(!ok);
            outln!(
                "{name:<4}{label:<5}{:>10.5}{:>10}{:>+11.2e}  {}",
                c.computed,
                c.printed,
                c.residual(),
                if c.residual().abs() <= 1e-4 {
                    "ok (±1e-4)".to_string()
                } else if ok {
                    format!("ok within the inputs' rounding (±{:.1e})", c.input_rounding)
                } else {
                    "MISMATCH".to_string()
                }
            )?;
        }
    }

    outln!(
        "\nTable 4 = u_i(m)/Σ_r u_i(r) from the printed Table 3 (C4 row with u_k): computed | printed | residual"
    )?;
    for (i, row) in paper::table_4().iter().enumerate() {
        for (name, c) in ["WT", "FT"].iter().zip(row) {
            let ok = c.residual().abs() <= 1e-5;
            failures += usize::from(!ok);
            outln!(
                "C{} {name:<4}{:>10.5}{:>10}{:>+11.2e}  {}",
                i + 1,
                c.computed,
                c.printed,
                c.residual(),
                if ok { "ok (±1e-5)" } else { "MISMATCH" }
            )?;
        }
    }

    outln!(
        "\nTable 5, Convolution = w·WT + (1 − w)·FT with w = {} (an explicit constant: no published rule derives it; least squares on the printed rows gives {:.5})",
        paper::CONVOLUTION_WT_WEIGHT,
        paper::fitted_convolution_weight()
    )?;
    for (l, c) in paper::table_5_convolution().iter().enumerate() {
        let ok = c.residual().abs() <= 0.01;
        failures += usize::from(!ok);
        outln!(
            "L{}  {:>10.3}{:>10}{:>+11.2e}  {}",
            l + 1,
            c.computed,
            c.printed,
            c.residual(),
            if ok { "ok (±0.01)" } else { "MISMATCH" }
        )?;
    }

    let r = paper::project_reading();
    outln!(
        "\nThe project's pipeline (eq. 3–6, lower is better, criteria normalised by sum) on Tables 1–2:"
    )?;
    outln!("{:<44}{:>10}{:>10}", "", "WT", "FT")?;
    outln!(
        "{:<44}{:>10.5}{:>10.5}",
        "Φ from Table 1, α = 1/3 on C1–C3",
        r.phi_d1[0],
        r.phi_d1[1]
    )?;
    outln!(
        "{:<44}{:>10.5}{:>10.5}",
        "Φ from Table 2, α = 1/3 on C1–C3",
        r.phi_d2[0],
        r.phi_d2[1]
    )?;
    outln!(
        "{:<44}{:>10.5}{:>10.5}",
        "Φ, mean C1–C3 + C4 = 1/u_k, α = 0.25 each",
        r.phi_all[0],
        r.phi_all[1]
    )?;
    outln!(
        "{:<44}{:>10.5}{:>10.5}",
        "w_k (eq. 6)",
        r.weights[0],
        r.weights[1]
    )?;
    let selected = if r.phi_all[0] < r.phi_all[1] {
        "WT"
    } else {
        "FT"
    };
    outln!("selected M* = {selected}")?;
    outln!(
        "Why it differs from the paper's WT: read lower-is-better (as eq. 4 says of Φ), Tables 1–2 favour FT, whose C1 and C2 are smaller at both steps, whereas the paper's Table 4 gives the larger weight to the larger sensitivity coefficient u, which favours WT."
    )?;
    if args.check && failures > 0 {
        anyhow::bail!("{failures} reproduced values miss the paper's printed values");
    }
    Ok(())
}
