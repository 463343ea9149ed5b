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
    encode_png_sized(path, (WIDTH, HEIGHT), buffer)
}

/// Encodes an RGB `buffer` of `size` pixels as PNG and writes it atomically.
fn encode_png_sized(path: &Path, size: (u32, u32), buffer: Vec<u8>) -> Result<()> {
    let img = image::RgbImage::from_raw(size.0, size.1, buffer)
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

/// One layer of a [`trajectory_map`]: a polyline or points in local
/// metres, with a legend label and an RGB colour.
#[derive(Clone, Debug, PartialEq)]
pub struct MapLayer {
    /// Legend label.
    pub name: String,
    /// Local (x east, y north) metres.
    pub points: Vec<(f64, f64)>,
    /// RGB colour.
    pub color: (u8, u8, u8),
    /// Line width or point radius, pixels.
    pub size: u32,
    /// `true`: a polyline; `false`: points.
    pub is_line: bool,
}

impl MapLayer {
    /// A polyline layer.
    pub fn line(name: &str, points: Vec<(f64, f64)>, color: (u8, u8, u8), width: u32) -> Self {
        MapLayer {
            name: name.to_string(),
            points,
            color,
            size: width,
            is_line: true,
        }
    }

    /// A points layer.
    pub fn points(name: &str, points: Vec<(f64, f64)>, color: (u8, u8, u8), radius: u32) -> Self {
        MapLayer {
            name: name.to_string(),
            points,
            color,
            size: radius,
            is_line: false,
        }
    }
}

/// Side of a [`trajectory_map`] PNG, pixels.
pub const MAP_PLOT_PX: u32 = 900;

/// Draws `map` (grey, local metres on the axes, x east, y north) with the
/// `layers` on top, clipped to the map, as a 900×900 PNG at `path`.
///
/// # Errors
/// [`Error::Plot`] when drawing fails, [`Error::Io`] when the file cannot
/// be written (no partial file is left).
pub fn trajectory_map(
    path: &Path,
    map: &crate::io::map::Map,
    title: &str,
    layers: &[MapLayer],
) -> Result<()> {
    register_font();
    let [x0, y0, x1, y1] = map.bounds_m();
    let side = MAP_PLOT_PX;
    let mut buffer = vec![0u8; (side * side * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (side, side)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
        let mut ctx = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| plot_error(path, e))?;
        ctx.configure_mesh()
            .x_desc("x east, m")
            .y_desc("y north, m")
            .disable_mesh()
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| plot_error(path, e))?;
        // The map in cells of k×k pixels (point-sampled), about 300 across.
        let (w, h) = (map.width(), map.height());
        let (preview, k) = map.preview(300)?;
        // Linear stretch between the 2nd and 98th percentiles of the grey
        // levels (the orthophotos are dark): of every k-th pixel, or of the
        // cells for a map too large to read whole.
        let mut sample: Vec<f32> = if w * h <= 1 << 24 {
            map.to_image()?
                .pixels()
                .iter()
                .step_by(k)
                .copied()
                .collect()
        } else {
            preview.pixels().to_vec()
        };
        sample.sort_by(f32::total_cmp);
        let at = |q: f64| sample[((sample.len() - 1) as f64 * q) as usize];
        let (lo, hi) = (at(0.02), at(0.98));
        let span = if hi > lo { hi - lo } else { 1.0 };
        let mut cells = Vec::new();
        for row in (0..h).step_by(k) {
            for col in (0..w).step_by(k) {
                let cell = preview.get(col / k, row / k);
                let v = (((cell - lo) / span).clamp(0.0, 1.0) * 255.0) as u8;
                let (ax, ay) = map.local_from_pixel(col as f64 - 0.5, row as f64 - 0.5);
                let (bx, by) = map.local_from_pixel((col + k) as f64 - 0.5, (row + k) as f64 - 0.5);
                cells.push(Rectangle::new(
                    [(ax, ay), (bx, by)],
                    RGBColor(v, v, v).mix(0.85).filled(),
                ));
            }
        }
        ctx.draw_series(cells).map_err(|e| plot_error(path, e))?;
        let inside = |p: &(f64, f64)| {
            p.0.is_finite() && p.1.is_finite() && p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1
        };
        for layer in layers {
            let color = RGBColor(layer.color.0, layer.color.1, layer.color.2);
            let size = layer.size;
            let drawn = if layer.is_line {
                // Split the polyline where it leaves the map.
                let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
                for p in &layer.points {
                    if inside(p) {
                        if let Some(r) = runs.last_mut() {
                            r.push(*p);
                        }
                    } else if runs.last().is_some_and(|r| !r.is_empty()) {
                        runs.push(Vec::new());
                    }
                }
                let mut last = None;
                for r in runs.into_iter().filter(|r| r.len() >= 2) {
                    last = Some(
                        ctx.draw_series(LineSeries::new(r, color.stroke_width(size)))
                            .map_err(|e| plot_error(path, e))?,
                    );
                }
                last
            } else {
                Some(
                    ctx.draw_series(
                        layer
                            .points
                            .iter()
                            .filter(|p| inside(p))
                            .map(|p| Circle::new(*p, size, color.filled())),
                    )
                    .map_err(|e| plot_error(path, e))?,
                )
            };
            if let Some(d) = drawn
                && !layer.name.is_empty()
            {
                d.label(&layer.name).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                });
            }
        }
        ctx.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| plot_error(path, e))?;
        root.present().map_err(|e| plot_error(path, e))?;
    }
    encode_png_sized(path, (side, side), buffer)
}

/// Draws named point sets (x, y) as a scatter chart PNG at `path`
/// (1000×600); empty sets are skipped.
///
/// # Errors
/// As [`line_chart`].
pub fn scatter_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    sets: &[(String, Vec<(f64, f64)>)],
) -> Result<()> {
    register_font();
    let all = || sets.iter().flat_map(|s| s.1.iter());
    let (x0, x1) =
        finite_range(all().map(|p| p.0)).ok_or_else(|| plot_error(path, "no finite points"))?;
    let (y0, y1) = finite_range(all().map(|p| p.1).chain([0.0, 1.0]))
        .ok_or_else(|| plot_error(path, "no finite points"))?;
    let mut buffer = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
        let mut ctx = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| plot_error(path, e))?;
        ctx.configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|e| plot_error(path, e))?;
        for (i, (name, points)) in sets.iter().enumerate() {
            if points.is_empty() {
                continue;
            }
            let color = PALETTE[i % PALETTE.len()];
            ctx.draw_series(
                points
                    .iter()
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .map(|p| Circle::new(*p, 3, color.filled())),
            )
            .map_err(|e| plot_error(path, e))?
            .label(name)
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
        }
        ctx.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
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
