//! DTW, dynamic time warping with a Sakoe–Chiba band (Sakoe & Chiba 1978,
//! "Dynamic programming algorithm optimization for spoken word recognition",
//! IEEE Trans. ASSP 26(1)), DESIGN.md §3; and the lower bounds LB_Kim and
//! LB_Keogh (Keogh & Ratanamahatana 2005) for the exact fast search of the
//! reference base (DESIGN.md §6).
//!
//! # Definition
//!
//! For `a` of length n and `b` of length m, with cell cost
//! `c(i, j) = (a_i − b_j)²`, the accumulated cost is
//!
//! ```text
//! D(i, j) = c(i, j) + min( D(i−1, j−1), D(i−1, j), D(i, j−1) ),   D(−1, −1) = 0,
//! ```
//!
//! where D is +∞ outside the band (and on the other boundary cells), and
//! `DTW(a, b) = sqrt(D(n−1, m−1))`. This is exactly dtaidistance's
//! `dtw.distance` with its default `inner_dist="squared euclidean"`, no
//! penalty, no psi relaxation.
//!
//! # The band
//!
//! With `L = max(n, m)` and the band **radius**
//! `r = clamp(ceil(band_fraction · L − 1e-9), 1, L)` (see [`Dtw::radius`];
//! the `1e-9` keeps `0.3 · 10` from rounding up to 4), cell `(i, j)` is in
//! the band iff
//!
//! ```text
//! | i · (m − 1) − j · (n − 1) |  ≤  r · max(n − 1, m − 1),
//! ```
//!
//! evaluated in exact integer arithmetic: the cells within r samples **of the
//! longer signal** of the straight line from `(0, 0)` to `(n − 1, m − 1)`
//! (the scaled diagonal). For equal lengths this is the classic
//! Sakoe–Chiba band `|i − j| ≤ r`. The rule is symmetric in (a, b), so
//! `DTW(a, b) = DTW(b, a)` exactly; since r ≥ 1 a warping path always exists
//! (each row's range overlaps the next one's); and `band_fraction = 1.0`
//! gives r = L, the whole matrix (unconstrained DTW). If either length is 1,
//! the band is the whole (one-row or one-column) matrix.
//!
//! dtaidistance's `window = w` allows `|i − j| ≤ w − 1` for equal lengths, so
//! our radius r is its `window = r + 1`. For unequal lengths dtaidistance
//! widens its band by `|n − m|` on one side of the unscaled diagonal instead;
//! the two bands then coincide only when both are the whole matrix.
//!
//! # Memory and early abandoning
//!
//! The kernel keeps one row of `m + 1` values, updated in place (within the
//! two rows of DESIGN.md §3; [`DtwScratch`], allocated once and reused
//! through the `*_with_scratch` twins), visits only the band's cells, and
//! sweeps two matrix rows at a time so that two dependency chains are in
//! flight. The arithmetic of every cell is exactly the textbook recurrence
//! (same additions, same minima), so results are bit-identical to the
//! full-matrix oracle of `tests/dtw_oracle.rs` and symmetric in (a, b) bit
//! for bit.
//!
//! [`Dtw::distance_with_cutoff`] abandons as soon as a whole row exceeds the
//! best-so-far (every warping path crosses every row, and costs are ≥ 0),
//! returning `f64::INFINITY`.
//!
//! # Lower bounds
//!
//! [`lb_kim`] (O(1), any band and lengths) and [`lb_keogh`] against an
//! [`envelope`] (O(n), equal lengths) never exceed the banded DTW, so a
//! search can skip a candidate whose bound already exceeds its best-so-far
//! and still return exactly the brute-force answer.
use std::collections::VecDeque;

use super::{Features, Method, RecognitionMethod};
use crate::signal::Signal;

