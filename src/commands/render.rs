//! `render`: one image (or a frame sequence) to PNG or EXR, with optional G-buffer and bound
//! images. Every destination is checked before rendering and the files of a single frame are
//! written all or none.

use std::path::{Path, PathBuf};

use clap::Args as ClapArgs;
use deferred_phong::frame::Frame;
use deferred_phong::output;
use deferred_phong::renderer::{self, RenderOptions, RenderOutput};
use deferred_phong::tools::heatmap;
use deferred_phong::tools::sequence::{frame_count, render_sequence};
use deferred_phong::tools::views::{self, View};
use deferred_phong::{Error, Result};

use super::{check_destinations, finish, print_json, DeviceArgs, SceneArgs, Ui};

#[derive(ClapArgs, Clone)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub device: DeviceArgs,
    /// Output image; the extension (.png or .exr) picks the format. A pattern with %d or %0Nd
    /// (e.g. frames/frame-%04d.png) writes a frame sequence: --frames frames, or the scene's
    /// [animation] frames.
    #[arg(long, default_value = "deferred-phong.png")]
    pub out: PathBuf,
    /// Render this many frames of the scene's [animation] (it loops) through one renderer.
    #[arg(long, value_name = "N")]
    pub frames: Option<u32>,
    /// Also write the G-buffer as linear EXR files PREFIX-position.exr, -normal.exr,
    /// -ids.exr (object id + 1, primitive id, material as floats) and -color.exr.
    #[arg(long, value_name = "PREFIX")]
    pub gbuffer: Option<PathBuf>,
    /// Write the per-pixel certified bound of what light culling dropped: FILE.exr as linear
    /// radiance (rgb; alpha: lights evaluated), FILE.png as a false-colour picture of its
    /// largest channel (log scale, with a colour bar).
    #[arg(long, value_name = "FILE.exr|FILE.png")]
    pub bound: Option<PathBuf>,
    /// Write the lights each pixel evaluated as a false-colour picture with a colour bar
    /// (grey: no light loop ran there).
    #[arg(long, value_name = "FILE.png")]
    pub heatmap: Option<PathBuf>,
    /// Write --out as this picture of the frame (PNG): lit (the default), position, normal,
    /// material, object, lights, bound or tiles, the views `deferred-phong view` shows.
    #[arg(long, value_name = "NAME", default_value = "lit")]
    pub view: String,
    /// Print one JSON object with the timings and counts instead of a summary line.
    #[arg(long)]
    pub json: bool,
    /// Render the frame once: no second, warm frame (for scenes whose frame takes long), so
    /// the GPU time reported includes the driver's first-use compiles and `compile_ms` is
    /// null.
    #[arg(long)]
    pub once: bool,
}

impl Default for Args {
    /// `deferred-phong` with no command: the built-in scene to deferred-phong.png.
    fn default() -> Self {
        Args {
            scene: SceneArgs::default(),
            device: DeviceArgs::default(),
            out: "deferred-phong.png".into(),
            frames: None,
            gbuffer: None,
            bound: None,
            heatmap: None,
            view: "lit".into(),
            json: false,
            once: false,
        }
    }
}

pub fn exec(ui: Ui, a: &Args) -> Result<bool> {
    let s = a.scene.load()?;
    let pattern = a.out.to_string_lossy().into_owned();
    let is_pattern = expand_pattern(&pattern, 0).is_some();
    let (frames, warnings) = frame_count(s.animation.as_ref(), a.frames, is_pattern);
    for w in &warnings {
        log::warn!("{w}");
    }
    match frames {
        None => single(ui, a, &s),
        Some(0) => Err(Error::Invalid("--frames must be at least 1".into())),
        Some(n) => sequence(ui, a, &s, n, &pattern),
    }
    .map(|()| true)
}

/// The G-buffer files of `prefix`, in the order [`encode_all`] writes them.
const GBUFFER_FILES: [&str; 4] = ["position", "normal", "ids", "color"];

fn gbuffer_paths(prefix: &Path) -> Vec<PathBuf> {
    GBUFFER_FILES
        .iter()
        .map(|name| {
            let mut p = prefix.as_os_str().to_owned();
            p.push(format!("-{name}.exr"));
            PathBuf::from(p)
        })
        .collect()
}

