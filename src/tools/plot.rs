//! The Pareto plot of a sweep (plotters): max abs error (log) against GPU time, every
//! configuration a point with its time's spread over the repeats as a bar, the
//! Pareto-optimal ones joined and labelled, the default marked, and half an 8-bit step
//! (1/510) drawn for reference; with `max_error` [`Mark`]s, each `E` as a horizontal line
//! and the configuration its plan chose ringed and labelled. Written as SVG and PNG. It takes plain [`Point`]s, so any
//! error-against-time measurement can be drawn with it.
//!
//! The time axis spans the points (never from 0), log where they differ by more than a
//! decade; every tick label of an axis has the same number of decimals; the legend sits in a
//! strip right of the chart, where it cannot cover a label.
//!
//! plotters lays text out with a TrueType font it is given (its `ab_glyph` backend needs no
//! system library): DejaVuSans from the Debian package fonts-dejavu-core (installed by
//! `.ci/install-deps`), or the file named by `DEFERRED_PHONG_FONT`.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::metrics::Spread;

const SIZE: (u32, u32) = (1120, 640);
/// Width of the legend strip right of the chart.
const LEGEND_WIDTH: u32 = 200;
const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// Register a font for plotters once per process; the error says what to install.
pub(crate) fn font() -> std::result::Result<(), String> {
    static FONT: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let env = std::env::var("DEFERRED_PHONG_FONT").ok();
        let candidates: Vec<String> = env
            .into_iter()
            .chain(FONT_PATHS.iter().map(|s| s.to_string()))
            .collect();
        for path in &candidates {
            if let Ok(bytes) = std::fs::read(path) {
                // plotters keeps fonts for the life of the process.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return Ok(());
                }
            }
        }
        Err(format!(
            "no TrueType font for the plot's labels (tried {}; install fonts-dejavu-core or \
             set DEFERRED_PHONG_FONT to a .ttf file)",
            candidates.join(", ")
        ))
    })
    .clone()
}

/// One configuration on the plot.
#[derive(Clone, Debug)]
pub struct Point {
    /// GPU time in ms: the median is drawn, min..max as a bar.
    pub time: Spread,
    /// Max abs error (0 is drawn on the floor, a decade below the smallest error).
    pub error: f64,
    pub label: String,
    pub default: bool,
    pub pareto: bool,
    /// The `max_error`s (their names) whose plan chose this configuration.
    pub chosen_for: Vec<String>,
}

/// A `max_error` drawn on the plot: a horizontal line at `level`, named `label`.
#[derive(Clone, Debug)]
pub struct Mark {
    pub label: String,
    pub level: f64,
}

/// The plot as `(SVG text, PNG bytes)`; `path` names the file errors are reported against.
pub fn pareto(
    points: &[Point],
    marks: &[Mark],
    path: &Path,
    title: &str,
) -> Result<(Vec<u8>, Vec<u8>)> {
    let fail = |message: String| Error::Output {
        path: path.to_path_buf(),
        message,
    };
    font().map_err(fail)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        draw(&root, points, marks, title).map_err(fail)?;
    }
    let mut rgb = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
        draw(&root, points, marks, title).map_err(fail)?;
    }
    let png = crate::output::png_rgb(SIZE.0, SIZE.1, rgb).map_err(fail)?;
    Ok((svg.into_bytes(), png))
}

/// A point as drawn: median time, its range, error (clamped into the axis).
struct Drawn<'a> {
    t: f64,
    t_lo: f64,
    t_hi: f64,
    e: f64,
    label: &'a str,
    default: bool,
    pareto: bool,
    chosen_for: String,
}

/// Decimals that tell apart ticks `step` apart, the same for every tick of an axis.
pub fn decimals_for(step: f64) -> usize {
    if !(step.is_finite() && step > 0.0) {
        return 2;
    }
    (-step.log10().floor()).clamp(0.0, 6.0) as usize
}

