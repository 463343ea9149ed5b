//! Adequacy of recognition methods: criteria C1–C5, integral score Φ_k,
//! selection M* and weights w_k (paper §3.4–3.5, eq. 3–6).
