//! The Pareto plot of a sweep (plotters): max abs error (log) against GPU time, every
//! configuration a point with its time's spread over the repeats as a bar, each numbered
//! (the key right of the chart names every number), the Pareto-optimal ones joined, the
//! default marked; with `max_error` [`Mark`]s, each `E` as one horizontal line and the
//! configuration its plan chose ringed; without an `8bit` mark, half an 8-bit step (1/510) is
//! drawn for reference. Written as SVG and PNG. It takes plain [`Point`]s, so any
//! error-against-time measurement can be drawn with it.
//!
//! The time axis spans the points (never from 0), log where they differ by more than a
//! decade, with ticks at 1-2-5 values so that a log axis of less than two decades still has
//! several; every tick label of an axis has the same number of decimals; each number is put
//! where it covers no other number and no point ([`place_labels`]); the legend and the key
//! sit in a strip right of the chart, where they cannot cover a point.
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

const SIZE: (u32, u32) = (1280, 760);
/// Width of the legend strip right of the chart.
const LEGEND_WIDTH: u32 = 380;
/// The numbers' font size and the width of one digit, in pixels.
const LABEL_FONT: u32 = 13;
const DIGIT_WIDTH: i32 = 8;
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
    /// Its number on the plot and in the key (1-based, in the points' order).
    number: usize,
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
            number: 0,
        })
        .enumerate()
        .map(|(i, d)| Drawn { number: i + 1, ..d })
        .collect();
    let (t_min, t_max, log) = time_axis(points);
    let y = (floor / 2.0..e_max * 4.0).log_scale();
    let (chart_area, legend_area) = root.split_horizontally(SIZE.0 - LEGEND_WIDTH);
    let mut builder = ChartBuilder::on(&chart_area);
    builder
        .caption(title, ("sans-serif", caption_size(title)))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80);
    if log {
        let keys = log_ticks(t_min, t_max);
        let chart = builder
            .build_cartesian_2d((t_min..t_max).log_scale().with_key_points(keys), y)
            .map_err(s)?;
        series(chart, &drawn, marks, (t_min, t_max), "log")
    } else {
        let chart = builder.build_cartesian_2d(t_min..t_max, y).map_err(s)?;
        series(chart, &drawn, marks, (t_min, t_max), "linear")
    }?;
    legend(&legend_area, &drawn, !marks.is_empty(), step_line(marks)).map_err(s)?;
    root.present().map_err(s)?;
    Ok(())
}

const GREY: RGBColor = RGBColor(150, 150, 170);
const STEP_GREY: RGBColor = RGBColor(120, 120, 120);
const PICK_BLUE: RGBColor = RGBColor(30, 90, 200);

/// The title's font size: 22, or less where the title would not fit above the chart (a
/// character is about 0.55 of the size wide).
fn caption_size(title: &str) -> u32 {
    let room = (SIZE.0 - LEGEND_WIDTH) as f64 - 40.0;
    let fits = room / (0.55 * title.chars().count().max(1) as f64);
    (fits.floor() as u32).clamp(12, 22)
}

/// Whether the plot draws the half-8-bit-step reference line: not where a `max_error` of
/// `8bit` draws its own (one 8-bit line, not two at nearly one height).
fn step_line(marks: &[Mark]) -> bool {
    !marks.iter().any(|m| m.label == "8bit")
}

/// Ticks of a log time axis from `lo` to `hi`: the 1-2-5 values between them (and, where
/// that leaves fewer than three, 1-1.5-2-3-5-7), so a span of a decade or two has several.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return vec![];
    }
    let within = |mantissas: &[f64]| -> Vec<f64> {
        let (a, b) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
        (a..=b)
            .flat_map(|e| mantissas.iter().map(move |m| m * 10f64.powi(e)))
            .filter(|&v| v >= lo && v <= hi)
            .collect()
    };
    let t = within(&[1.0, 2.0, 5.0]);
    if t.len() >= 3 {
        t
    } else {
        within(&[1.0, 1.5, 2.0, 3.0, 5.0, 7.0])
    }
}

