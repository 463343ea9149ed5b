//! The reference base (docs/design.md §7, §11; paper §3.5–3.6): one SQLite
//! file with the reference images of the route checkpoints
//! P_i = (x_i, y_i, z_i) and everything needed to compare a current frame
//! with them.
//!
//! # What a checkpoint keeps (resolution-independent)
//! The search works at N×N (default 32) plus a coarse level, and only the
//! metric fix needs more detail. So a checkpoint keeps, whatever the map's
//! own resolution:
//!
//! - its **structural image**, M×M with M = N + 2R (R the offset search
//!   radius in structural pixels), from which the N×N windows of the search
//!   are cut (f32);
//! - its **fine image**, the same ground at [`BaseParams::fine_factor`]
//!   (default 4) samples per structural pixel — 208 px across at the
//!   defaults, about 180 px across the camera footprint — for the metric
//!   fix, 8-bit with a scale and offset ([`FineImage`]); coarser pyramid
//!   levels are 2×2 block means of it, made when needed;
//! - its **orientation image** when the base uses that representation,
//!   M × 3M (the three channels stacked), 8-bit with a scale and offset per
//!   channel (`orient.rs`), decoded to f32 when the base is opened;
//! - its adequacy profile (JSON).
//!
//! A 0.1 m/px orthophoto gives the same few tens of kilobytes per
//! checkpoint as a 0.5 m/px satellite image (at the defaults, M = 52:
//! 10,816 + 43,272 + 8,136 bytes of blobs).
//!
//! # Schema (version [`SCHEMA_VERSION`])
//! ```sql
//! CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
//!   -- schema_version, params (BaseParams JSON: SignalConfig, MethodConfig,
//!   -- methods, camera, altitude, search range, fine factor),
//!   -- global_profile (JSON), and optionally calibration (the reliability
//!   -- threshold calibrated on decoys, [`Calibration`] JSON)
//! CREATE TABLE checkpoints (seq INTEGER PRIMARY KEY, x_m REAL, y_m REAL,
//!   z_m REAL, heading_deg REAL, distance_m REAL, profile TEXT NOT NULL);
//! CREATE TABLE images (seq INTEGER, kind TEXT, width INTEGER,
//!   height INTEGER, data BLOB, checksum INTEGER, PRIMARY KEY (seq, kind));
//!   -- kind 'structural': the M×M structural image (f32 LE);
//!   -- kind 'fine': the fine image (f32 LE offset, f32 LE step, then one
//!   --   byte per pixel: value = offset + step · byte);
//!   -- kind 'orientation': the M × 3M orientation image (three pairs of
//!   --   f32 LE offset, f32 LE step, one per channel, then one byte per
//!   --   pixel in image order: value = offset_c + step_c · byte; the step
//!   --   a power of two, so the decoded values are exact)
//! CREATE TABLE scales (method TEXT PRIMARY KEY, scale REAL NOT NULL);
//!   -- per-method distance scale for the normalisation before eq. (5)
//! ```
//!
//! Windows at every offset are cropped from the structural image and their
//! features prepared at query time (cropping and preparing a window costs
//! about a microsecond).
//!
//! # Checking
//! Every blob carries a checksum (FNV-1a 64 over 8-byte words; version 3
//! hashed byte by byte), so a flipped byte inside a blob
//! is caught even where SQLite's own check (which covers the page structure,
//! not the payload) passes. [`ReferenceBase::open`] checks the header, the
//! tables, the schema version, the parameters and the structural and
//! orientation images (which every search reads); each fine image is read and checked on its
//! first use ([`ReferenceBase::fine`]), so a base of thousands of
//! checkpoints opens at once. [`ReferenceBase::verify`] (`terranav base
//! verify`) runs SQLite's `quick_check` and checks every blob.
//!
//! # Atomicity
//! [`ReferenceBase::write`] writes into a temporary file in the destination's
//! folder inside one transaction, closes it and renames it over the
//! destination: an interrupted build leaves the previous base (or none),
//! never a half-written one. A build killed by a signal cannot remove its
//! temporary file (`.NAME.PID.tmp`, hidden, never opened as a base); the
//! next write of the same base removes such files of processes that no
//! longer run (tested by SIGKILL-ing `terranav base build`).