/// Encode every file `a` asks for from `image` (of a frame with `lights` non-ambient
/// lights): (path, bytes), nothing written yet.
fn encode_all(a: &Args, image: &RenderOutput, lights: usize) -> Result<Vec<(PathBuf, Vec<u8>)>> {
    let (w, h) = (image.width, image.height);
    let out = match View::parse(&a.view)? {
        View::Lit => output::encode_image(&a.out, w, h, &image.hdr)?,
        view => views::png(&views::pixels(view, image, lights)?)?,
    };
    let mut files = vec![(a.out.clone(), out)];
    if let (Some(prefix), Some(g)) = (&a.gbuffer, &image.gbuffer) {
        let ids: Vec<[f32; 4]> = g
            .ids
            .iter()
            .map(|i| [i[0] as f32, i[1] as f32, i[2] as f32, 1.0])
            .collect();
        let pixels = [&g.position, &g.normal, &ids, &g.color];
        for (path, pixels) in gbuffer_paths(prefix).into_iter().zip(pixels) {
            let bytes = output::encode_image(&path, w, h, pixels)?;
            files.push((path, bytes));
        }
    }
    if let Some(path) = &a.bound {
        let bytes = match output::ImageFormat::from_path(path)? {
            output::ImageFormat::Png => heatmap::picture(
                &heatmap::bound_per_pixel(image),
                w,
                h,
                heatmap::Scale::Log { decades: 6 },
                "certified bound (log)",
            )?,
            output::ImageFormat::Exr => {
                // Without culling nothing was dropped: the bound is 0 everywhere.
                let zero = vec![[0.0f32; 4]; image.hdr.len()];
                let b = image.report.bound.as_ref().unwrap_or(&zero);
                output::encode_image(path, w, h, b)?
            }
        };
        files.push((path.clone(), bytes));
    }
    if let Some(path) = &a.heatmap {
        let values = heatmap::lights_per_pixel(image, lights);
        let title = "lights per pixel";
        let bytes = heatmap::picture(&values, w, h, heatmap::Scale::Linear, title)?;
        files.push((path.clone(), bytes));
    }
    Ok(files)
}

fn single(ui: Ui, a: &Args, s: &deferred_phong::scene::Scene) -> Result<()> {
    // Refuse bad names and unwritable places before doing any work.
    let format = output::ImageFormat::from_path(&a.out)?;
    let view = View::parse(&a.view)?;
    if view != View::Lit && format != output::ImageFormat::Png {
        return Err(Error::Invalid(format!(
            "--view {}: the picture is a PNG (name --out .png)",
            view.name()
        )));
    }
    if let Some(b) = &a.bound {
        output::ImageFormat::from_path(b)?;
    }
    if let Some(p) = &a.heatmap {
        if output::ImageFormat::from_path(p)? != output::ImageFormat::Png {
            return Err(Error::Invalid(format!(
                "--heatmap {}: the picture is a PNG (name it .png)",
                p.display()
            )));
        }
    }
    let gb = a.gbuffer.as_deref().map(gbuffer_paths).unwrap_or_default();
    let destinations: Vec<(&str, &Path)> = [("--out", a.out.as_path())]
        .into_iter()
        .chain(gb.iter().map(|p| ("--gbuffer", p.as_path())))
        .chain(a.bound.as_deref().map(|p| ("--bound", p)))
        .chain(a.heatmap.as_deref().map(|p| ("--heatmap", p)))
        .collect();
    check_destinations(&destinations)?;
    let ctx = a.device.open()?;
    let (s, choice) = super::planned(ui, &ctx, s, a.scene.recalibrate)?;
    let s = s.as_ref();
    let options = RenderOptions {
        // The heatmap greys the pixels no light loop ran at: the G-buffer says which.
        read_gbuffer: a.gbuffer.is_some() || a.heatmap.is_some() || view.needs_gbuffer(),
        ..Default::default()
    };
    let spin = ui.spinner("rendering");
    // A second, warm frame gives the frame's own GPU time; the first one's extra is the
    // compile time (llvmpipe compiles each shader at its first dispatch).
    let frame = Frame::new(s);
    let rendered = match a.once {
        false => renderer::render_warm(&ctx, &frame, &options).map(|(i, f)| (i, Some(f))),
        true => renderer::render_frame(&ctx, &frame, &options).map(|i| (i, None)),
    };
    spin.finish_and_clear();
    let (image, first) = rendered?;
    let device = ctx.device_name().to_string();
    finish(ctx)?;
    output::write_all_or_nothing(&encode_all(a, &image, frame.non_ambient_lights())?)?;
    let t = image.timings.clone().unwrap_or_default();
    let culling = image.report.culling.map_or("none", |p| p.culling.name());
    if a.json {
        print_json(&serde_json::json!({
            "out": a.out.display().to_string(),
            "width": image.width,
            "height": image.height,
            "objects": s.objects.len(),
            "lights": s.lights.len(),
            "light_batches": image.report.batches.count,
            "device": device,
            "frames": 1,
            "gpu_ms": image.timings.as_ref().map(|t| t.frame_ms),
            "compile_ms": first.map(|f| f.compile_ms),
            "first_frame_gpu_ms": first.map_or(
                image.timings.as_ref().map(|t| t.frame_ms),
                |f| f.first_gpu_ms
            ),
            "shader_compiles": first.map(|f| f.shader_compiles),
            "gbuffer_ms": image.timings.as_ref().map(|t| t.gbuffer_ms),
            "lighting_ms": image.timings.as_ref().map(|t| t.lighting_min_ms()),
            "passes": t.passes,
            "saturated_pixels": image.report.saturated_pixels,
            "culling": culling,
            "cull_ms": image.timings.as_ref().map(|t| t.cull_ms),
            "bound_max": image.report.bound_max(),
            "lists_overflowed": image.report.lists_overflowed,
            "loop_limited_records": image.report.loop_limited_records,
            "tree": image.report.tree,
            "max_error": choice.as_ref().map(|c| c.to_json()),
        }));
    } else {
        let ms = image
            .timings
            .as_ref()
            .map(|t| match first {
                Some(f) => format!(
                    ", GPU {:.2} ms (first use: {:.0} ms of compiles)",
                    t.frame_ms, f.compile_ms
                ),
                None => format!(
                    ", GPU {:.2} ms (first frame, compiles included)",
                    t.frame_ms
                ),
            })
            .unwrap_or_default();
        let cull = match image.report.culling {
            Some(_) => format!(
                ", culling {culling} (certified bound {})",
                deferred_phong::math::plain_digits(image.report.bound_max() as f64, 3)
            ),
            None => ", culling none".into(),
        };
        let planned = choice.as_ref().map_or(String::new(), |c| {
            format!(
                "; max_error {}: {}{}",
                c.max_error.name(),
                c.chosen.label,
                if c.kept {
                    ""
                } else {
                    " (NOT kept: explicit knobs)"
                }
            )
        });
        ui.say(&format!(
            "{}: {}x{}, {} objects, {} lights on {device}{ms}{cull}{planned}",
            a.out.display(),
            image.width,
            image.height,
            s.objects.len(),
            s.lights.len(),
        ));
    }
    Ok(())
}