/// Where each number goes: for point `k` at pixel `at[k]` with a label `widths[k]` pixels
/// wide and `height` tall, the offset of its text's top-left corner from the point, the
/// first of a ring of candidates whose box overlaps no label placed before it and no point
/// (each a 10-pixel square); where every candidate overlaps something, the one that overlaps
/// least.
pub fn place_labels(at: &[(i32, i32)], widths: &[i32], height: i32) -> Vec<(i32, i32)> {
    type Box = (i32, i32, i32, i32);
    let overlap = |a: &Box, b: &Box| {
        let w = (a.2.min(b.2) - a.0.max(b.0)).max(0);
        let h = (a.3.min(b.3) - a.1.max(b.1)).max(0);
        w * h
    };
    // Each point's marker, and each label's box, with a 2-pixel margin: "2" beside "12" must
    // not read as "212".
    let points: Vec<Box> = at
        .iter()
        .map(|&(x, y)| (x - 6, y - 6, x + 6, y + 6))
        .collect();
    let mut placed: Vec<Box> = Vec::new();
    let mut out = Vec::with_capacity(at.len());
    for (k, (&(x, y), &w)) in at.iter().zip(widths).enumerate() {
        let (gap, h) = (7, height);
        let mut candidates = Vec::new();
        for ring in 0..4 {
            let r = ring * (h + 2);
            candidates.extend([
                (gap, -h - 2 - r),
                (gap, 2 + r),
                (-gap - w, -h - 2 - r),
                (-gap - w, 2 + r),
            ]);
        }
        candidates.extend([(-w / 2, -h - 8), (-w / 2, 8)]);
        let cost = |&(dx, dy): &(i32, i32)| {
            let b = (x + dx, y + dy, x + dx + w, y + dy + h);
            let labels: i32 = placed.iter().map(|p| overlap(&b, p)).sum();
            let dots: i32 = points
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != k)
                .map(|(_, p)| overlap(&b, p))
                .sum();
            labels + dots
        };
        let best = candidates
            .iter()
            .find(|c| cost(c) == 0)
            .or_else(|| candidates.iter().min_by_key(|c| cost(c)))
            .copied()
            .unwrap_or((gap, -h - 2));
        placed.push((
            x + best.0 - 3,
            y + best.1 - 1,
            x + best.0 + w + 3,
            y + best.1 + h + 1,
        ));
        out.push(best);
    }
    out
}

