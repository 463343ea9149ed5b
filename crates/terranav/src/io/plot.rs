//! PNG charts: line charts of signals and distance sequences, bar charts of
//! scores. Drawn with plotters into memory, encoded as PNG and written
//! atomically; the font (DejaVu Sans, Bitstream Vera licence, see
//! `assets/DejaVuSans-LICENSE.txt`) is embedded, so no system fonts are needed.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

use crate::error::{Error, Result};

const WIDTH: u32 = 1000;
const HEIGHT: u32 = 600;
const FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// One named line of a [`LineChart`].
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend label.
    pub name: String,
    /// (x, y) points, drawn in order.
    pub points: Vec<(f64, f64)>,
}

/// A line chart: several series against one x axis.
#[derive(Clone, Debug, PartialEq)]
pub struct LineChart {
    /// Title above the plot.
    pub title: String,
    /// Label of the x axis (with units).
    pub x_label: String,
    /// Label of the y axis (with units).
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is valid; a failure would only remove the labels.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Range of finite values, widened when degenerate.
fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return None;
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        lo.abs().max(1.0) * 0.05
    };
    Some((lo - pad, hi + pad))
}

fn encode_png(path: &Path, buffer: Vec<u8>) -> Result<()> {
    let img = image::RgbImage::from_raw(WIDTH, HEIGHT, buffer)
        .ok_or_else(|| plot_error(path, "buffer size"))?;
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| plot_error(path, e))?;
    super::write_atomic(path, &png)
}

/// Draws `chart` as a PNG at `path` (1000×600).
///
/// # Errors
/// [`Error::Plot`] when there is nothing finite to draw or drawing fails,
/// [`Error::Io`] when the file cannot be written (no partial file is left).
pub fn line_chart(path: &Path, chart: &LineChart) -> Result<()> {
    register_font();
    let all = || chart.series.iter().flat_map(|s| s.points.iter());
    let (x0, x1) =
        finite_range(all().map(|p| p.0)).ok_or_else(|| plot_error(path, "no finite points"))?;
    let (y0, y1) =
        finite_range(all().map(|p| p.1)).ok_or_else(|| plot_error(path, "no finite points"))?;
    let mut buffer = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
        let mut ctx = ChartBuilder::on(&root)
            .caption(&chart.title, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| plot_error(path, e))?;
        ctx.configure_mesh()
            .x_desc(&chart.x_label)
            .y_desc(&chart.y_label)
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|e| plot_error(path, e))?;
        for (i, series) in chart.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let points = series
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite());
            // Thick polylines get miter spikes at sharp turns: dense series
            // (signals) are drawn one pixel wide.
            let width = if series.points.len() > 200 { 1 } else { 2 };
            let drawn = ctx
                .draw_series(LineSeries::new(points.clone(), color.stroke_width(width)))
                .map_err(|e| plot_error(path, e))?;
            if !series.name.is_empty() {
                drawn.label(&series.name).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                });
            }
            if series.points.len() <= 40 {
                ctx.draw_series(points.map(|p| Circle::new(p, 3, color.filled())))
                    .map_err(|e| plot_error(path, e))?;
            }
        }
        if chart.series.iter().any(|s| !s.name.is_empty()) {
            ctx.configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 15))
                .draw()
                .map_err(|e| plot_error(path, e))?;
        }
        root.present().map_err(|e| plot_error(path, e))?;
    }
    encode_png(path, buffer)
}

/// Draws a bar chart of labelled values as a PNG at `path` (1000×600).
///
/// # Errors
/// As [`line_chart`].
pub fn bar_chart(path: &Path, title: &str, y_label: &str, bars: &[(String, f64)]) -> Result<()> {
    register_font();
    let (_, y1) = finite_range(bars.iter().map(|b| b.1).chain([0.0]))
        .ok_or_else(|| plot_error(path, "no finite values"))?;
    let n = bars.len().max(1) as i32;
    let mut buffer = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
        let mut ctx = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d((0..n).into_segmented(), 0.0..y1)
            .map_err(|e| plot_error(path, e))?;
        let labels: Vec<String> = bars.iter().map(|b| b.0.clone()).collect();
        ctx.configure_mesh()
            .disable_x_mesh()
            .y_desc(y_label)
            .x_labels(bars.len())
            .x_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) => labels.get(*i as usize).cloned().unwrap_or_default(),
                _ => String::new(),
            })
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|e| plot_error(path, e))?;
        ctx.draw_series(
            bars.iter()
                .enumerate()
                .filter(|(_, b)| b.1.is_finite())
                .map(|(i, b)| {
                    let color = PALETTE[i % PALETTE.len()];
                    Rectangle::new(
                        [
                            (SegmentValue::Exact(i as i32), 0.0),
                            (SegmentValue::Exact(i as i32 + 1), b.1),
                        ],
                        color.filled(),
                    )
                }),
        )
        .map_err(|e| plot_error(path, e))?;
        root.present().map_err(|e| plot_error(path, e))?;
    }
    encode_png(path, buffer)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("terranav-plot-{}-{name}", std::process::id()))
    }

    #[test]
    fn line_chart_writes_a_png_of_the_stated_size() {
        let path = temp("line.png");
        let chart = LineChart {
            title: "S(t)".into(),
            x_label: "t".into(),
            y_label: "S".into(),
            series: vec![Series {
                name: "a".into(),
                points: (0..100).map(|i| (i as f64, (i as f64).sin())).collect(),
            }],
        };
        line_chart(&path, &chart).unwrap();
        let img = image::open(&path).unwrap();
        assert_eq!((img.width(), img.height()), (WIDTH, HEIGHT));
        // Not blank: the line is drawn in the first palette colour.
        let rgb = img.to_rgb8();
        assert!(rgb.pixels().any(|p| p.0 == [31, 119, 180]));
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn bar_chart_writes_a_png() {
        let path = temp("bar.png");
        bar_chart(&path, "Φ", "Φ_k", &[("AM".into(), 0.2), ("FT".into(), 0.1)]).unwrap();
        assert!(image::open(&path).is_ok());
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn a_chart_with_nothing_finite_is_an_error_and_writes_nothing() {
        let path = temp("empty.png");
        let chart = LineChart {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            series: vec![Series {
                name: String::new(),
                points: vec![(f64::NAN, 1.0)],
            }],
        };
        assert!(matches!(line_chart(&path, &chart), Err(Error::Plot { .. })));
        assert!(!path.exists());
    }
}
