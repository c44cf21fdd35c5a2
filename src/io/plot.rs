//! PNG line plots (plotters, bitmap backend) for stress paths, RAI over time
//! (log scale), volumetric strain, load–displacement and convergence curves.
//!
//! No system font is needed: DejaVu Sans (Bitstream Vera licence, from
//! Debian's `fonts-dejavu-core`, see `assets/fonts/`) is embedded in the
//! binary and registered as plotters' `sans-serif` family on first use.
//!
//! Points that cannot be drawn — NaN or infinite coordinates, and y ≤ 0 on a
//! log axis — are skipped; a series is broken into separate line pieces at
//! such points rather than bridged. An empty plot still gets its axes,
//! labels and the note "no data".

use super::atomic::{commit_temporary, temporary_path};
use super::error::{IoError, Result};
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;
use std::path::Path;
use std::sync::Once;

/// Default image size in pixels (width, height).
pub const PLOT_SIZE: (u32, u32) = (1024, 768);

static FONT_DATA: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Tableau-10 colours: distinct, colour-blind-friendly.
const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The colour of series number `k` (cycles after 10).
pub fn series_color(k: usize) -> (u8, u8, u8) {
    let c = COLORS[k % COLORS.len()];
    (c.0, c.1, c.2)
}

/// A named curve: (x, y) points in drawing order.
pub type Series<'a> = (&'a str, &'a [(f64, f64)]);

/// The content of a line plot.
#[derive(Debug, Clone, Copy)]
pub struct LinePlot<'a> {
    /// Title above the chart.
    pub title: &'a str,
    /// x-axis label, with units, e.g. "time (s)".
    pub x_label: &'a str,
    /// y-axis label, with units, e.g. "q (Pa)".
    pub y_label: &'a str,
    /// The curves, each drawn in its own colour and listed in the legend.
    pub series: &'a [Series<'a>],
    /// Logarithmic y axis (non-positive y skipped).
    pub log_y: bool,
}

/// Write a PNG line plot to `path` (atomically: a temporary `.png`, then
/// rename), size [`PLOT_SIZE`].
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
    log_y: bool,
) -> Result<()> {
    let plot = LinePlot {
        title,
        x_label,
        y_label,
        series,
        log_y,
    };
    let tmp = temporary_path(path, true);
    let drawn = {
        let root = BitMapBackend::new(&tmp, PLOT_SIZE).into_drawing_area();
        draw(&root, &plot).and_then(|()| root.present().map_err(|e| e.to_string()))
    };
    if let Err(message) = drawn {
        let _ = std::fs::remove_file(&tmp);
        return Err(IoError::invalid(
            path,
            format!("cannot draw plot: {message}"),
        ));
    }
    commit_temporary(&tmp, path)
}

/// Render the plot into an RGB buffer (3 bytes per pixel, row-major) of the
/// given size instead of a file; used to inspect what was drawn.
pub fn render_rgb(plot: &LinePlot<'_>, (width, height): (u32, u32)) -> Result<Vec<u8>> {
    let mut buffer = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (width, height)).into_drawing_area();
        draw(&root, plot)
            .and_then(|()| root.present().map_err(|e| e.to_string()))
            .map_err(|m| IoError::invalid("<buffer>", format!("cannot draw plot: {m}")))?;
    }
    Ok(buffer)
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is a valid TrueType file; if registration ever
        // failed, drawing text reports the error instead of panicking here.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT_DATA);
    });
}

/// True when (x, y) can be drawn on the chosen axes.
fn drawable(&(x, y): &(f64, f64), log_y: bool) -> bool {
    x.is_finite() && y.is_finite() && (!log_y || y > 0.0)
}

