//! The structural signal S(t) and the linearisation operators 𝔍 (paper eq. 1).
//!
//! `S(t) = 𝔍{C_s(x, y)}`: the scaled, normalised working area `C_s` (an N×N
//! [`GrayImage`]) is read out as a one-dimensional sequence of brightness
//! values. The order of reading matters, because it decides what a spatial
//! shift of the frame does to the signal; each [`Linearization`] variant
//! documents it, and `tests` below check it.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::imagery::GrayImage;

/// A structural signal S(t): a non-empty sequence of finite values.
///
/// Constructed only through [`Signal::new`] (which validates) or
/// [`Signal::linearize`] (whose input is already valid), so every method can
/// index it plainly.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Signal {
    values: Vec<f64>,
}

impl Signal {
    /// Wraps `values` as a structural signal.
    ///
    /// # Errors
    /// [`Error::EmptySignal`] for no values, [`Error::NonFiniteSignal`] for a
    /// NaN or infinite value (naming its index).
    pub fn new(values: Vec<f64>) -> Result<Self> {
        if values.is_empty() {
            return Err(Error::EmptySignal);
        }
        if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::NonFiniteSignal { index, value });
        }
        Ok(Signal { values })
    }

    /// Applies the linearisation operator `op` to the working area `image`
    /// (eq. 1).
    pub fn linearize(image: &GrayImage, op: Linearization) -> Signal {
        // A GrayImage is non-empty and finite, so the signal is too.
        Signal {
            values: linearize_block(image.pixels(), image.width(), image.height(), op),
        }
    }

    /// [`Signal::linearize`] of each of the `channels` channels of an image
    /// stacked vertically (each `image.height() / channels` rows),
    /// concatenated in channel order.
    pub fn linearize_channels(image: &GrayImage, channels: usize, op: Linearization) -> Signal {
        if channels <= 1 {
            return Signal::linearize(image, op);
        }
        let (w, side) = (image.width(), image.height() / channels);
        let mut values = Vec::with_capacity(image.pixels().len());
        for c in 0..channels {
            let block = &image.pixels()[c * side * w..(c + 1) * side * w];
            linearize_block_into(block, w, side, op, &mut values);
        }
        // Blocks of a finite image are finite; at least one row each.
        Signal { values }
    }

    /// The samples S(0), S(1), …
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Number of samples (never 0).
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Always `false`: a signal has at least one sample. Present for clippy's
    /// `len_without_is_empty`.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Consumes the signal, returning its samples.
    pub fn into_values(self) -> Vec<f64> {
        self.values
    }
}

impl<'de> Deserialize<'de> for Signal {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let values = Vec::<f64>::deserialize(deserializer)?;
        Signal::new(values).map_err(serde::de::Error::custom)
    }
}

/// The linearisation operator 𝔍 of eq. (1): how the 2-D working area
/// `C_s(x, y)` (W×H, x to the east, y to the south, row 0 at the top = north)
/// is read out as S(t).
///
/// Under a one-pixel shift of the frame, the operators behave differently:
/// this decides which recognition method each suits (DESIGN.md §2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Linearization {
    /// Row-major raster: t = y·W + x, length W·H.
    ///
    /// A horizontal shift by one pixel delays S by one sample, except the W
    /// samples at the row starts, which wrap from the previous row's end. A
    /// vertical shift by one row delays S by exactly W samples (one new row
    /// enters). The magnitude spectrum of S is therefore nearly unchanged by
    /// a translation of the frame: the Fourier method's natural partner.
    Raster,
    /// Boustrophedon ("snake"): even rows west→east, odd rows east→west, so
    /// consecutive samples are always spatial neighbours (no jumps at row
    /// ends), length W·H.
    ///
    /// A horizontal shift by one pixel delays the even rows and advances the
    /// odd rows by one sample: it is not a shift of S. A vertical shift by one
    /// row reverses the reading direction of every row.
    Snake,
    /// Hilbert curve of order ⌈log₂ max(W, H)⌉, visiting only the pixels
    /// inside the image (a generalised curve for sizes that are not powers of
    /// two), length W·H. Keeps 2-D neighbours close in t.
    ///
    /// A one-pixel shift moves each sample to a nearby t, by a distance that
    /// differs from block to block: a local, piecewise displacement, not a
    /// global delay.
    Hilbert,
    /// Projection profiles: the H row means (north→south) followed by the W
    /// column means (west→east), length H + W.
    ///
    /// A horizontal shift by one pixel delays the column profile by one sample
    /// (one new column enters at the edge) and changes the row profile only by
    /// the column that entered and the one that left (O(1/W)); a vertical
    /// shift does the same with the roles exchanged. Shifts of the frame
    /// become shifts of these signals, which DTW's warping absorbs.
    Profiles,
}