/// DTW with a Sakoe–Chiba band (Sakoe & Chiba 1978): squared-difference
/// cost, square root of the accumulated cost at the end. The band is
/// defined in the [module documentation](self).
///
/// Smaller is more similar; 0 for identical signals; symmetric; never NaN for
/// finite inputs (an overflowing cost gives `f64::INFINITY`).
///
/// # Examples
/// ```
/// use terranav::method::Dtw;
/// let dtw = Dtw::new(0.1);
/// let a = [0.0, 1.0, 2.0, 1.0, 0.0, 0.0];
/// let b = [0.0, 0.0, 1.0, 2.0, 1.0, 0.0]; // a delayed by one sample
/// assert_eq!(dtw.distance_slices(&a, &b), 0.0);
/// ```
#[derive(Clone, Debug)]
pub struct Dtw {
    band_fraction: f64,
}

impl Dtw {
    /// DTW whose band radius is `band_fraction` of the longer signal's length
    /// (see [`Dtw::radius`]); 1.0 is unconstrained DTW.
    ///
    /// `band_fraction` is clamped to [0, 1] (NaN becomes 1.0); the radius is
    /// always at least one sample. [`crate::MethodConfig::validate`] rejects
    /// values outside (0, 1] before they get here.
    pub fn new(band_fraction: f64) -> Self {
        let band_fraction = if band_fraction.is_nan() {
            1.0
        } else {
            band_fraction.clamp(0.0, 1.0)
        };
        Dtw { band_fraction }
    }

    /// The band fraction (after clamping).
    pub fn band_fraction(&self) -> f64 {
        self.band_fraction
    }

    /// The Sakoe–Chiba band radius for signals of lengths `n` and `m`, in
    /// samples of the longer one: `clamp(ceil(band_fraction · L − 1e-9), 1, L)`
    /// with `L = max(n, m)`. (0 only when both lengths are 0.)
    pub fn radius(&self, n: usize, m: usize) -> usize {
        let l = n.max(m);
        let r = (self.band_fraction * l as f64 - 1e-9).ceil();
        // `as` saturates; r ≥ 0 here.
        (r.max(0.0) as usize).clamp(1, l.max(1)).min(l)
    }

    /// DTW between two raw sample slices (allocates its row; see
    /// [`Dtw::distance_slices_with_scratch`] to reuse them).
    ///
    /// Two empty slices are at distance 0; an empty and a non-empty slice
    /// have no warping path and are at distance `f64::INFINITY`.
    pub fn distance_slices(&self, a: &[f64], b: &[f64]) -> f64 {
        self.distance_slices_with_scratch(a, b, &mut DtwScratch::new())
    }

    /// [`Dtw::distance_slices`] with caller-provided memory (no allocation once
    /// `scratch` has grown to `b.len() + 1`).
    pub fn distance_slices_with_scratch(
        &self,
        a: &[f64],
        b: &[f64],
        scratch: &mut DtwScratch,
    ) -> f64 {
        self.distance_with_cutoff(a, b, f64::INFINITY, scratch)
    }

    /// DTW with early abandoning against `best_so_far` (a distance, not
    /// squared): returns `f64::INFINITY` as soon as every cell of a row of the
    /// accumulated cost exceeds `best_so_far²`, since then the distance
    /// exceeds `best_so_far`.
    ///
    /// The result equals [`Dtw::distance_slices`] whenever the true distance
    /// is ≤ `best_so_far`; otherwise it is `f64::INFINITY` or the true
    /// distance (which is then > `best_so_far`). `best_so_far = ∞` (or NaN)
    /// never abandons. The threshold is widened by a few ulps, so rounding of
    /// `best_so_far²` cannot abandon a distance equal to `best_so_far`.
    pub fn distance_with_cutoff(
        &self,
        a: &[f64],
        b: &[f64],
        best_so_far: f64,
        scratch: &mut DtwScratch,
    ) -> f64 {
        let threshold = best_so_far * best_so_far * (1.0 + 8.0 * f64::EPSILON);
        accumulated_cost(a, b, self.radius(a.len(), b.len()), threshold, scratch).sqrt()
    }

    /// DTW between prepared features (the samples), reusing `scratch`.
    pub fn distance_with_scratch(
        &self,
        a: &Features,
        b: &Features,
        scratch: &mut DtwScratch,
    ) -> f64 {
        self.distance_slices_with_scratch(a.as_slice(), b.as_slice(), scratch)
    }

    /// The LB_Keogh envelope of `values` for a query of the same length,
    /// with this DTW's radius `self.radius(n, n)`.
    pub fn envelope(&self, values: &[f64]) -> Envelope {
        envelope(values, self.radius(values.len(), values.len()))
    }
}