use std::sync::{Arc, Mutex, OnceLock};

use crate::error::{Error, Result};
use crate::imagery::GrayImage;
use crate::io::route::Checkpoint;
use crate::method::PerMember;

mod build;
mod calibration;
mod fine;
mod orient;
mod params;
mod profile;
mod store;

pub use build::{DEFAULT_BLUR_RATIO, FlightBase, FlightRules, SkipReason, SkippedFrame};
pub use calibration::{
    Calibration, DEFAULT_DECOYS, DEFAULT_FALSE_FIX_RATE, MAX_DECOYS, clopper_pearson,
};
pub use fine::FineImage;
pub(crate) use orient::HEADER_BYTES as ORIENTATION_HEADER_BYTES;
pub use params::{
    BaseParams, DEFAULT_FINE_FACTOR, DEFAULT_METHODS, DEFAULT_ORIENTATION_METHODS,
    DEFAULT_REPRESENTATIONS, ReferenceSource, SourceKind,
};
pub use profile::{
    Profile, adequacy_config, assess_checkpoint, assess_checkpoint_with, global_profile,
};
pub use store::fnv1a64;

/// Schema version this library writes and reads.
///
/// Version 6: the orientation pair divided by the local magnitude plus a
/// constant, the magnitude channel zero ([`crate::imagery::normalize_pair`];
/// version 5's orientation images no longer match a query's). Version 5:
/// the orientation channels of the square root of the gradient
/// magnitude ([`crate::imagery::orientation_channels`]; version 4's held
/// the magnitude itself, so its orientation images no longer match a
/// query's). Version 4: the orientation image in 8 bits per channel (version 3
/// stored it as f32, 12·M² bytes), blob checksums over 8-byte words. Version 3: resolution-independent
/// references (the fine image at a fixed number of samples per structural
/// pixel, 8-bit, read on first use; no stored window features). Version 2 stored the reference at the map's
/// own resolution (f32) and the centred window's features; version 1 had
/// equal-weight placeholder profiles. Older bases are refused with a
/// rebuild hint.
pub const SCHEMA_VERSION: i64 = 6;

/// The tables every base has.
pub const TABLES: [&str; 4] = ["meta", "checkpoints", "images", "scales"];

/// One checkpoint of a base with its reference data.
#[derive(Clone, Debug)]
pub struct ReferenceCheckpoint {
    /// Where it is on the route.
    pub checkpoint: Checkpoint,
    /// M×M structural image of the checkpoint's ground (N-scale pixels).
    pub structural: GrayImage,
    /// Its orientation image (M × 3M, the three channels stacked), when
    /// the base uses that representation: the values the base file stores
    /// (8-bit per channel, decoded).
    pub orientation: Option<GrayImage>,
    /// Adequacy profile of this checkpoint (JSON text; see [`Profile`]).
    pub profile: String,
    /// The fine image, once built or read ([`ReferenceBase::fine`]).
    fine: OnceLock<Arc<FineImage>>,
}

impl ReferenceCheckpoint {
    /// A checkpoint with its fine image in memory; its orientation image
    /// quantised as the base file stores it, so a written base reads back
    /// equal.
    pub fn new(
        checkpoint: Checkpoint,
        structural: GrayImage,
        orientation: Option<GrayImage>,
        fine: FineImage,
        profile: String,
    ) -> Self {
        let slot = OnceLock::new();
        let _ = slot.set(Arc::new(fine));
        ReferenceCheckpoint {
            checkpoint,
            structural,
            orientation: orientation.map(orient::snap),
            profile,
            fine: slot,
        }
    }

    fn unloaded(
        checkpoint: Checkpoint,
        structural: GrayImage,
        orientation: Option<GrayImage>,
        profile: String,
    ) -> Self {
        ReferenceCheckpoint {
            checkpoint,
            structural,
            orientation,
            profile,
            fine: OnceLock::new(),
        }
    }