impl Linearization {
    /// All operators, in documentation order.
    pub const ALL: [Linearization; 4] = [
        Linearization::Raster,
        Linearization::Snake,
        Linearization::Hilbert,
        Linearization::Profiles,
    ];

    /// The name used on the command line and in configuration files.
    pub fn name(self) -> &'static str {
        match self {
            Linearization::Raster => "raster",
            Linearization::Snake => "snake",
            Linearization::Hilbert => "hilbert",
            Linearization::Profiles => "profiles",
        }
    }

    /// Length of the signal this operator makes from a W×H working area.
    pub fn signal_len(self, width: usize, height: usize) -> usize {
        match self {
            Linearization::Profiles => width + height,
            _ => width * height,
        }
    }
}

impl std::fmt::Display for Linearization {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Linearization {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        let lower = s.trim().to_ascii_lowercase();
        match lower.as_str() {
            "raster" | "row-major" => Ok(Linearization::Raster),
            "snake" | "boustrophedon" => Ok(Linearization::Snake),
            "hilbert" => Ok(Linearization::Hilbert),
            "profiles" | "profile" | "projection" => Ok(Linearization::Profiles),
            _ => Err(Error::UnknownLinearization {
                name: s.to_string(),
            }),
        }
    }
}

/// Pixel coordinates of a W×H image in Hilbert-curve order.
/// 𝔍 of the row-major `w`×`h` block `px` (eq. 1): the readings of
/// [`Linearization`].
fn linearize_block(px: &[f32], w: usize, h: usize, op: Linearization) -> Vec<f64> {
    let mut out = Vec::with_capacity(w * h);
    linearize_block_into(px, w, h, op, &mut out);
    out
}