impl RecognitionMethod for Dtw {
    fn method(&self) -> Method {
        Method::Dtw
    }

    /// The samples themselves.
    fn prepare(&self, signal: &Signal) -> Features {
        Features(signal.values().to_vec())
    }

    /// [`Dtw::distance_slices`] on the prepared samples (allocates its row).
    fn distance(&self, a: &Features, b: &Features) -> f64 {
        self.distance_slices(a.as_slice(), b.as_slice())
    }
}

/// The working memory of the DTW recurrence (one row of `m + 1` values,
/// m the length of the second signal), reusable across calls: allocate at
/// setup, not per frame.
#[derive(Clone, Debug, Default)]
pub struct DtwScratch {
    rows: Vec<f64>,
}

impl DtwScratch {
    /// Empty scratch; grows on first use.
    pub fn new() -> Self {
        DtwScratch { rows: Vec::new() }
    }

    /// Scratch for second signals (the `b` argument of the distance
    /// functions) of up to `len` samples, so no call reallocates.
    pub fn with_capacity(len: usize) -> Self {
        DtwScratch {
            rows: Vec::with_capacity(len + 1),
        }
    }
}

/// The band's column range of each row, in exact integer arithmetic.
#[derive(Clone, Copy, Debug)]
struct Band {
    /// `m − 1`: the row index's weight.
    row_weight: u64,
    /// `n − 1`: the column index's weight (0 when n = 1).
    col_weight: u64,
    /// `r · max(n − 1, m − 1)`.
    width: u128,
    /// `m − 1`, the last column.
    last_col: u64,
    /// Whether `(n − 1)(m − 1) + width` fits in u64 (else use u128).
    fits_u64: bool,
}

impl Band {
    fn new(n: usize, m: usize, radius: usize) -> Self {
        debug_assert!(n > 0 && m > 0);
        let (n1, m1) = ((n - 1) as u128, (m - 1) as u128);
        let width = radius as u128 * n1.max(m1);
        let fits_u64 = n1 * m1 + width <= u64::MAX as u128;
        Band {
            row_weight: m1 as u64,
            col_weight: n1 as u64,
            width,
            last_col: m1 as u64,
            fits_u64,
        }
    }

    /// Inclusive column range `lo..=hi` of row `i`: the j with
    /// `|i·(m−1) − j·(n−1)| ≤ width`.
    #[inline]
    fn row(&self, i: usize) -> (usize, usize) {
        if self.col_weight == 0 {
            return (0, self.last_col as usize);
        }
        if self.fits_u64 {
            let x = i as u64 * self.row_weight;
            let w = self.width as u64;
            let lo = x.saturating_sub(w).div_ceil(self.col_weight);
            let hi = (x + w) / self.col_weight;
            (lo as usize, hi.min(self.last_col) as usize)
        } else {
            self.row_wide(i)
        }
    }

    #[cold]
    fn row_wide(&self, i: usize) -> (usize, usize) {
        // Lengths whose product overflows u64: far beyond memory, but exact.
        let (w, cw) = (self.width, self.col_weight as u128);
        let x = i as u128 * self.row_weight as u128;
        let lo = x.saturating_sub(w).div_ceil(cw);
        let hi = ((x + w) / cw).min(self.last_col as u128);
        (lo as usize, hi as usize)
    }
}

#[inline(always)]
fn min2(x: f64, y: f64) -> f64 {
    // Inputs are never NaN here (finite costs, +∞ boundaries), so this is the
    // exact minimum and compiles to a single `minsd`.
    if y < x { y } else { x }
}

