//! The Pareto plot of a sweep (plotters): max abs error (log) against GPU time, every
//! configuration a point, the Pareto-optimal ones joined and labelled, the default marked,
//! and half an 8-bit step (1/510) drawn for reference. Written as SVG and PNG.
//!
//! plotters lays text out with a TrueType font it is given (its `ab_glyph` backend needs no
//! system library): DejaVuSans from the Debian package fonts-dejavu-core (installed by
//! `.ci/install-deps`), or the file named by `DEFERRED_PHONG_FONT`.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::sweep::SweepReport;

const SIZE: (u32, u32) = (960, 640);
const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// Register a font for plotters once per process; the error says what to install.
fn font() -> std::result::Result<(), String> {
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

/// Write `dir/pareto.svg` and `dir/pareto.png`; returns their paths.
pub fn pareto(report: &SweepReport, dir: &Path, title: &str) -> Result<Vec<PathBuf>> {
    let svg_path = dir.join("pareto.svg");
    let png_path = dir.join("pareto.png");
    let fail = |path: &Path, message: String| Error::Output {
        path: path.to_path_buf(),
        message,
    };
    font().map_err(|m| fail(&svg_path, m))?;

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        draw(&root, report, title).map_err(|m| fail(&svg_path, m))?;
    }
    crate::output::write_atomically(&svg_path, svg.as_bytes())?;

    let mut rgb = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
        draw(&root, report, title).map_err(|m| fail(&png_path, m))?;
    }
    let image = image::RgbImage::from_raw(SIZE.0, SIZE.1, rgb)
        .ok_or_else(|| fail(&png_path, "bad image buffer".into()))?;
    crate::output::write_via_temp(&png_path, |w| {
        image
            .write_to(w, image::ImageFormat::Png)
            .map_err(|e| e.to_string())
    })?;
    Ok(vec![svg_path, png_path])
}

/// One point: GPU ms, max abs error (0 drawn at the floor), label, default, Pareto.
struct Point<'a> {
    t: f64,
    e: f64,
    label: &'a str,
    default: bool,
    pareto: bool,
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    report: &SweepReport,
    title: &str,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    let s = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(s)?;
    let rows: Vec<&crate::sweep::SweepRow> = report
        .rows
        .iter()
        .filter(|r| r.error.is_none() && r.gpu_ms.median.is_finite())
        .collect();
    let positive = rows
        .iter()
        .map(|r| r.max_abs_error)
        .filter(|&e| e > 0.0 && e.is_finite());
    let e_min = positive
        .clone()
        .fold(f64::INFINITY, f64::min)
        .min(1.0 / 510.0);
    let e_max = positive.fold(0.0, f64::max).max(1.0 / 510.0);
    // An exact match (error 0) sits on the floor, a decade below the smallest error.
    let floor = if e_min.is_finite() {
        e_min / 10.0
    } else {
        1e-9
    };
    let points: Vec<Point<'_>> = rows
        .iter()
        .map(|r| Point {
            t: r.gpu_ms.median,
            e: if r.max_abs_error > 0.0 {
                r.max_abs_error.min(e_max)
            } else {
                floor
            },
            label: &r.label,
            default: r.default,
            pareto: r.pareto,
        })
        .collect();
    // Time on a log axis where configurations differ by factors (culling, f64), else linear
    // (plotters puts no labels on a log axis spanning less than a decade).
    let t_max = points.iter().map(|p| p.t).fold(1e-3, f64::max) * 1.2;
    let t_min = points.iter().map(|p| p.t).fold(t_max, f64::min) / 1.2;
    let y = (floor / 2.0..e_max * 4.0).log_scale();
    let mut builder = ChartBuilder::on(root);
    builder
        .caption(title, ("sans-serif", 22))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80);
    if t_max / t_min > 10.0 {
        let chart = builder
            .build_cartesian_2d((t_min..t_max).log_scale(), y)
            .map_err(s)?;
        series(chart, &points, (t_min, t_max), "log")
    } else {
        let chart = builder.build_cartesian_2d(0.0..t_max, y).map_err(s)?;
        series(chart, &points, (0.0, t_max), "linear")
    }?;
    root.present().map_err(s)?;
    Ok(())
}

/// Mesh, points, front, labels and legend on a chart with either time axis.
fn series<'a, DB, X>(
    mut chart: ChartContext<'a, DB, Cartesian2d<X, LogCoord<f64>>>,
    points: &[Point<'_>],
    (t_min, t_max): (f64, f64),
    axis: &str,
) -> std::result::Result<(), String>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    X: Ranged<ValueType = f64> + plotters::coord::ranged1d::ValueFormatter<f64>,
{
    let s = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    chart
        .configure_mesh()
        .x_desc(format!(
            "GPU ms: G-buffer + culling + lighting (median, {axis})"
        ))
        .y_desc("max abs error vs f64 reference (log)")
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .x_labels(8)
        .x_label_formatter(&|x| {
            if *x >= 10.0 {
                format!("{x:.0}")
            } else {
                format!("{x:.2}")
            }
        })
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(s)?;
    let step = 1.0 / 510.0;
    chart
        .draw_series(LineSeries::new(
            [(t_min, step), (t_max, step)],
            RGBColor(120, 120, 120).stroke_width(1),
        ))
        .map_err(s)?
        .label("half an 8-bit step (1/510)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RGBColor(120, 120, 120)));
    let grey = RGBColor(150, 150, 170);
    chart
        .draw_series(
            points
                .iter()
                .filter(|p| !p.pareto)
                .map(|p| Circle::new((p.t, p.e), 4, grey.filled())),
        )
        .map_err(s)?
        .label("configuration")
        .legend(move |(x, y)| Circle::new((x + 10, y), 4, grey.filled()));
    let mut front: Vec<&Point<'_>> = points.iter().filter(|p| p.pareto).collect();
    front.sort_by(|a, b| a.t.total_cmp(&b.t));
    chart
        .draw_series(LineSeries::new(
            front.iter().map(|p| (p.t, p.e)),
            RED.stroke_width(2),
        ))
        .map_err(s)?
        .label("Pareto front")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED.stroke_width(2)));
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
    chart
        .draw_series(points.iter().filter(|p| p.default).map(|p| {
            EmptyElement::at((p.t, p.e)) + Rectangle::new([(-7, -7), (7, 7)], BLACK.stroke_width(2))
        }))
        .map_err(s)?
        .label("default")
        .legend(|(x, y)| Rectangle::new([(x + 4, y - 6), (x + 16, y + 6)], BLACK.stroke_width(2)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(s)?;
    Ok(())
}