fn sequence(
    ui: Ui,
    a: &Args,
    s: &deferred_phong::scene::Scene,
    n: u32,
    pattern: &str,
) -> Result<()> {
    if a.gbuffer.is_some() || a.bound.is_some() || a.heatmap.is_some() || a.view != "lit" {
        return Err(Error::Invalid(
            "--gbuffer, --bound, --heatmap and --view write one frame; drop --frames (or the %d \
             in --out)"
                .into(),
        ));
    }
    let name = |k: u32| {
        expand_pattern(pattern, k)
            .map(PathBuf::from)
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "--out {pattern:?}: with --frames it needs one %d or %0Nd for the frame \
                     number, e.g. frames/frame-%04d.png"
                ))
            })
    };
    output::ImageFormat::from_path(&name(0)?)?;
    check_destinations(&[("--out", name(0)?.as_path())])?;
    let ctx = a.device.open()?;
    // One plan for the sequence, made on its first frame.
    let (s, _) = super::planned(ui, &ctx, s, a.scene.recalibrate)?;
    let s = s.as_ref();
    let bar = ui.bar(n as u64, "rendering frames");
    let report = render_sequence(&ctx, s, n, |k, image| {
        output::write_image(&name(k)?, image.width, image.height, &image.hdr)?;
        bar.inc(1);
        Ok(())
    });
    bar.finish_and_clear();
    let report = report?;
    finish(ctx)?;
    if a.json {
        print_json(&report.to_json(Some(pattern)));
    } else {
        ui.say(&format!(
            "{pattern}: {} frames {}x{}, steady {:.2} ms/frame (GPU {:.2} ms) on {}",
            report.frames,
            report.width,
            report.height,
            report.steady_frame_ms,
            report.steady_gpu_ms,
            report.device
        ));
    }
    Ok(())
}

/// `frame-%04d.png` with k = 7 -> `frame-0007.png`; `%d` -> `7`; `%%` -> `%`. `None` when the
/// text has no frame-number pattern (or two).
pub fn expand_pattern(pattern: &str, k: u32) -> Option<String> {
    let mut out = String::new();
    let mut chars = pattern.chars().peekable();
    let mut found = false;
    while let Some(c) = chars.next() {
        if c != '%' {
            out.push(c);
            continue;
        }
        if chars.peek() == Some(&'%') {
            chars.next();
            out.push('%');
            continue;
        }
        let mut spec = String::new();
        while let Some(&d) = chars.peek() {
            if d.is_ascii_digit() {
                spec.push(d);
                chars.next();
            } else {
                break;
            }
        }
        if chars.next() != Some('d') || found {
            return None;
        }
        found = true;
        let zero = spec.starts_with('0');
        let width: usize = spec.parse().unwrap_or(0);
        out.push_str(&if zero {
            format!("{k:0width$}")
        } else {
            format!("{k:width$}")
        });
    }
    found.then_some(out)
}

#[cfg(test)]
mod tests {
    use super::expand_pattern;

    #[test]
    fn frame_patterns() {
        assert_eq!(
            expand_pattern("f-%04d.png", 7).as_deref(),
            Some("f-0007.png")
        );
        assert_eq!(expand_pattern("f%d.exr", 12).as_deref(), Some("f12.exr"));
        assert_eq!(
            expand_pattern("100%%-%d.png", 3).as_deref(),
            Some("100%-3.png")
        );
        assert_eq!(expand_pattern("f.png", 1), None);
        assert_eq!(expand_pattern("%d-%d.png", 1), None);
        assert_eq!(expand_pattern("%s.png", 1), None);
    }
}