/// The accumulated cost `D(n−1, m−1)` within the band of `radius`, or
/// `f64::INFINITY` as soon as a row's minimum exceeds `threshold`.
///
/// One buffer `row` of m + 1 values, updated in place: index j + 1 holds
/// column j of the last finished row, index 0 the boundary column. Between
/// rows it satisfies: the band cells of the last row hold their values, the
/// cell just left of the band holds +∞, every index right of the band holds
/// +∞ (bands only move right, so earlier rows wrote no further). Indices left
/// of that are stale but never read, because the next row starts no further
/// left. Rows are processed two at a time ([`row_pair`]) so that two
/// independent dependency chains (the `left` neighbour) are in flight.
fn accumulated_cost(
    a: &[f64],
    b: &[f64],
    radius: usize,
    threshold: f64,
    scratch: &mut DtwScratch,
) -> f64 {
    let (n, m) = (a.len(), b.len());
    if n == 0 || m == 0 {
        return if n == m { 0.0 } else { f64::INFINITY };
    }
    let band = Band::new(n, m, radius);
    scratch.rows.clear();
    scratch.rows.resize(m + 1, f64::INFINITY);
    let row = &mut scratch.rows[..];
    // Row −1: D(−1, −1) = 0, +∞ elsewhere.
    row[0] = 0.0;
    let abandon = threshold < f64::INFINITY;

    let mut pairs = a.chunks_exact(2);
    let mut i = 0;
    for pair in &mut pairs {
        let (r0, r1) = (band.row(i), band.row(i + 1));
        let (min0, min1) = row_pair(pair[0], pair[1], b, row, r0, r1);
        if abandon && (min0 > threshold || min1 > threshold) {
            return f64::INFINITY;
        }
        i += 2;
    }
    if let [last] = pairs.remainder() {
        let row_min = row_single(*last, b, row, band.row(i));
        if abandon && row_min > threshold {
            return f64::INFINITY;
        }
    }
    row[m]
}

/// One row `a_i` over the band columns `lo..=hi`, in place; returns the
/// row's minimum.
#[inline]
fn row_single(ai: f64, b: &[f64], row: &mut [f64], (lo, hi): (usize, usize)) -> f64 {
    let mut diag = row[lo];
    let mut left = f64::INFINITY;
    let mut row_min = f64::INFINITY;
    for (cell, &bj) in row[lo + 1..=hi + 1].iter_mut().zip(&b[lo..=hi]) {
        let up = *cell;
        let d = ai - bj;
        left = d * d + min2(min2(diag, up), left);
        diag = up;
        *cell = left;
        row_min = min2(row_min, left);
    }
    row[lo] = f64::INFINITY;
    row_min
}

/// Rows `a0` (columns `lo0..=hi0`) and `a1` (columns `lo1..=hi1`) in one
/// sweep, in place: row i + 1 consumes each value of row i as soon as it is
/// computed, so row i is never stored. Returns both rows' minima.
///
/// Requires (and the band guarantees) `lo0 ≤ lo1 ≤ hi0 + 1` and `hi0 ≤ hi1`.
#[inline]
fn row_pair(
    a0: f64,
    a1: f64,
    b: &[f64],
    row: &mut [f64],
    (lo0, hi0): (usize, usize),
    (lo1, hi1): (usize, usize),
) -> (f64, f64) {
    debug_assert!(lo0 <= lo1 && lo1 <= hi0 + 1 && hi0 <= hi1);
    let inf = f64::INFINITY;
    let (mut min0, mut min1) = (inf, inf);
    let (mut left0, mut left1) = (inf, inf);
    let mut diag0 = row[lo0];
    // Columns lo0..lo1: row i only.
    for (&up, &bj) in row[lo0 + 1..=lo1].iter().zip(&b[lo0..lo1]) {
        let d = a0 - bj;
        left0 = d * d + min2(min2(diag0, up), left0);
        diag0 = up;
        min0 = min2(min0, left0);
    }
    // D(i + 1, lo1 − 1) is outside the band.
    row[lo1] = inf;
    // D(i, lo1 − 1): the last value of row i so far (+∞ if none).
    let mut diag1 = left0;
    // Columns lo1..=hi0: both rows.
    for (cell, &bj) in row[lo1 + 1..=hi0 + 1].iter_mut().zip(&b[lo1..=hi0]) {
        let up = *cell;
        let d0 = a0 - bj;
        left0 = d0 * d0 + min2(min2(diag0, up), left0);
        diag0 = up;
        let d1 = a1 - bj;
        left1 = d1 * d1 + min2(min2(diag1, left0), left1);
        diag1 = left0;
        *cell = left1;
        min0 = min2(min0, left0);
        min1 = min2(min1, left1);
    }
    // Columns hi0 + 1..=hi1: row i + 1 only; row i is +∞ there.
    for (cell, &bj) in row[hi0 + 2..=hi1 + 1].iter_mut().zip(&b[hi0 + 1..=hi1]) {
        let d1 = a1 - bj;
        left1 = d1 * d1 + min2(diag1, left1);
        diag1 = inf;
        *cell = left1;
        min1 = min2(min1, left1);
    }
    (min0, min1)
}

