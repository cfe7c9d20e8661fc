//! False-colour pictures of per-pixel figures, with a colour bar and its numbers drawn on the
//! image: the lights each pixel evaluated (the picture of every tiled or clustered shading
//! paper) and the certified bound of what culling dropped (log scale). `render --heatmap
//! FILE.png` and `render --bound FILE.png` write them (docs/many-lights.md shows them).
//!
//! The colours are viridis (perceptually uniform, readable in grey and by most colour-blind
//! readers), interpolated between nine of its published stops; pixels without a value (the
//! background, vertex-lit surfaces for a light count) are a neutral grey.

use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::renderer::RenderOutput;

/// How values map to the colour bar.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Scale {
    /// From 0 to the largest value.
    Linear,
    /// Decades from `max / 10^decades` (or the smallest positive value, if larger) to the
    /// largest value; smaller values, 0 included, take the bottom colour.
    Log { decades: u32 },
}

/// Viridis at 0, 1/8, ..., 1.
const VIRIDIS: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 44, 122],
    [59, 81, 139],
    [44, 113, 142],
    [33, 144, 141],
    [39, 173, 129],
    [92, 200, 99],
    [170, 220, 50],
    [253, 231, 37],
];

/// Pixels without a value.
const NO_VALUE: [u8; 3] = [128, 128, 128];

/// The colour of `t` in [0, 1] (clamped; NaN: the grey of pixels without a value).
pub fn colour(t: f64) -> [u8; 3] {
    if t.is_nan() {
        return NO_VALUE;
    }
    let x = t.clamp(0.0, 1.0) * 8.0;
    let k = (x.floor() as usize).min(7);
    let f = x - k as f64;
    let (a, b) = (VIRIDIS[k], VIRIDIS[k + 1]);
    [0, 1, 2].map(|c| (a[c] as f64 + f * (b[c] as f64 - a[c] as f64)).round() as u8)
}

/// The range and mapping of `values` under `scale`: `(lo, hi)` and value -> [0, 1].
fn range(values: &[f64], scale: Scale) -> (f64, f64) {
    let finite = values.iter().copied().filter(|v| v.is_finite());
    let hi = finite.clone().fold(0.0f64, f64::max);
    match scale {
        Scale::Linear => (0.0, hi),
        Scale::Log { decades } => {
            let smallest = finite.filter(|&v| v > 0.0).fold(f64::INFINITY, f64::min);
            let floor = (hi / 10f64.powi(decades as i32)).max(smallest.min(hi));
            (floor, hi)
        }
    }
}

fn position(v: f64, (lo, hi): (f64, f64), scale: Scale) -> f64 {
    if v.is_nan() {
        return f64::NAN;
    }
    match scale {
        Scale::Linear if hi > lo => (v - lo) / (hi - lo),
        Scale::Log { .. } if hi > lo && lo > 0.0 => {
            if v <= lo {
                0.0
            } else {
                (v / lo).log10() / (hi / lo).log10()
            }
        }
        _ => 0.0,
    }
}

/// Each value's colour under `scale`, and the range `(lo, hi)` the bar spans: the image part
/// of [`picture`], without the bar (the viewer names the range in its title instead).
pub fn colours(values: &[f64], scale: Scale) -> (Vec<[u8; 3]>, (f64, f64)) {
    let r = range(values, scale);
    let c = values
        .iter()
        .map(|&v| colour(position(v, r, scale)))
        .collect();
    (c, r)
}

/// Width of the strip right of the image with the bar, its ticks and the title.
const STRIP: u32 = 120;
/// Smallest height of the picture (the bar's numbers need room): a smaller image is drawn
/// at an integer number of pixels per value, so the picture has no empty band.
const MIN_HEIGHT: u32 = 160;

/// Pixels per value on each side: the smallest integer that makes the image at least
/// 160 pixels tall.
pub fn zoom(height: u32) -> u32 {
    MIN_HEIGHT.div_ceil(height.max(1)).max(1)
}