/// [`linearize_block`] appended to `out` (compiled for AVX2 where the CPU
/// has it: the conversions four samples at a time, the same values).
fn linearize_block_into(px: &[f32], w: usize, h: usize, op: Linearization, out: &mut Vec<f64>) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[allow(unsafe_code)]
        // SAFETY: the CPU has AVX2; the function itself is safe code.
        return unsafe { linearize_block_avx2(px, w, h, op, out) };
    }
    linearize_block_of(px, w, h, op, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn linearize_block_avx2(px: &[f32], w: usize, h: usize, op: Linearization, out: &mut Vec<f64>) {
    linearize_block_of(px, w, h, op, out);
}

#[inline(always)]
fn linearize_block_of(px: &[f32], w: usize, h: usize, op: Linearization, out: &mut Vec<f64>) {
    let row = |y: usize| &px[y * w..(y + 1) * w];
    match op {
        Linearization::Raster => out.extend(px.iter().map(|&v| f64::from(v))),
        Linearization::Snake => {
            for y in 0..h {
                if y % 2 == 0 {
                    out.extend(row(y).iter().map(|&v| f64::from(v)));
                } else {
                    out.extend(row(y).iter().rev().map(|&v| f64::from(v)));
                }
            }
        }
        Linearization::Hilbert => out.extend(
            hilbert_order(w, h)
                .into_iter()
                .map(|(x, y)| f64::from(px[y * w + x])),
        ),
        Linearization::Profiles => {
            let rows = (0..h).map(|y| row(y).iter().map(|&v| f64::from(v)).sum::<f64>() / w as f64);
            let cols =
                (0..w).map(|x| (0..h).map(|y| f64::from(px[y * w + x])).sum::<f64>() / h as f64);
            out.extend(rows.chain(cols));
        }
    }
}

fn hilbert_order(width: usize, height: usize) -> Vec<(usize, usize)> {
    let side = width.max(height).next_power_of_two();
    let mut order = Vec::with_capacity(width * height);
    for d in 0..side * side {
        let (x, y) = hilbert_d2xy(side, d);
        if x < width && y < height {
            order.push((x, y));
        }
    }
    order
}

/// Position of index `d` on the Hilbert curve filling a `side`×`side` square
/// (`side` a power of two); the classic iterative conversion.
fn hilbert_d2xy(side: usize, d: usize) -> (usize, usize) {
    let (mut x, mut y) = (0usize, 0usize);
    let mut t = d;
    let mut s = 1;
    while s < side {
        let rx = 1 & (t / 2);
        let ry = 1 & (t ^ rx);
        if ry == 0 {
            if rx == 1 {
                x = s - 1 - x;
                y = s - 1 - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        x += s * rx;
        y += s * ry;
        t /= 4;
        s *= 2;
    }
    (x, y)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A W×H image whose pixel (x, y) holds a distinct value derived from a
    /// wider "world" at offset (dx, dy), so shifted frames share content.
    fn world_frame(w: usize, h: usize, dx: usize, dy: usize) -> GrayImage {
        let world = |x: usize, y: usize| ((x * 7919 + y * 104_729) % 1009) as f32 / 1009.0;
        let data = (0..h)
            .flat_map(|y| (0..w).map(move |x| world(x + dx, y + dy)))
            .collect();
        GrayImage::new(w, h, data).unwrap()
    }

    #[test]
    fn linearisations_are_the_same_whatever_the_cpu_runs() {
        let (w, h) = (13, 7);
        let px: Vec<f32> = (0..w * h)
            .map(|i| ((i * 37 % 23) as f32 - 11.0) / 3.0)
            .collect();
        for op in [
            Linearization::Raster,
            Linearization::Snake,
            Linearization::Hilbert,
            Linearization::Profiles,
        ] {
            let (mut got, mut want) = (Vec::new(), Vec::new());
            linearize_block_into(&px, w, h, op, &mut got);
            linearize_block_of(&px, w, h, op, &mut want);
            assert!(!got.is_empty());
            assert_eq!(got, want, "{op:?}");
        }
    }

    #[test]
    fn signal_rejects_empty_and_non_finite_values() {
        assert!(matches!(Signal::new(vec![]), Err(Error::EmptySignal)));
        assert!(matches!(
            Signal::new(vec![0.0, f64::NAN]),
            Err(Error::NonFiniteSignal { index: 1, .. })
        ));
        assert!(matches!(
            Signal::new(vec![f64::INFINITY]),
            Err(Error::NonFiniteSignal { index: 0, .. })
        ));
    }

    #[test]
    fn every_operator_visits_every_pixel_once() {
        for (w, h) in [(8, 8), (5, 3), (1, 7), (32, 32), (6, 10)] {
            let order = hilbert_order(w, h);
            let mut seen = vec![false; w * h];
            for (x, y) in order {
                assert!(!seen[y * w + x], "pixel visited twice");
                seen[y * w + x] = true;
            }
            assert!(seen.iter().all(|&s| s));
            let img = world_frame(w, h, 0, 0);
            for op in Linearization::ALL {
                assert_eq!(Signal::linearize(&img, op).len(), op.signal_len(w, h));
            }
        }
    }

    #[test]
    fn hilbert_steps_are_between_neighbours() {
        let order = hilbert_order(16, 16);
        for pair in order.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            assert_eq!(a.0.abs_diff(b.0) + a.1.abs_diff(b.1), 1, "{a:?} → {b:?}");
        }
    }

    #[test]
    fn snake_steps_are_between_neighbours() {
        let (w, h) = (6, 5);
        // Encode the pixel index as its value to read back the visiting order.
        let img = GrayImage::new(w, h, (0..w * h).map(|i| i as f32).collect()).unwrap();
        let s = Signal::linearize(&img, Linearization::Snake);
        for pair in s.values().windows(2) {
            let (a, b) = (pair[0] as usize, pair[1] as usize);
            let (ax, ay, bx, by) = (a % w, a / w, b % w, b / w);
            assert_eq!(ax.abs_diff(bx) + ay.abs_diff(by), 1);
        }
    }

    #[test]
    fn raster_under_one_pixel_horizontal_shift_is_a_one_sample_delay_but_at_row_starts() {
        let (w, h) = (8, 6);
        let a = Signal::linearize(&world_frame(w, h, 0, 0), Linearization::Raster);
        let b = Signal::linearize(&world_frame(w, h, 1, 0), Linearization::Raster);
        // b(t) = a(t + 1) everywhere except where t + 1 starts a new row.
        let mismatches = (0..w * h - 1)
            .filter(|&t| b.values()[t] != a.values()[t + 1])
            .count();
        assert_eq!(mismatches, h - 1);
    }

    #[test]
    fn raster_under_one_row_vertical_shift_is_a_delay_of_one_row() {
        let (w, h) = (8, 6);
        let a = Signal::linearize(&world_frame(w, h, 0, 0), Linearization::Raster);
        let b = Signal::linearize(&world_frame(w, h, 0, 1), Linearization::Raster);
        assert_eq!(&b.values()[..w * (h - 1)], &a.values()[w..]);
    }

    #[test]
    fn snake_under_one_pixel_horizontal_shift_moves_odd_rows_the_other_way() {
        let (w, h) = (8, 4);
        let a = Signal::linearize(&world_frame(w, h, 0, 0), Linearization::Snake);
        let b = Signal::linearize(&world_frame(w, h, 1, 0), Linearization::Snake);
        for y in 0..h {
            let (ra, rb) = (
                &a.values()[y * w..(y + 1) * w],
                &b.values()[y * w..(y + 1) * w],
            );
            if y % 2 == 0 {
                assert_eq!(&rb[..w - 1], &ra[1..], "even row {y} is delayed");
            } else {
                assert_eq!(&rb[1..], &ra[..w - 1], "odd row {y} is advanced");
            }
        }
    }

    #[test]
    fn profiles_under_one_pixel_horizontal_shift_delay_the_column_profile() {
        let (w, h) = (16, 12);
        let a = Signal::linearize(&world_frame(w, h, 0, 0), Linearization::Profiles);
        let b = Signal::linearize(&world_frame(w, h, 1, 0), Linearization::Profiles);
        let (cols_a, cols_b) = (&a.values()[h..], &b.values()[h..]);
        for x in 0..w - 1 {
            assert!((cols_b[x] - cols_a[x + 1]).abs() < 1e-12);
        }
        // Row means change by at most (max − min)/W: one column left, one entered.
        for y in 0..h {
            assert!((a.values()[y] - b.values()[y]).abs() <= 1.0 / w as f64 + 1e-12);
        }
    }

    #[test]
    fn hilbert_under_one_pixel_shift_moves_samples_only_locally_in_most_blocks() {
        // A pixel's sample index moves; we check that the displacement of
        // most pixels (those whose right neighbour is close on the curve) is
        // small relative to the signal length: a local, not global, change.
        let n = 16;
        let order = hilbert_order(n, n);
        let mut index_of = vec![0usize; n * n];
        for (t, &(x, y)) in order.iter().enumerate() {
            index_of[y * n + x] = t;
        }
        let displacements: Vec<usize> = (0..n)
            .flat_map(|y| (0..n - 1).map(move |x| (x, y)))
            .map(|(x, y)| index_of[y * n + x].abs_diff(index_of[y * n + x + 1]))
            .collect();
        let local = displacements.iter().filter(|&&d| d <= 8).count();
        assert!(
            local * 2 > displacements.len(),
            "{local} of {}",
            displacements.len()
        );
        assert!(
            displacements.iter().any(|&d| d > n),
            "some steps jump across blocks"
        );
    }

    #[test]
    fn linearization_names_round_trip() {
        for op in Linearization::ALL {
            assert_eq!(op.name().parse::<Linearization>().unwrap(), op);
        }
        assert!(matches!(
            "spiral".parse::<Linearization>(),
            Err(Error::UnknownLinearization { .. })
        ));
    }
}