/// The legend, in its own strip: each entry's mark and text (`max_error`'s two where the
/// plot has marks), then the key: every point's number and configuration.
fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    points: &[Drawn<'_>],
    marks: bool,
    step_line: bool,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let font = ("sans-serif", 14).into_font();
    let entries = [
        "configuration (numbered: the key)",
        "time min..max",
        "Pareto front",
        "default",
        "half an 8-bit step",
        "max_error E",
        "max_error's choice",
    ];
    let shown: Vec<usize> = (0..entries.len())
        .filter(|&i| (i != 4 || step_line) && (i < 5 || marks))
        .collect();
    area.draw(&Text::new("legend", (10, 60), font.clone()))?;
    let mut y = 90;
    for &i in &shown {
        let text = entries[i];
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
        area.draw(&Text::new(text, (48, y - 7), font.clone()))?;
        y += 24;
    }
    // The key: as many lines as the strip holds, then how many more.
    let small = ("sans-serif", 12).into_font();
    y += 14;
    area.draw(&Text::new("key", (10, y), font.clone()))?;
    y += 22;
    let line = 16;
    let room = ((SIZE.1 as i32 - 20 - y) / line).max(1) as usize;
    let chars = 44;
    for (k, p) in points.iter().enumerate() {
        if k + 1 == room && points.len() > room {
            let rest = points.len() - k;
            area.draw(&Text::new(
                format!("... {rest} more (sweep.csv, in this order)"),
                (12, y),
                small.clone(),
            ))?;
            break;
        }
        // What max_error chose it first: a long label is cut at its end.
        let chosen = match p.chosen_for.is_empty() {
            true => String::new(),
            false => format!("[E = {}] ", p.chosen_for),
        };
        let mut text = format!("{:>2}  {chosen}{}", p.number, p.label);
        if text.chars().count() > chars {
            text = text.chars().take(chars - 3).collect::<String>() + "...";
        }
        let colour = match (p.pareto, p.default) {
            (true, _) => RED,
            _ => BLACK,
        };
        area.draw(&Text::new(text, (12, y), small.clone().color(&colour)))?;
        y += line;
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
    if step_line(marks) {
        let step = 1.0 / 510.0;
        chart
            .draw_series(LineSeries::new(
                [(t_min, step), (t_max, step)],
                STEP_GREY.stroke_width(1),
            ))
            .map_err(s)?;
    }
    // Each max_error E once, named near the right end of its line; lines closer than a
    // factor 1.6 have their names side by side, not on top of each other.
    let mut shown: Vec<&Mark> = Vec::new();
    for m in marks
        .iter()
        .filter(|m| m.level > 0.0 && m.level.is_finite())
    {
        if !shown.iter().any(|o| o.label == m.label) {
            shown.push(m);
        }
    }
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
    // Every point's number, where it covers no other number and no point (the key names
    // each); the front's in red.
    let at: Vec<(i32, i32)> = points
        .iter()
        .map(|p| chart.backend_coord(&(p.t, p.e)))
        .collect();
    let widths: Vec<i32> = points
        .iter()
        .map(|p| DIGIT_WIDTH * p.number.to_string().len() as i32)
        .collect();
    let offsets = place_labels(&at, &widths, LABEL_FONT as i32);
    chart
        .draw_series(points.iter().zip(&offsets).map(|(p, &off)| {
            let colour = if p.pareto { RED } else { BLACK };
            EmptyElement::at((p.t, p.e))
                + Text::new(
                    p.number.to_string(),
                    off,
                    ("sans-serif", LABEL_FONT).into_font().color(&colour),
                )
        }))
        .map_err(s)?;
    // What each max_error chose: ringed (the key says which E).
    chart
        .draw_series(points.iter().filter(|p| !p.chosen_for.is_empty()).map(|p| {
            EmptyElement::at((p.t, p.e)) + Circle::new((0, 0), 9, PICK_BLUE.stroke_width(2))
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
    fn numbers_do_not_overlap_and_log_axes_have_ticks() {
        // A clump of points a few pixels apart: every number's box clears the others.
        let at: Vec<(i32, i32)> = (0..6).map(|k| (100 + 3 * k, 200 + 2 * k)).collect();
        let widths = vec![8; 6];
        let off = place_labels(&at, &widths, 13);
        let boxes: Vec<(i32, i32, i32, i32)> = at
            .iter()
            .zip(&off)
            .map(|(&(x, y), &(dx, dy))| (x + dx, y + dy, x + dx + 8, y + dy + 13))
            .collect();
        for i in 0..boxes.len() {
            for j in i + 1..boxes.len() {
                let (a, b) = (boxes[i], boxes[j]);
                let apart = a.2 <= b.0 || b.2 <= a.0 || a.3 <= b.1 || b.3 <= a.1;
                assert!(apart, "labels {i} and {j} overlap: {a:?} {b:?}");
            }
        }
        // 3..200 ms: more than two labelled ticks.
        let t = log_ticks(3.0, 200.0);
        assert!(t.len() >= 5, "{t:?}");
        assert_eq!(t[0], 5.0);
        assert!(log_ticks(40.0, 70.0).len() >= 2);
        // One 8-bit line where max_error 8bit draws its own.
        let m = |l: &str| Mark {
            label: l.into(),
            level: 1e-3,
        };
        assert!(step_line(&[m("1/64")]));
        assert!(!step_line(&[m("8bit"), m("1/64")]));
    }

    #[test]
    fn one_tick_format_per_axis() {
        assert_eq!(decimals_for(5.0), 0);
        assert_eq!(decimals_for(0.5), 1);
        assert_eq!(decimals_for(0.02), 2);
    }
}