/// LB_Kim (first and last points; Kim, Park & Chu 2001, as simplified in the
/// UCR suite): `sqrt((a_0 − b_0)² + (a_{n−1} − b_{m−1})²)`, or `|a_0 − b_0|`
/// when both have one sample. A lower bound of DTW for **any** band, since
/// every warping path contains the first and the last cell. O(1).
///
/// Two empty slices give 0, one empty slice `f64::INFINITY` (as DTW).
pub fn lb_kim(a: &[f64], b: &[f64]) -> f64 {
    match (a, b) {
        ([], []) => 0.0,
        ([], _) | (_, []) => f64::INFINITY,
        ([x], [y]) => (x - y).abs(),
        _ => {
            let d0 = a[0] - b[0];
            let d1 = a[a.len() - 1] - b[b.len() - 1];
            (d0 * d0 + d1 * d1).sqrt()
        }
    }
}

/// The LB_Keogh envelope of a signal: the running maximum and minimum over
/// windows of `radius` samples on either side (Keogh & Ratanamahatana 2005).
#[derive(Clone, Debug, PartialEq)]
pub struct Envelope {
    /// `upper[i] = max values[i − r ..= i + r]` (clipped to the signal).
    pub upper: Vec<f64>,
    /// `lower[i] = min values[i − r ..= i + r]` (clipped to the signal).
    pub lower: Vec<f64>,
    /// The radius r it was built with.
    pub radius: usize,
}

/// Builds the [`Envelope`] of `values` with window radius `radius`, in O(n)
/// (Lemire's monotone deques).
pub fn envelope(values: &[f64], radius: usize) -> Envelope {
    let n = values.len();
    let mut upper = Vec::with_capacity(n);
    let mut lower = Vec::with_capacity(n);
    // Deques of indices with decreasing (max) / increasing (min) values.
    let mut max_q: VecDeque<usize> = VecDeque::new();
    let mut min_q: VecDeque<usize> = VecDeque::new();
    let mut next = 0; // next index to enter the window
    for i in 0..n {
        let hi = i.saturating_add(radius).min(n - 1);
        while next <= hi {
            let v = values[next];
            while max_q.back().is_some_and(|&k| values[k] <= v) {
                max_q.pop_back();
            }
            max_q.push_back(next);
            while min_q.back().is_some_and(|&k| values[k] >= v) {
                min_q.pop_back();
            }
            min_q.push_back(next);
            next += 1;
        }
        let lo = i.saturating_sub(radius);
        while max_q.front().is_some_and(|&k| k < lo) {
            max_q.pop_front();
        }
        while min_q.front().is_some_and(|&k| k < lo) {
            min_q.pop_front();
        }
        // Both deques hold at least index hi ≥ i ≥ lo.
        upper.push(max_q.front().map_or(f64::INFINITY, |&k| values[k]));
        lower.push(min_q.front().map_or(f64::NEG_INFINITY, |&k| values[k]));
    }
    Envelope {
        upper,
        lower,
        radius,
    }
}

