//! The frame's pictures, one per [`View`]: the lit image and false-colour pictures of what
//! the G-buffer and light culling hold. `render --view NAME` writes them as PNG and
//! `deferred-phong view` shows them on keys; both call [`pixels`], so each window view equals
//! its headless counterpart byte for byte.
//!
//! Each picture is 8-bit RGB as a PNG file holds it (sRGB-encoded where the value is a
//! radiance; the false colours are data, written as they are).

use crate::error::{Error, Result};
use crate::renderer::RenderOutput;
use crate::tools::heatmap;

/// What a picture of the frame shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum View {
    /// The lit image, clamped to [0, 1] and sRGB-encoded (`render`'s PNG).
    Lit,
    /// View-space position, each axis mapped from its smallest to its largest covered value.
    Position,
    /// View-space unit normal `n / 2 + 1/2` as RGB (the usual false colour).
    Normal,
    /// Each material in its own colour.
    Material,
    /// Each object in its own colour.
    Object,
    /// The lights each pixel evaluated (viridis, 0 to the largest count; grey: no light loop).
    Lights,
    /// The certified bound of what culling dropped, log scale over six decades.
    Bound,
    /// The lights-per-pixel picture with the culling tiles' edges drawn over it.
    Tiles,
}

impl View {
    /// Every view, in the order the viewer's `v` key steps through them.
    pub const ALL: [View; 8] = [
        View::Lit,
        View::Position,
        View::Normal,
        View::Material,
        View::Object,
        View::Lights,
        View::Bound,
        View::Tiles,
    ];

    pub fn name(self) -> &'static str {
        match self {
            View::Lit => "lit",
            View::Position => "position",
            View::Normal => "normal",
            View::Material => "material",
            View::Object => "object",
            View::Lights => "lights",
            View::Bound => "bound",
            View::Tiles => "tiles",
        }
    }

    pub fn parse(text: &str) -> Result<View> {
        View::ALL
            .into_iter()
            .find(|v| v.name() == text)
            .ok_or_else(|| {
                let names: Vec<&str> = View::ALL.iter().map(|v| v.name()).collect();
                Error::Invalid(format!(
                    "no view named {text:?}; the views: {}",
                    names.join(", ")
                ))
            })
    }

    /// Whether the picture needs the G-buffer read back (every view but the lit image).
    pub fn needs_gbuffer(self) -> bool {
        self != View::Lit
    }

    /// The view after this one (`forward`) or before it, wrapping around.
    pub fn step(self, forward: bool) -> View {
        let n = View::ALL.len();
        let i = View::ALL.iter().position(|&v| v == self).unwrap_or(0);
        View::ALL[if forward {
            (i + 1) % n
        } else {
            (i + n - 1) % n
        }]
    }
}

/// A picture of the frame and what its colours mean (for a title or a legend).
#[derive(Clone, Debug)]
pub struct Picture {
    pub width: u32,
    pub height: u32,
    /// RGB, row-major, top row first.
    pub rgb: Vec<[u8; 3]>,
    /// What the colours mean, e.g. `lights per pixel 0 .. 1024 (viridis)`.
    pub legend: String,
}

/// The picture `view` makes of `out` (a frame with `lights` non-ambient lights). Every view
/// but [`View::Lit`] needs `out` rendered with the G-buffer read back.
pub fn pixels(view: View, out: &RenderOutput, lights: usize) -> Result<Picture> {
    let (width, height) = (out.width, out.height);
    let gbuffer = || {
        out.gbuffer.as_ref().ok_or_else(|| {
            Error::Invalid(format!(
                "view {}: the frame was rendered without its G-buffer",
                view.name()
            ))
        })
    };
    let (rgb, legend) = match view {
        View::Lit => (
            out.hdr.iter().map(|&p| crate::output::srgb8(p)).collect(),
            "lit image (clamped, sRGB)".to_string(),
        ),
        View::Position => {
            let g = gbuffer()?;
            let covered = |i: usize| g.ids[i][0] != 0;
            let mut lo = [f32::INFINITY; 3];
            let mut hi = [f32::NEG_INFINITY; 3];
            for (_, p) in g.position.iter().enumerate().filter(|(i, _)| covered(*i)) {
                for c in 0..3 {
                    if p[c].is_finite() {
                        lo[c] = lo[c].min(p[c]);
                        hi[c] = hi[c].max(p[c]);
                    }
                }
            }
            let rgb = g
                .position
                .iter()
                .enumerate()
                .map(|(i, p)| match covered(i) {
                    false => [0; 3],
                    true => [0, 1, 2].map(|c| unit8(p[c], lo[c], hi[c])),
                })
                .collect();
            let axis = |c: usize| match lo[c] <= hi[c] {
                true => format!("{:.3} .. {:.3}", lo[c], hi[c]),
                false => "-".to_string(),
            };
            (
                rgb,
                format!(
                    "view-space position: r = x {}, g = y {}, b = z {}",
                    axis(0),
                    axis(1),
                    axis(2)
                ),
            )
        }
        View::Normal => {
            let g = gbuffer()?;
            let rgb = g
                .normal
                .iter()
                .zip(&g.ids)
                .map(|(n, ids)| match ids[0] {
                    0 => [0; 3],
                    _ => [0, 1, 2].map(|c| unit8(n[c], -1.0, 1.0)),
                })
                .collect();
            (rgb, "view-space normal: rgb = n / 2 + 1/2".to_string())
        }
        View::Material | View::Object => {
            let g = gbuffer()?;
            let rgb = g
                .ids
                .iter()
                .map(|ids| match (ids[0], view) {
                    (0, _) => [0; 3],
                    (_, View::Material) => palette(ids[2]),
                    (id, _) => palette(id - 1),
                })
                .collect();
            let what = if view == View::Material {
                "material"
            } else {
                "object"
            };
            (rgb, format!("{what} ids, one colour each (black: nothing)"))
        }
        View::Lights | View::Tiles => {
            let values = heatmap::lights_per_pixel(out, lights);
            let (mut rgb, (_, hi)) = heatmap::colours(&values, heatmap::Scale::Linear);
            let mut legend = format!("lights per pixel 0 .. {hi:.0} (viridis; grey: no loop)");
            if view == View::Tiles {
                match out.report.culling {
                    Some(c) => {
                        // Level-2 tiles: the lighting's workgroups, each with its light list.
                        let side = c.tile_px.1.max(1);
                        draw_grid(&mut rgb, width, side, side);
                        let kind = match c.slices {
                            1 => "tiles".to_string(),
                            s => format!("tiles x {s} depth slices (clusters)"),
                        };
                        legend = format!(
                            "{} culling, {side}x{side} px {kind}; {legend}",
                            c.culling.name()
                        );
                    }
                    None => legend = format!("no culling (no tiles); {legend}"),
                }
            }
            (rgb, legend)
        }
        View::Bound => {
            let values = heatmap::bound_per_pixel(out);
            let scale = heatmap::Scale::Log { decades: 6 };
            let (rgb, (lo, hi)) = heatmap::colours(&values, scale);
            let p = |x: f64| crate::math::plain_digits(x, 3);
            let legend = match out.report.culling {
                Some(_) if hi > 0.0 => format!(
                    "certified bound of what culling dropped {} .. {} (log, viridis)",
                    p(lo),
                    p(hi)
                ),
                Some(_) => "certified bound of what culling dropped: 0 everywhere".to_string(),
                None => "certified bound: 0 (no culling, nothing dropped)".to_string(),
            };
            (rgb, legend)
        }
    };
    Ok(Picture {
        width,
        height,
        rgb,
        legend,
    })
}