/// The picture of `values` (row-major, `width x height`, NaN: no value) as PNG bytes: the
/// image at [`zoom`] pixels per value (1 from 160 rows up), and right of it a colour bar
/// with its numbers and `title`.
pub fn picture(
    values: &[f64],
    width: u32,
    height: u32,
    scale: Scale,
    title: &str,
) -> Result<Vec<u8>> {
    let fail = |m: String| Error::Invalid(format!("heatmap: {m}"));
    if values.len() != width as usize * height as usize || width == 0 || height == 0 {
        return Err(fail(format!(
            "{} values for a {width}x{height} image",
            values.len()
        )));
    }
    crate::tools::plot::font().map_err(fail)?;
    let (colours, r) = colours(values, scale);
    let k = zoom(height);
    let (iw, ih) = (width * k, height * k);
    let (w, h) = (iw + STRIP, ih);
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    for y in 0..ih {
        for x in 0..iw {
            let c = colours[((y / k) * width + x / k) as usize];
            let at = ((y * w + x) * 3) as usize;
            rgb[at..at + 3].copy_from_slice(&c);
        }
    }
    // Counts (every value a whole number) get whole-number ticks.
    let whole = values
        .iter()
        .filter(|v| v.is_finite())
        .all(|v| v.fract() == 0.0);
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        bar(&root, iw, h, r, scale, title, whole).map_err(|e| fail(e.to_string()))?;
        root.present().map_err(|e| fail(e.to_string()))?;
    }
    crate::output::png_rgb(w, h, rgb).map_err(fail)
}

/// Ticks of a linear bar from 0 to `hi`: multiples of a 1-2-5 step, four to seven of them,
/// whole numbers for counts (`whole`), and the top value itself.
pub fn linear_ticks(hi: f64, whole: bool) -> Vec<f64> {
    if !(hi.is_finite() && hi > 0.0) {
        return vec![0.0];
    }
    let raw = hi / 6.0;
    let decade = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * decade)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * decade);
    let step = if whole { step.round().max(1.0) } else { step };
    let mut t: Vec<f64> = (0..)
        .map(|k| k as f64 * step)
        .take_while(|&v| v <= hi * (1.0 + 1e-9))
        .collect();
    // The top value, unless a tick is already close to it.
    if t.last().is_none_or(|&l| hi - l > 0.3 * step) {
        t.push(hi);
    }
    t
}

/// The bar at `x0 + 12`, from the bottom colour (below) to the top one (above), ticks of a
/// 1-2-5 step on a linear range ([`linear_ticks`]) or at each decade of a log one, and the
/// title above; a range with nothing above 0 is one colour, named so.
fn bar<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    x0: u32,
    h: u32,
    (lo, hi): (f64, f64),
    scale: Scale,
    title: &str,
    whole: bool,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (left, right) = (x0 as i32 + 12, x0 as i32 + 32);
    let (top, bottom) = (36, h as i32 - 14);
    let span = (bottom - top).max(1);
    let flat = hi.is_nan() || hi <= 0.0;
    for y in top..=bottom {
        let t = match flat {
            true => 0.0,
            false => (bottom - y) as f64 / span as f64,
        };
        let [r, g, b] = colour(t);
        root.draw(&PathElement::new(
            [(left, y), (right, y)],
            RGBColor(r, g, b).stroke_width(1),
        ))?;
    }
    root.draw(&Rectangle::new([(left, top), (right, bottom)], BLACK))?;
    let font = ("sans-serif", 12).into_font();
    root.draw(&Text::new(
        title.to_string(),
        (x0 as i32 + 6, 6),
        font.clone(),
    ))?;
    if flat {
        // Nothing above 0 anywhere: one colour, and the words for it.
        root.draw(&Text::new(
            "0 everywhere".to_string(),
            (right + 7, bottom - 6),
            font.clone(),
        ))?;
        return Ok(());
    }
    let ticks: Vec<(f64, f64)> = match scale {
        Scale::Linear => linear_ticks(hi, whole)
            .into_iter()
            .map(|v| (position(v, (lo, hi), scale), v))
            .collect(),
        Scale::Log { .. } if hi > lo && lo > 0.0 => {
            let (a, b) = (lo.log10().ceil() as i32, hi.log10().floor() as i32);
            let mut t: Vec<(f64, f64)> = vec![(0.0, lo), (1.0, hi)];
            let step = ((b - a) / 6 + 1).max(1);
            t.extend(
                (a..=b)
                    .step_by(step as usize)
                    .map(|e| 10f64.powi(e))
                    .map(|v| (position(v, (lo, hi), scale), v)),
            );
            t
        }
        Scale::Log { .. } => vec![(0.0, lo), (1.0, hi)],
    };
    for (t, v) in ticks {
        let y = bottom - (t * span as f64).round() as i32;
        root.draw(&PathElement::new([(right, y), (right + 4, y)], BLACK))?;
        let label = crate::math::plain_digits(v, 3);
        root.draw(&Text::new(label, (right + 7, y - 6), font.clone()))?;
    }
    Ok(())
}