    /// The fine image if it is in memory (built, or read by
    /// [`ReferenceBase::fine`]).
    pub fn fine_loaded(&self) -> Option<&FineImage> {
        self.fine.get().map(|f| &**f)
    }
}

/// Where the fine images of an opened base are read from on first use.
#[derive(Clone)]
struct BlobSource {
    path: std::path::PathBuf,
    conn: Arc<Mutex<rusqlite::Connection>>,
}

impl std::fmt::Debug for BlobSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "BlobSource({})", self.path.display())
    }
}

/// A reference base in memory.
#[derive(Clone, Debug)]
pub struct ReferenceBase {
    /// What it was built with.
    pub params: BaseParams,
    /// The checkpoints in route order.
    pub checkpoints: Vec<ReferenceCheckpoint>,
    /// Per-member distance scale (median distance between the centred
    /// windows of different checkpoints), dividing D_k before eq. (5).
    pub scales: PerMember<f64>,
    /// Global adequacy profile (JSON text).
    pub global_profile: String,
    /// The reliability threshold calibrated on decoys of the map
    /// ([`Calibration`]); `None` when the base was built without decoys.
    pub calibration: Option<Calibration>,
    /// The open file, for the fine images not yet read.
    source: Option<BlobSource>,
}

impl PartialEq for ReferenceBase {
    /// Equal parameters, scales, profiles, checkpoints and structural
    /// images, and equal fine images where both sides have them in memory
    /// (call [`ReferenceBase::load_all`] first to compare everything).
    fn eq(&self, other: &Self) -> bool {
        self.params == other.params
            && self.scales == other.scales
            && self.global_profile == other.global_profile
            && self.calibration == other.calibration
            && self.checkpoints.len() == other.checkpoints.len()
            && self
                .checkpoints
                .iter()
                .zip(&other.checkpoints)
                .all(|(a, b)| {
                    a.checkpoint == b.checkpoint
                        && a.structural == b.structural
                        && a.orientation == b.orientation
                        && a.profile == b.profile
                        && match (a.fine_loaded(), b.fine_loaded()) {
                            (Some(x), Some(y)) => x == y,
                            _ => true,
                        }
                })
    }
}

impl ReferenceBase {
    /// The global profile, parsed.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when it is not a profile.
    pub fn global(&self) -> Result<Profile> {
        Profile::from_json(&self.global_profile)
    }

    /// Each checkpoint's own profile, parsed, in checkpoint order.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when one is not a profile.
    pub fn profiles(&self) -> Result<Vec<Profile>> {
        self.checkpoints
            .iter()
            .map(|c| Profile::from_json(&c.profile))
            .collect()
    }

    /// The fine image of checkpoint `index`: from memory, or read from the
    /// base file and checked on first use (then kept).
    ///
    /// # Errors
    /// [`Error::BaseCorrupt`] for a missing blob, a checksum mismatch or a
    /// wrong size; [`Error::InvalidParameter`] for an index out of range.
    pub fn fine(&self, index: usize) -> Result<&FineImage> {
        let rc = self.checkpoints.get(index).ok_or_else(|| {
            Error::invalid(
                "checkpoint index",
                index,
                format!("the base has {} checkpoints", self.checkpoints.len()),
            )
        })?;
        if let Some(f) = rc.fine.get() {
            return Ok(f);
        }
        let source = self.source.as_ref().ok_or_else(|| {
            Error::invalid("checkpoint", index, "has no fine image and no base file")
        })?;
        let side = self.params.fine_px();
        let fine = {
            let conn = source.conn.lock().map_err(|_| Error::BaseCorrupt {
                path: source.path.clone(),
                message: "the base file's connection was poisoned by a panic".into(),
            })?;
            store::read_fine(&conn, &source.path, rc.checkpoint.seq, side)?
        };
        Ok(rc.fine.get_or_init(|| Arc::new(fine)))
    }

    /// Reads every fine image not yet in memory (checking each).
    ///
    /// # Errors
    /// As [`ReferenceBase::fine`].
    pub fn load_all(&self) -> Result<()> {
        for i in 0..self.checkpoints.len() {
            self.fine(i)?;
        }
        Ok(())
    }
}