/// `x` from `[lo, hi]` to a byte (the middle when the range is one value; 0 for NaN).
fn unit8(x: f32, lo: f32, hi: f32) -> u8 {
    if !x.is_finite() {
        return 0;
    }
    let t = if hi > lo { (x - lo) / (hi - lo) } else { 0.5 };
    (t.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

/// A colour per id: the golden-angle hue walk, so neighbouring ids differ strongly.
fn palette(id: u32) -> [u8; 3] {
    let hue = (id as f64 * 0.618_033_988_749_895).fract() * 6.0;
    let (k, f) = (hue.floor() as u32, hue.fract());
    let (hi, lo) = (230.0, 60.0);
    let up = lo + f * (hi - lo);
    let down = hi - f * (hi - lo);
    let c = match k {
        0 => [hi, up, lo],
        1 => [down, hi, lo],
        2 => [lo, hi, up],
        3 => [lo, down, hi],
        4 => [up, lo, hi],
        _ => [hi, lo, down],
    };
    c.map(|v: f64| v.round() as u8)
}

/// Darken the pixels on tile edges (every `tw`-th column and `th`-th row) by half.
fn draw_grid(rgb: &mut [[u8; 3]], width: u32, tw: u32, th: u32) {
    for (i, p) in rgb.iter_mut().enumerate() {
        let (x, y) = (i as u32 % width, i as u32 / width);
        if x % tw == 0 || y % th == 0 {
            *p = p.map(|c| c / 2);
        }
    }
}

/// `picture` as PNG bytes.
pub fn png(picture: &Picture) -> Result<Vec<u8>> {
    let bytes: Vec<u8> = picture.rgb.iter().flatten().copied().collect();
    crate::output::png_rgb(picture.width, picture.height, bytes)
        .map_err(|e| Error::Invalid(format!("view picture: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_have_unique_names_and_step_in_a_ring() {
        for v in View::ALL {
            assert_eq!(View::parse(v.name()).unwrap(), v);
            assert_eq!(v.step(true).step(false), v);
        }
        assert_eq!(View::Tiles.step(true), View::Lit);
        assert!(View::parse("depth").is_err());
    }

    #[test]
    fn palette_separates_neighbours_and_grid_marks_edges() {
        for id in 0..16 {
            let (a, b) = (palette(id), palette(id + 1));
            let d: i32 = (0..3).map(|c| (a[c] as i32 - b[c] as i32).abs()).sum();
            assert!(d > 60, "ids {id} and {} look alike: {a:?} {b:?}", id + 1);
        }
        let mut rgb = vec![[200u8; 3]; 8 * 4];
        draw_grid(&mut rgb, 8, 4, 2);
        assert_eq!(rgb[0], [100; 3]);
        assert_eq!(rgb[1], [100; 3]); // row 0
        assert_eq!(rgb[8 + 1], [200; 3]);
        assert_eq!(rgb[8 + 4], [100; 3]); // column 4
        assert_eq!(rgb[2 * 8 + 1], [100; 3]); // row 2
        assert_eq!(unit8(0.0, -1.0, 1.0), 128);
        assert_eq!(unit8(f32::NAN, 0.0, 1.0), 0);
        assert_eq!(crate::output::srgb8([1.0, 0.0, 0.5, 1.0]), [255, 0, 188]);
    }
}