/// LB_Keogh (Keogh & Ratanamahatana 2005): the distance from `query` to the
/// `envelope` of a candidate, `sqrt(Σ_i e_i²)` with `e_i = q_i − U_i` above
/// the envelope, `L_i − q_i` below it, 0 inside.
///
/// A lower bound of the banded DTW between `query` and the candidate when both
/// have the same length and the DTW radius is ≤ `envelope.radius` (for
/// [`Dtw`]: build the envelope with [`Dtw::envelope`]). It holds in floating
/// point too: each term is ≤ the cost of whichever cell of row i a warping
/// path visits (all lie within the window), and rounded sums of non-negative
/// terms are monotone. Unequal lengths are not supported (use [`lb_kim`]).
///
/// # Panics
/// If `query` and the envelope have different lengths (a caller bug).
pub fn lb_keogh(query: &[f64], envelope: &Envelope) -> f64 {
    assert_eq!(
        query.len(),
        envelope.upper.len(),
        "lb_keogh: query and envelope lengths differ"
    );
    query
        .iter()
        .zip(envelope.upper.iter().zip(&envelope.lower))
        .map(|(&q, (&u, &l))| {
            let e = if q > u {
                q - u
            } else if q < l {
                l - q
            } else {
                0.0
            };
            e * e
        })
        .sum::<f64>()
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn signal(n: usize, seed: u64) -> Vec<f64> {
        // Tiny LCG random walk: enough for unit tests.
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let mut v = 0.0;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                v += ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5;
                v
            })
            .collect()
    }

    #[test]
    fn dtw_of_identical_signals_is_zero() {
        for f in [0.05, 0.1, 1.0] {
            let dtw = Dtw::new(f);
            for n in [1, 2, 3, 17, 100] {
                let a = signal(n, n as u64);
                assert_eq!(dtw.distance_slices(&a, &a), 0.0);
            }
        }
    }

    #[test]
    fn dtw_is_symmetric_and_non_negative() {
        let dtw = Dtw::new(0.1);
        for (n, m) in [(50, 50), (50, 37), (1, 9), (2, 3), (64, 128)] {
            let (a, b) = (signal(n, 1), signal(m, 2));
            let d = dtw.distance_slices(&a, &b);
            assert!(d > 0.0 && d.is_finite());
            assert_eq!(d, dtw.distance_slices(&b, &a));
        }
    }

    #[test]
    fn dtw_of_known_vectors_matches_a_hand_computation() {
        let full = Dtw::new(1.0);
        // a = [0, 1, 2], b = [0, 2]: path (0,0),(1,?),(2,1): 0 + min(1, 1) + 0 = 1.
        assert_eq!(full.distance_slices(&[0.0, 1.0, 2.0], &[0.0, 2.0]), 1.0);
        // One sample against many: every cell of the single row is visited.
        assert_eq!(full.distance_slices(&[1.0], &[0.0, 2.0, 1.0]), 2f64.sqrt());
        // Equal lengths, radius 1 out of 10: the diagonal plus its neighbours.
        let a = [0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let b = [0.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(Dtw::new(0.1).distance_slices(&a, &b), 0.0);
        let c = [0.0, 0.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        // A delay of 2 exceeds radius 1: the peak must meet a 0 somewhere.
        assert!(Dtw::new(0.1).distance_slices(&a, &c) > 0.0);
        assert_eq!(Dtw::new(0.2).distance_slices(&a, &c), 0.0);
    }

    #[test]
    fn dtw_of_a_one_sample_delay_is_small_relative_to_am() {
        let a = signal(200, 7);
        let mut b = vec![a[0]];
        b.extend_from_slice(&a[..199]);
        let dtw = Dtw::new(0.1).distance_slices(&a, &b);
        // AM is a root *mean* square; DTW sums over the path, so compare with
        // AM in the same units: the Euclidean distance AM·sqrt(n).
        let euclidean = super::super::Amplitude::distance_slices(&a, &b) * (a.len() as f64).sqrt();
        assert!(dtw < 0.05 * euclidean, "dtw {dtw} euclidean {euclidean}");
        // Only the first sample, which has no partner, costs anything.
        assert!(dtw <= (a[1] - a[0]).abs() + 1e-12);
    }

    #[test]
    fn radius_is_the_ceiling_of_the_fraction_of_the_longer_length() {
        let dtw = Dtw::new(0.1);
        assert_eq!(dtw.radius(1024, 1024), 103);
        assert_eq!(dtw.radius(100, 100), 10);
        assert_eq!(dtw.radius(64, 100), 10);
        assert_eq!(dtw.radius(1, 1), 1);
        assert_eq!(dtw.radius(0, 0), 0);
        assert_eq!(Dtw::new(0.3).radius(10, 10), 3);
        assert_eq!(Dtw::new(1.0).radius(7, 3), 7);
        assert_eq!(Dtw::new(0.0).radius(50, 50), 1);
        assert_eq!(Dtw::new(f64::NAN).radius(50, 50), 50);
        assert_eq!(Dtw::new(7.0).band_fraction(), 1.0);
    }

    #[test]
    fn band_rows_are_monotone_connected_and_symmetric() {
        for (n, m) in [
            (10, 10),
            (10, 37),
            (37, 10),
            (2, 9),
            (9, 2),
            (1, 5),
            (5, 1),
            (100, 101),
        ] {
            for r in [1, 2, 5] {
                let band = Band::new(n, m, r);
                let t = Band::new(m, n, r);
                let mut last = (0, 0);
                for i in 0..n {
                    let (lo, hi) = band.row(i);
                    assert!(lo <= hi && hi < m);
                    if i == 0 {
                        assert_eq!(lo, 0);
                    } else {
                        assert!(lo >= last.0 && hi >= last.1 && lo <= last.1 + 1);
                    }
                    for j in 0..m {
                        let (tlo, thi) = t.row(j);
                        assert_eq!((lo..=hi).contains(&j), (tlo..=thi).contains(&i));
                    }
                    last = (lo, hi);
                }
                assert_eq!(last.1, m - 1);
            }
        }
    }

    #[test]
    fn dtw_of_empty_slices_does_not_panic() {
        let dtw = Dtw::new(0.1);
        assert_eq!(dtw.distance_slices(&[], &[]), 0.0);
        assert_eq!(dtw.distance_slices(&[], &[1.0]), f64::INFINITY);
        assert_eq!(dtw.distance_slices(&[1.0], &[]), f64::INFINITY);
        assert_eq!(lb_kim(&[], &[1.0]), f64::INFINITY);
        assert_eq!(envelope(&[], 3).upper, Vec::<f64>::new());
    }

    #[test]
    fn dtw_never_returns_nan_for_huge_finite_values() {
        let d = Dtw::new(1.0).distance_slices(&[1e300, -1e300, 0.0], &[-1e300, 1e300]);
        assert_eq!(d, f64::INFINITY);
    }

    #[test]
    fn early_abandoning_keeps_distances_below_the_cutoff() {
        let dtw = Dtw::new(0.1);
        let mut scratch = DtwScratch::with_capacity(300);
        let (a, b) = (signal(300, 3), signal(300, 4));
        let d = dtw.distance_slices(&a, &b);
        assert_eq!(dtw.distance_with_cutoff(&a, &b, d, &mut scratch), d);
        assert_eq!(dtw.distance_with_cutoff(&a, &b, 2.0 * d, &mut scratch), d);
        assert_eq!(
            dtw.distance_with_cutoff(&a, &b, 0.1 * d, &mut scratch),
            f64::INFINITY
        );
        assert_eq!(dtw.distance_with_cutoff(&a, &a, 0.0, &mut scratch), 0.0);
    }

    #[test]
    fn envelope_is_the_running_extremum() {
        let v = signal(40, 9);
        for r in [0, 1, 3, 50] {
            let env = envelope(&v, r);
            for i in 0..v.len() {
                let w = &v[i.saturating_sub(r)..=(i + r).min(v.len() - 1)];
                assert_eq!(env.upper[i], w.iter().copied().fold(f64::MIN, f64::max));
                assert_eq!(env.lower[i], w.iter().copied().fold(f64::MAX, f64::min));
            }
        }
    }

    #[test]
    fn lower_bounds_do_not_exceed_dtw() {
        for f in [0.05, 0.1, 0.3, 1.0] {
            let dtw = Dtw::new(f);
            for seed in 0..20 {
                let n = 1 + (seed as usize * 7) % 60;
                let (a, b) = (signal(n, seed), signal(n, seed + 100));
                let d = dtw.distance_slices(&a, &b);
                assert!(lb_kim(&a, &b) <= d);
                assert!(lb_keogh(&a, &dtw.envelope(&b)) <= d);
                assert!(lb_keogh(&b, &dtw.envelope(&a)) <= d);
                let c = signal(n + seed as usize % 5, seed + 200);
                assert!(lb_kim(&a, &c) <= dtw.distance_slices(&a, &c));
            }
        }
    }
}
