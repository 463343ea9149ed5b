//! Query preparation: a camera frame (resampled to the base's frame size
//! when it differs) → its working area at the fine sampling for the metric
//! offset, and the N×N structural image C_s of each pose hypothesis (the
//! reported pose's made at once, the others sampled from the patch on
//! first use) with its coarse window, features and DTW envelopes (paper
//! §3.2, §3.5; docs/design.md §10).

use std::sync::OnceLock;

use super::pose::{Hyp, Lattice, PoseUncertainty};
use super::resample::resize_bilinear;
use super::{Query, QuerySource, Recognizer};
use crate::error::{Error, Result};
use crate::imagery::{GrayImage, QueryPatch, ViewGeometry, structural_image};
use crate::method::dtw::{Envelope, envelope};
use crate::method::{Features, Method};
use crate::pipeline::SignalConfig;
use crate::signal::Signal;

impl Recognizer {
    /// Prepares a query from a camera frame and its view with the pose
    /// uncertainty of the search options ([`super::SearchOptions::pose`]).
    ///
    /// # Errors
    /// As [`Recognizer::query_with_pose`].
    pub fn query(&self, frame: &GrayImage, view: &ViewGeometry) -> Result<Query> {
        self.query_with_pose(frame, view, &self.options.pose)
    }

    /// Prepares a query from a camera frame, its view and the uncertainty
    /// of that view's heading and altitude: the frame is resampled to the
    /// base's frame size when it differs (noted in
    /// [`Query::resampled_from`]), then corrected as the references were.
    /// With a non-zero uncertainty the search covers ±3σ of it
    /// ([`super::pose`]).
    ///
    /// # Errors
    /// Those of [`structural_image`] ([`Error::FlatTerrain`] for a
    /// featureless frame, [`Error::WorkingAreaOutsideFrame`], …) and of
    /// [`PoseUncertainty::validate`].
    pub fn query_with_pose(
        &self,
        frame: &GrayImage,
        view: &ViewGeometry,
        pose: &PoseUncertainty,
    ) -> Result<Query> {
        pose.validate()?;
        let p = &self.base.params;
        let (w, h) = (p.frame_width_px, p.frame_height_px);
        let (frame, resampled_from) = if frame.width() != w || frame.height() != h {
            (
                resize_bilinear(frame, w, h)?,
                Some((frame.width(), frame.height())),
            )
        } else {
            (frame.clone(), None)
        };
        let view = ViewGeometry {
            hfov_deg: p.hfov_deg,
            ..*view
        };
        let fine = structural_image(&frame, &self.fine_config(), Some(&view))?;
        let lattice = Lattice::new(pose);
        let mut q = if lattice.len() == 1 {
            self.query_from_structural(structural_image(&frame, &p.signal, Some(&view))?)?
        } else {
            let patch = QueryPatch::new(&frame, &p.signal.imagery(), &view)?;
            let structural = patch.brightness(lattice.hypothesis(lattice.identity()))?;
            let mut q = self.query_with_lattice(structural, lattice)?;
            q.source = Some(QuerySource { patch, frame, view });
            q
        };
        q.fine = Some(fine);
        q.resampled_from = resampled_from;
        Ok(q)
    }

    /// The pipeline of the fine working area: the base's, at
    /// [`crate::io::base::BaseParams::fine_working_px`].
    pub(super) fn fine_config(&self) -> SignalConfig {
        SignalConfig {
            size: self.base.params.fine_working_px(),
            ..self.base.params.signal.clone()
        }
    }

    /// A query from an N×N structural image (signals already made): the
    /// reported pose only, no fine working area.
    ///
    /// # Errors
    /// [`Error::LengthMismatch`] for another size than N×N.
    pub fn query_from_structural(&self, structural: GrayImage) -> Result<Query> {
        self.query_with_lattice(structural, Lattice::identity_only())
    }

    fn query_with_lattice(&self, structural: GrayImage, lattice: Lattice) -> Result<Query> {
        let n = self.base.params.window_px();
        if structural.width() != n || structural.height() != n {
            return Err(Error::LengthMismatch {
                reference: n * n,
                observed: structural.width() * structural.height(),
            });
        }
        let hyps: Vec<OnceLock<Option<Hyp>>> =
            (0..lattice.len()).map(|_| OnceLock::new()).collect();
        let _ = hyps[lattice.identity()].set(Some(self.make_hyp(structural.clone())));
        Ok(Query {
            structural,
            fine: None,
            resampled_from: None,
            lattice,
            hyps,
            source: None,
        })
    }

    /// The query under hypothesis `h` (made on first use; `None` when its
    /// structural image is flat).
    pub(super) fn hyp<'q>(&self, q: &'q Query, h: usize) -> Option<&'q Hyp> {
        q.hyps[h]
            .get_or_init(|| {
                let source = q.source.as_ref()?;
                let s = source.patch.brightness(q.lattice.hypothesis(h)).ok()?;
                Some(self.make_hyp(s))
            })
            .as_ref()
    }

    pub(super) fn make_hyp(&self, structural: GrayImage) -> Hyp {
        let cq = self.coarse.query(&structural);
        let (c_sum, c_sq) = sum_and_squares(&cq);
        let sums = sum_and_squares(structural.pixels());
        Hyp {
            structural,
            sums,
            coarse: (cq, c_sum, c_sq),
            prepared: OnceLock::new(),
        }
    }

    /// The features and DTW envelopes of every base method for `hyp`.
    pub(super) fn prepared<'h>(&self, hyp: &'h Hyp) -> &'h (Vec<Features>, Vec<Option<Envelope>>) {
        hyp.prepared.get_or_init(|| {
            let features = self.features(&hyp.structural);
            let envelopes = self
                .base
                .params
                .methods
                .iter()
                .zip(&features)
                .map(|(&m, f)| self.envelope(m, f))
                .collect();
            (features, envelopes)
        })
    }

    fn envelope(&self, m: Method, f: &Features) -> Option<Envelope> {
        let band = self.base.params.method_config.dtw_band_fraction;
        match m {
            Method::Dtw | Method::Ddtw => {
                let dtw = crate::method::Dtw::new(band);
                let n = f.as_slice().len();
                Some(envelope(f.as_slice(), dtw.radius(n, n)))
            }
            _ => None,
        }
    }

    pub(super) fn features(&self, image: &GrayImage) -> Vec<Features> {
        let p = &self.base.params;
        p.methods
            .iter()
            .map(|&m| {
                let op = *p.signal.linearization.get(m);
                self.methods.get(m).prepare(&Signal::linearize(image, op))
            })
            .collect()
    }
}

/// Σv and Σv² of `px`, in f64.
fn sum_and_squares(px: &[f32]) -> (f64, f64) {
    px.iter().fold((0.0, 0.0), |(a, b), &v| {
        let v = f64::from(v);
        (a + v, b + v * v)
    })
}
