//! Batch localisation: the base opened once, one row per frame in input
//! order — independently (optionally gated by --near), or sequentially with
//! the [`Localizer`] (paper §3.6) — as JSON lines or an atomically written
//! CSV, with a progress bar on a terminal and a one-line summary.

use std::io::IsTerminal;
use std::time::Instant;

use anyhow::bail;
use serde::Serialize;
use terranav::ViewGeometry;
use terranav::io::base::ReferenceBase;
use terranav::localization::{Fix, Localizer, LocalizerOptions, Recognizer};

use super::inputs::{self, Item, Pose};
use super::{Args, near_gate, search_options};
use crate::out::outln;

/// The columns of a row, in order (CSV header and JSON keys).
pub const COLUMNS: [&str; 11] = [
    "image",
    "seq",
    "reliability",
    "accepted",
    "x_m",
    "y_m",
    "heading_correction_deg",
    "scale_correction",
    "error_m",
    "time_ms",
    "status",
];

/// One frame's result. Fields without a value are empty in the CSV and
/// `null` in JSON.
#[derive(Clone, Debug, Serialize)]
struct Row {
    /// The image file.
    image: String,
    /// Sequence number of P* (eq. 7).
    seq: Option<usize>,
    /// κ of the recognition.
    reliability: Option<f64>,
    /// κ ≥ --min-reliability.
    accepted: Option<bool>,
    /// Fix, local metres east.
    x_m: Option<f64>,
    /// Fix, local metres north.
    y_m: Option<f64>,
    /// Heading correction of the pose search, degrees (see
    /// [`pose_correction`]).
    heading_correction_deg: Option<f64>,
    /// Scale correction of the pose search (see [`pose_correction`]).
    scale_correction: Option<f64>,
    /// Distance of the fix from the true position of --poses, metres.
    error_m: Option<f64>,
    /// Localisation alone (query preparation, search, metric fix; not the
    /// file's decoding), milliseconds.
    time_ms: Option<f64>,
    /// `ok`, or why the frame has no fix.
    status: String,
}

impl Row {
    fn failed(image: String, status: String) -> Row {
        Row {
            image,
            seq: None,
            reliability: None,
            accepted: None,
            x_m: None,
            y_m: None,
            heading_correction_deg: None,
            scale_correction: None,
            error_m: None,
            time_ms: None,
            status,
        }
    }

    fn fixed(image: String, fix: &Fix, pose: &Pose, time_ms: f64, status: String) -> Row {
        let (heading_correction_deg, scale_correction) = pose_correction(fix);
        Row {
            image,
            seq: Some(fix.seq),
            reliability: Some(fix.reliability),
            accepted: Some(fix.accepted),
            x_m: Some(fix.x_m),
            y_m: Some(fix.y_m),
            heading_correction_deg,
            scale_correction,
            error_m: pose.truth_m.map(|(x, y)| (fix.x_m - x).hypot(fix.y_m - y)),
            time_ms: Some(time_ms),
            status,
        }
    }

    /// The row as CSV fields (RFC 4180 quoting where needed).
    fn csv_line(&self) -> String {
        let num =
            |v: Option<f64>, digits: usize| v.map_or(String::new(), |v| format!("{v:.digits$}"));
        [
            csv_field(&self.image),
            self.seq.map_or(String::new(), |s| s.to_string()),
            num(self.reliability, 4),
            self.accepted.map_or(String::new(), |a| a.to_string()),
            num(self.x_m, 3),
            num(self.y_m, 3),
            num(self.heading_correction_deg, 3),
            num(self.scale_correction, 5),
            num(self.error_m, 3),
            num(self.time_ms, 3),
            csv_field(&self.status),
        ]
        .join(",")
    }
}

/// The heading and scale corrections of a fix: empty where the search did
/// not estimate them (σ = 0 given for that axis).
fn pose_correction(fix: &Fix) -> (Option<f64>, Option<f64>) {
    (
        fix.heading_sigma_deg.map(|_| fix.heading_correction_deg),
        fix.scale_sigma.map(|_| fix.scale_correction),
    )
}

fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// How frames are localised: each on its own (among a fixed gate), or in
/// sequence by the [`Localizer`].
enum Search {
    Independent {
        recognizer: Recognizer,
        among: Vec<usize>,
    },
    Sequential(Localizer),
}

/// Runs a batch.
pub fn run(args: &Args) -> anyhow::Result<()> {
    if args.ncc {
        bail!("--ncc is for one FRAME (it prints the baseline next to the fix)");
    }
    let items = inputs::resolve(args)?;
    if let Some(csv) = &args.csv {
        let dir = match csv.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => std::path::Path::new("."),
        };
        if !dir.is_dir() {
            bail!("--csv {}: no folder {}", csv.display(), dir.display());
        }
    }
    let mut search = open(args)?;
    let json_lines = args.csv.is_none() || args.json;
    let bar = progress_bar(items.len());
    let mut rows = Vec::with_capacity(items.len());
    let mut resampled = 0usize;
    for item in &items {
        let (row, was_resampled) = localise(args, &mut search, item)?;
        resampled += usize::from(was_resampled);
        if json_lines {
            outln!("{}", serde_json::to_string(&row)?)?;
        }
        rows.push(row);
        bar.inc(1);
    }
    bar.finish_and_clear();
    if let Some(csv) = &args.csv {
        let mut text = COLUMNS.join(",");
        text.push('\n');
        for r in &rows {
            text.push_str(&r.csv_line());
            text.push('\n');
        }
        terranav::io::write_atomic(csv, text.as_bytes())?;
    }
    if resampled > 0 {
        let p = &search.recognizer().base().params;
        eprintln!(
            "terranav: note: {resampled} frame(s) of another size were resampled to the base's {}×{} px",
            p.frame_width_px, p.frame_height_px
        );
    }
    eprintln!("{}", summary(&rows));
    Ok(())
}