/// The time range drawn: the points' (spreads included) with a margin each side, never
/// from 0; log when they span more than a decade.
pub fn time_axis(points: &[Point]) -> (f64, f64, bool) {
    let lo = points
        .iter()
        .map(|p| p.time.min.min(p.time.median))
        .filter(|t| t.is_finite() && *t > 0.0)
        .fold(f64::INFINITY, f64::min);
    let hi = points
        .iter()
        .map(|p| p.time.max.max(p.time.median))
        .filter(|t| t.is_finite())
        .fold(0.0, f64::max);
    if !lo.is_finite() || hi <= 0.0 {
        return (0.0, 1.0, false);
    }
    if hi / lo > 10.0 {
        (lo / 1.25, hi * 1.25, true)
    } else {
        // 8% of the span (or of the value, for a single time) each side.
        let pad = ((hi - lo) * 0.08).max(hi * 0.02);
        ((lo - pad).max(0.0), hi + pad, false)
    }
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    points: &[Point],
    marks: &[Mark],
    title: &str,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    let s = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(s)?;
    let positive = points
        .iter()
        .map(|p| p.error)
        .chain(marks.iter().map(|m| m.level))
        .filter(|&e| e > 0.0 && e.is_finite());
    let e_min = positive
        .clone()
        .fold(f64::INFINITY, f64::min)
        .min(1.0 / 510.0);
    let e_max = positive.fold(0.0, f64::max).max(1.0 / 510.0);
    let floor = if e_min.is_finite() {
        e_min / 10.0
    } else {
        1e-9
    };
    let drawn: Vec<Drawn<'_>> = points
        .iter()
        .map(|p| Drawn {
            t: p.time.median,
            t_lo: p.time.min.min(p.time.median),
            t_hi: p.time.max.max(p.time.median),
            e: if p.error > 0.0 {
                p.error.min(e_max)
            } else {
                floor
            },
            label: &p.label,
            default: p.default,
            pareto: p.pareto,
            chosen_for: p.chosen_for.join(", "),
        })
        .collect();
    let (t_min, t_max, log) = time_axis(points);
    let y = (floor / 2.0..e_max * 4.0).log_scale();
    let (chart_area, legend_area) = root.split_horizontally(SIZE.0 - LEGEND_WIDTH);
    let mut builder = ChartBuilder::on(&chart_area);
    builder
        .caption(title, ("sans-serif", 22))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80);
    if log {
        let chart = builder
            .build_cartesian_2d((t_min..t_max).log_scale(), y)
            .map_err(s)?;
        series(chart, &drawn, marks, (t_min, t_max), "log")
    } else {
        let chart = builder.build_cartesian_2d(t_min..t_max, y).map_err(s)?;
        series(chart, &drawn, marks, (t_min, t_max), "linear")
    }?;
    legend(&legend_area, !marks.is_empty()).map_err(s)?;
    root.present().map_err(s)?;
    Ok(())
}

const GREY: RGBColor = RGBColor(150, 150, 170);
const STEP_GREY: RGBColor = RGBColor(120, 120, 120);
const PICK_BLUE: RGBColor = RGBColor(30, 90, 200);

/// The legend, in its own strip: each entry's mark and text (`max_error`'s two where the
/// plot has marks).
fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    marks: bool,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let font = ("sans-serif", 14).into_font();
    let entries = [
        "configuration",
        "time min..max",
        "Pareto front",
        "default",
        "half an 8-bit step",
        "max_error E",
        "max_error's choice",
    ];
    let shown = if marks { 7 } else { 5 };
    area.draw(&Text::new("legend", (10, 70), font.clone()))?;
    for (i, text) in entries.iter().enumerate().take(shown) {
        let y = 100 + 26 * i as i32;
        let (x0, x1) = (12, 40);
        match i {
            0 => area.draw(&Circle::new((26, y), 4, GREY.filled()))?,
            1 => area.draw(&PathElement::new([(x0, y), (x1, y)], GREY.stroke_width(2)))?,
            2 => {
                area.draw(&PathElement::new([(x0, y), (x1, y)], RED.stroke_width(2)))?;
                area.draw(&Circle::new((26, y), 5, RED.filled()))?
            }
            3 => area.draw(&Rectangle::new(
                [(19, y - 7), (33, y + 7)],
                BLACK.stroke_width(2),
            ))?,
            5 => area.draw(&PathElement::new(
                [(x0, y), (x1, y)],
                PICK_BLUE.stroke_width(1),
            ))?,
            6 => area.draw(&Circle::new((26, y), 9, PICK_BLUE.stroke_width(2)))?,
            _ => area.draw(&PathElement::new(
                [(x0, y), (x1, y)],
                STEP_GREY.stroke_width(1),
            ))?,
        }
        area.draw(&Text::new(*text, (48, y - 7), font.clone()))?;
    }
    Ok(())
}