/// The lights each pixel evaluated: the culling pass's count where it ran, else every
/// non-ambient light at each pixel lit per fragment; NaN where no light loop ran (the
/// background, vertex-lit surfaces; without a read-back G-buffer and culling, every pixel).
pub fn lights_per_pixel(out: &RenderOutput, non_ambient_lights: usize) -> Vec<f64> {
    let lit = |i: usize| out.gbuffer.as_ref().map(|g| g.lit_per_fragment(i));
    (0..out.hdr.len())
        .map(|i| match (lit(i), &out.report.bound) {
            (Some(false), _) => f64::NAN,
            (_, Some(b)) => b[i][3] as f64,
            (Some(true), None) => non_ambient_lights as f64,
            (None, None) => f64::NAN,
        })
        .collect()
}

/// The certified bound of what culling dropped per pixel: its largest channel (0 without
/// culling).
pub fn bound_per_pixel(out: &RenderOutput) -> Vec<f64> {
    match &out.report.bound {
        Some(b) => b
            .iter()
            .map(|p| p[..3].iter().fold(0.0f64, |m, &c| m.max(c as f64)))
            .collect(),
        None => vec![0.0; out.hdr.len()],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bars_have_readable_ticks_and_no_empty_band() {
        // A count of 3: whole-number ticks, not 0.75.
        assert_eq!(linear_ticks(3.0, true), vec![0.0, 1.0, 2.0, 3.0]);
        assert_eq!(
            linear_ticks(9500.0, true),
            vec![0.0, 2000.0, 4000.0, 6000.0, 8000.0, 9500.0]
        );
        assert_eq!(
            linear_ticks(0.8, false),
            vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8]
        );
        assert_eq!(linear_ticks(0.0, true), vec![0.0]);
        // 90 rows are drawn at 2 pixels per value: 180 rows, no band below.
        assert_eq!(zoom(90), 2);
        assert_eq!(zoom(540), 1);
        let values = vec![1.0; 160 * 90];
        let png = picture(&values, 160, 90, Scale::Linear, "t").unwrap();
        let img = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (320 + STRIP, 180));
        // Every row of the image part is coloured (no white band).
        for y in 0..180 {
            assert_ne!(img.get_pixel(10, y).0, [255, 255, 255], "row {y}");
        }
        // A bound of 0 everywhere draws, without a degenerate range.
        let zeros = vec![0.0; 16 * 9];
        picture(&zeros, 16, 9, Scale::Log { decades: 6 }, "bound").unwrap();
    }

    #[test]
    fn the_colour_map_runs_dark_to_light() {
        let lum = |c: [u8; 3]| 0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64;
        let mut last = -1.0;
        for k in 0..=64 {
            let l = lum(colour(k as f64 / 64.0));
            assert!(l > last, "{k}: {l} <= {last}");
            last = l;
        }
        assert_eq!(colour(0.0), VIRIDIS[0]);
        assert_eq!(colour(1.0), VIRIDIS[8]);
        assert_eq!(colour(2.0), VIRIDIS[8]);
        assert_eq!(colour(f64::NAN), NO_VALUE);
    }

    #[test]
    fn log_positions_span_the_decades() {
        let v = [1e-9, 1e-3, 1e-1, 0.0, f64::NAN];
        let s = Scale::Log { decades: 4 };
        let r = range(&v, s);
        assert_eq!(r, (1e-5, 1e-1));
        assert_eq!(position(0.0, r, s), 0.0);
        assert!((position(1e-3, r, s) - 0.5).abs() < 1e-12);
        assert_eq!(position(1e-1, r, s), 1.0);
        assert!(position(f64::NAN, r, s).is_nan());
        let lin = range(&[2.0, 8.0, f64::NAN], Scale::Linear);
        assert_eq!(lin, (0.0, 8.0));
        assert_eq!(position(2.0, lin, Scale::Linear), 0.25);
    }

    #[test]
    fn a_picture_has_the_image_and_the_bar() {
        let (w, h) = (40, 20);
        let values: Vec<f64> = (0..w * h).map(|i| (i % w) as f64).collect();
        let png = picture(&values, w, h, Scale::Linear, "lights per pixel").unwrap();
        let img = image::load_from_memory(&png).unwrap().to_rgb8();
        // 20 rows at 8 pixels per value: 160 rows.
        let k = zoom(h);
        assert_eq!(k, 8);
        assert_eq!(img.dimensions(), (w * k + STRIP, MIN_HEIGHT));
        assert_eq!(img.get_pixel(0, 0).0, VIRIDIS[0]);
        assert_eq!(img.get_pixel(w * k - 1, h * k - 1).0, VIRIDIS[8]);
        assert!(picture(&values[1..], w, h, Scale::Linear, "x").is_err());
    }
}