impl Search {
    fn recognizer(&self) -> &Recognizer {
        match self {
            Search::Independent { recognizer, .. } => recognizer,
            Search::Sequential(l) => l.recognizer(),
        }
    }
}

/// Opens the base once and prepares the search.
fn open(args: &Args) -> anyhow::Result<Search> {
    let base = ReferenceBase::open(&args.base, None)?;
    if args.sequential {
        let options = search_options(args, &base)?;
        let recognizer = Recognizer::new(base, options)?;
        return Ok(Search::Sequential(Localizer::new(
            recognizer,
            LocalizerOptions::default(),
        )));
    }
    let among = near_gate(args, &base)?;
    let options = search_options(args, &base)?;
    Ok(Search::Independent {
        recognizer: Recognizer::new(base, options)?,
        among,
    })
}

/// One frame's row, and whether it was resampled. Errors only for what ends
/// the batch (the base cannot be reopened); a frame's own failure is its
/// row's status.
fn localise(args: &Args, search: &mut Search, item: &Item) -> anyhow::Result<(Row, bool)> {
    let image = item.image.display().to_string();
    if let Some(m) = &item.missing {
        return Ok((Row::failed(image, m.clone()), false));
    }
    let options = super::frame_options(&args.band, search.recognizer().base());
    let frame = match terranav::io::frame::read_gray_with(&item.image, &options) {
        Ok(f) => f,
        Err(e) => return Ok((Row::failed(image, format!("unreadable: {e}")), false)),
    };
    let mut status = "ok".to_string();
    if let Search::Sequential(l) = search
        && l.gate().is_empty()
    {
        // The gate of the last fixes holds no checkpoint (the predicted
        // position left the route): start again from every checkpoint.
        let base = ReferenceBase::open(&args.base, None)?;
        let options = search_options(args, &base)?;
        *l = Localizer::new(Recognizer::new(base, options)?, LocalizerOptions::default());
        status = "ok (sequential gate was empty: restarted over every checkpoint)".into();
    }
    let hfov = search.recognizer().base().params.hfov_deg;
    let view = ViewGeometry::level(item.pose.heading_deg, item.pose.altitude_m, hfov);
    let started = Instant::now();
    let q = match search.recognizer().query(&frame, &view) {
        Ok(q) => q,
        Err(e @ terranav::Error::FlatTerrain { .. }) => {
            return Ok((Row::failed(image, e.to_string()), false));
        }
        Err(e) => return Ok((Row::failed(image, format!("failed: {e}")), false)),
    };
    let located = match search {
        Search::Independent { recognizer, among } => recognizer.locate_among(&q, among),
        Search::Sequential(l) => l.step(&q),
    };
    let time_ms = started.elapsed().as_secs_f64() * 1e3;
    let row = match located {
        Ok((fix, _)) => Row::fixed(image, &fix, &item.pose, time_ms, status),
        Err(e) => Row::failed(image, format!("failed: {e}")),
    };
    Ok((row, q.resampled_from.is_some()))
}

/// A progress bar on stderr when it is a terminal, else a hidden one.
fn progress_bar(len: usize) -> indicatif::ProgressBar {
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("locating [{bar:40}] {pos}/{len} frames ({eta})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// `locate: N frames, A accepted, R rejected, F failed, median time_ms T`.
fn summary(rows: &[Row]) -> String {
    let accepted = rows.iter().filter(|r| r.accepted == Some(true)).count();
    let rejected = rows.iter().filter(|r| r.accepted == Some(false)).count();
    let failed = rows.len() - accepted - rejected;
    let times: Vec<f64> = rows.iter().filter_map(|r| r.time_ms).collect();
    let median = if times.is_empty() {
        "-".to_string()
    } else {
        format!("{:.2}", terranav::recognition::median(&times))
    };
    format!(
        "locate: {} frames, {accepted} accepted, {rejected} rejected, {failed} failed, median time_ms {median}",
        rows.len()
    )
}

#[cfg(test)]
mod tests {
    use super::{COLUMNS, Row, csv_field};

    #[test]
    fn a_row_has_one_csv_field_per_column_and_quotes_commas() {
        let r = Row::failed("a,b.png".into(), "unreadable: \"x\", y".into());
        let line = r.csv_line();
        assert_eq!(line, "\"a,b.png\",,,,,,,,,,\"unreadable: \"\"x\"\", y\"");
        assert_eq!(line.matches(",,").count(), 5);
        assert_eq!(COLUMNS.len(), 11);
        assert_eq!(csv_field("plain"), "plain");
    }
}