/// The data range of the drawable points, widened when degenerate; for a
/// log axis the range is in y itself (positive).
fn axis_ranges(plot: &LinePlot<'_>) -> Option<(Range<f64>, Range<f64>)> {
    let mut points = plot
        .series
        .iter()
        .flat_map(|(_, pts)| pts.iter())
        .filter(|p| drawable(p, plot.log_y))
        .peekable();
    points.peek()?;
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in points {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let (x0, x1) = widen(x0, x1, false);
    let (y0, y1) = widen(y0, y1, plot.log_y);
    Some((x0..x1, y0..y1))
}

/// Add a 5 % margin (a factor on a log axis) and open up a zero-width range.
fn widen(lo: f64, hi: f64, log: bool) -> (f64, f64) {
    if log {
        let (lo, hi) = if hi > lo {
            (lo, hi)
        } else {
            (lo / 10.0, hi * 10.0)
        };
        let pad = (hi / lo).powf(0.05);
        (lo / pad, hi * pad)
    } else {
        let span = hi - lo;
        let pad = if span > 0.0 {
            0.05 * span
        } else {
            0.5 * lo.abs().max(1.0)
        };
        (lo - pad, hi + pad)
    }
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    plot: &LinePlot<'_>,
) -> std::result::Result<(), String> {
    register_font();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    match axis_ranges(plot) {
        None if plot.log_y => {
            let y = (1.0..10.0).log_scale();
            draw_chart(root, plot, 0.0..1.0, y, TickFormat::PerValue, false)
        }
        None => draw_chart(root, plot, 0.0..1.0, 0.0..1.0, TickFormat::Fixed(1), false),
        Some((x, y)) if plot.log_y => {
            draw_chart(root, plot, x, y.log_scale(), TickFormat::PerValue, true)
        }
        Some((x, y)) => {
            let ticks = TickFormat::for_range(y.start, y.end);
            draw_chart(root, plot, x, y, ticks, true)
        }
    }
}

fn draw_chart<DB, Y>(
    root: &DrawingArea<DB, Shift>,
    plot: &LinePlot<'_>,
    x_range: Range<f64>,
    y_range: Y,
    y_ticks: TickFormat,
    has_data: bool,
) -> std::result::Result<(), String>
where
    DB: DrawingBackend,
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let x_ticks = TickFormat::for_range(x_range.start, x_range.end);
    let mut chart = ChartBuilder::on(root)
        .caption(plot.title, ("sans-serif", 30))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(100)
        .build_cartesian_2d(x_range, y_range)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(plot.x_label)
        .y_desc(plot.y_label)
        .axis_desc_style(("sans-serif", 22))
        .label_style(("sans-serif", 16))
        .x_label_formatter(&|v| x_ticks.format(*v))
        .y_label_formatter(&|v| y_ticks.format(*v))
        .draw()
        .map_err(err)?;
    if !has_data {
        let (w, h) = root.dim_in_pixel();
        root.draw(&Text::new(
            "no data",
            (w as i32 / 2 - 40, h as i32 / 2),
            ("sans-serif", 24),
        ))
        .map_err(err)?;
        return Ok(());
    }
    for (k, (name, points)) in plot.series.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        let style = ShapeStyle::from(color).stroke_width(2);
        let mut labelled = false;
        for piece in points.split(|p| !drawable(p, plot.log_y)) {
            if piece.is_empty() {
                continue;
            }
            let drawn = chart
                .draw_series(LineSeries::new(piece.iter().copied(), style))
                .map_err(err)?;
            if !labelled {
                drawn
                    .label(*name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
                labelled = true;
            }
        }
    }
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 18))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// How the ticks of one axis are written: one style for the whole axis.
#[derive(Debug, Clone, Copy)]
enum TickFormat {
    /// Plain decimals with this many digits after the point.
    Fixed(usize),
    /// Scientific with this many decimals in the mantissa.
    Scientific(usize),
    /// Each value on its own (log axes span decades).
    PerValue,
}

impl TickFormat {
    /// Plain decimals when the axis magnitude is moderate (1e-2 ≤ max|v| <
    /// 1e5), else scientific; in both cases enough digits to resolve a tenth
    /// of the span, so neighbouring ticks never print the same text.
    fn for_range(lo: f64, hi: f64) -> Self {
        let magnitude = lo.abs().max(hi.abs());
        let span = (hi - lo).abs().max(f64::MIN_POSITIVE);
        let resolution = (span / 10.0).log10().floor();
        if (1e-2..1e5).contains(&magnitude) {
            Self::Fixed((-resolution).clamp(0.0, 6.0) as usize)
        } else {
            let exponent = magnitude.max(f64::MIN_POSITIVE).log10().floor();
            Self::Scientific((exponent - resolution).clamp(1.0, 8.0) as usize)
        }
    }

    fn format(self, v: f64) -> String {
        match self {
            Self::Fixed(digits) => trim_zeros(format!("{v:.digits$}")),
            Self::Scientific(_) if v == 0.0 => "0".to_owned(),
            Self::Scientific(digits) => format!("{v:.digits$e}"),
            Self::PerValue => {
                let a = v.abs();
                if (1e-3..1e5).contains(&a) {
                    trim_zeros(format!("{v:.4}"))
                } else {
                    format!("{v:.1e}")
                }
            }
        }
    }
}

/// "0.2500" → "0.25", "3.000" → "3".
fn trim_zeros(s: String) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}