/// Mesh, spreads, points, front and labels on a chart with either time axis.
fn series<'a, DB, X>(
    mut chart: ChartContext<'a, DB, Cartesian2d<X, LogCoord<f64>>>,
    points: &[Drawn<'_>],
    marks: &[Mark],
    (t_min, t_max): (f64, f64),
    axis: &str,
) -> std::result::Result<(), String>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    X: Ranged<ValueType = f64> + plotters::coord::ranged1d::ValueFormatter<f64>,
{
    let s = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    // One format for every tick: decimals from the tick spacing (linear) or the smallest
    // value (log).
    let x_decimals = if axis == "log" {
        decimals_for(t_min)
    } else {
        decimals_for((t_max - t_min) / 8.0)
    };
    chart
        .configure_mesh()
        .x_desc(format!(
            "GPU ms: G-buffer + culling + lighting (median and min..max, {axis})"
        ))
        .y_desc("max abs error vs f64 reference (log)")
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .x_labels(8)
        .x_label_formatter(&|x| format!("{x:.x_decimals$}"))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(s)?;
    let step = 1.0 / 510.0;
    chart
        .draw_series(LineSeries::new(
            [(t_min, step), (t_max, step)],
            STEP_GREY.stroke_width(1),
        ))
        .map_err(s)?;
    // Each max_error E, named near the right end of its line; lines closer than a factor
    // 1.6 have their names side by side, not on top of each other.
    let mut shown: Vec<&Mark> = marks
        .iter()
        .filter(|m| m.level > 0.0 && m.level.is_finite())
        .collect();
    shown.sort_by(|x, y| x.level.total_cmp(&y.level));
    let mut slot = 0;
    let mut previous = 0.0;
    for m in shown {
        slot = if previous > 0.0 && m.level < previous * 1.6 {
            slot + 1
        } else {
            0
        };
        previous = m.level;
        chart
            .draw_series(LineSeries::new(
                [(t_min, m.level), (t_max, m.level)],
                PICK_BLUE.stroke_width(1),
            ))
            .map_err(s)?;
        chart
            .draw_series([EmptyElement::at((t_max, m.level))
                + Text::new(
                    format!("max_error {}", m.label),
                    (-130 - 140 * slot, -16),
                    ("sans-serif", 13).into_font().color(&PICK_BLUE),
                )])
            .map_err(s)?;
    }
    // The time's spread over the repeats.
    chart
        .draw_series(points.iter().map(|p| {
            let colour = if p.pareto { RED } else { GREY };
            PathElement::new([(p.t_lo, p.e), (p.t_hi, p.e)], colour.stroke_width(2))
        }))
        .map_err(s)?;
    chart
        .draw_series(
            points
                .iter()
                .filter(|p| !p.pareto)
                .map(|p| Circle::new((p.t, p.e), 4, GREY.filled())),
        )
        .map_err(s)?;
    let mut front: Vec<&Drawn<'_>> = points.iter().filter(|p| p.pareto).collect();
    front.sort_by(|a, b| a.t.total_cmp(&b.t));
    chart
        .draw_series(LineSeries::new(
            front.iter().map(|p| (p.t, p.e)),
            RED.stroke_width(2),
        ))
        .map_err(s)?;
    chart
        .draw_series(
            front
                .iter()
                .map(|p| Circle::new((p.t, p.e), 5, RED.filled())),
        )
        .map_err(s)?;
    chart
        .draw_series(front.iter().map(|p| {
            EmptyElement::at((p.t, p.e))
                + Text::new(
                    p.label.to_string(),
                    (8, -14),
                    ("sans-serif", 13).into_font(),
                )
        }))
        .map_err(s)?;
    // What each max_error chose: ringed, named below the point.
    chart
        .draw_series(points.iter().filter(|p| !p.chosen_for.is_empty()).map(|p| {
            EmptyElement::at((p.t, p.e))
                + Circle::new((0, 0), 9, PICK_BLUE.stroke_width(2))
                + Text::new(
                    format!("E = {}", p.chosen_for),
                    (8, 6),
                    ("sans-serif", 13).into_font().color(&PICK_BLUE),
                )
        }))
        .map_err(s)?;
    chart
        .draw_series(points.iter().filter(|p| p.default).map(|p| {
            EmptyElement::at((p.t, p.e)) + Rectangle::new([(-7, -7), (7, 7)], BLACK.stroke_width(2))
        }))
        .map_err(s)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(median: f64, min: f64, max: f64) -> Point {
        Point {
            time: Spread { median, min, max },
            error: 1e-3,
            label: "x".into(),
            default: false,
            pareto: false,
            chosen_for: Vec::new(),
        }
    }

    #[test]
    fn the_time_axis_spans_the_points_not_zero() {
        let (lo, hi, log) = time_axis(&[at(40.0, 39.0, 41.0), at(46.0, 45.0, 48.0)]);
        assert!(!log);
        assert!(lo > 30.0 && lo < 39.0, "{lo}");
        assert!(hi > 48.0 && hi < 55.0, "{hi}");
        let (lo, hi, log) = time_axis(&[at(1.0, 1.0, 1.0), at(100.0, 90.0, 110.0)]);
        assert!(log && lo < 1.0 && hi > 110.0);
    }

    #[test]
    fn one_tick_format_per_axis() {
        assert_eq!(decimals_for(5.0), 0);
        assert_eq!(decimals_for(0.5), 1);
        assert_eq!(decimals_for(0.02), 2);
    }
}
