//! `view`: the scene in a window (`deferred_phong::viewer`), interactive, or scripted for
//! tests (`--frames N --screenshot FILE.png --keys ...`).

use std::path::PathBuf;

use clap::Args as ClapArgs;
use deferred_phong::tools::views::View;
use deferred_phong::viewer::{self, input, Display, ViewerOptions};
use deferred_phong::{output, Error, Result};

use super::{check_destinations, finish, print_json, DeviceArgs, SceneArgs, Ui};

#[derive(ClapArgs, Clone)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub device: DeviceArgs,
    /// Render N frames, then close (scripted: the animation starts paused, no input is
    /// needed); with --keys and no --frames, one more frame than keys.
    #[arg(long, value_name = "N")]
    pub frames: Option<u32>,
    /// Write the last presented image to FILE.png when the run ends.
    #[arg(long, value_name = "FILE.png")]
    pub screenshot: Option<PathBuf>,
    /// Play these keys, one after each frame, comma-separated: key names (v, shift+v, 1-8, c,
    /// ], [, b, p, l, k, space, r, w, a, s, d, q, e, +, -, h, esc) and wait, resize:WxH,
    /// orbit:DX:DY, look:DX:DY, view:NAME.
    #[arg(long, value_name = "KEYS")]
    pub keys: Option<String>,
    /// The view to start in: lit, position, normal, material, object, lights, bound, tiles.
    #[arg(long, value_name = "NAME", default_value = "lit")]
    pub view: String,
    /// Present without waiting for the display's refresh (MAILBOX or IMMEDIATE where
    /// offered), to see the renderer's own frame rate.
    #[arg(long)]
    pub no_vsync: bool,
    /// Print one JSON object with what the run did when it ends.
    #[arg(long)]
    pub json: bool,
}

pub fn exec(ui: Ui, a: &Args) -> Result<bool> {
    let script = match &a.keys {
        Some(k) => input::parse_script(k)?,
        None => Vec::new(),
    };
    let view = View::parse(&a.view)?;
    let frames = match (a.frames, a.keys.is_some()) {
        (Some(n), _) => Some(n),
        (None, true) => Some(script.len() as u32 + 1),
        (None, false) => None,
    };
    if let Some(path) = &a.screenshot {
        if output::ImageFormat::from_path(path)? != output::ImageFormat::Png {
            return Err(Error::Invalid(format!(
                "--screenshot {}: the screenshot is a PNG (name it .png)",
                path.display()
            )));
        }
        if frames.is_none() {
            return Err(Error::Invalid(
                "--screenshot writes the last frame of a scripted run: give --frames N".into(),
            ));
        }
        check_destinations(&[("--screenshot", path.as_path())])?;
    }
    let viewer_options = ViewerOptions {
        title: format!("deferred-phong: {}", a.scene.name()),
        frames,
        script,
        screenshot: a.screenshot.clone(),
        view,
        vsync: !a.no_vsync,
        play: frames.is_none(),
        verbose: !ui.quiet && !a.json,
    };
    // Refused before a window opens.
    viewer_options.check()?;
    let scene = a.scene.load()?;
    // The display first: the instance needs its surface extensions.
    let display = Display::open()?;
    let options = display.context_options(deferred_phong::vk::ContextOptions {
        validate: a.device.validate,
        device: a.device.device.clone(),
        ..Default::default()
    })?;
    let ctx = deferred_phong::vk::Context::new(&options)?;
    let (scene, _) = super::planned(ui, &ctx, &scene, a.scene.recalibrate)?;
    let report = viewer::run(display, &ctx, scene.into_owned(), viewer_options);
    // Validation messages count even when the run failed, but the run's error comes first.
    let finished = finish(ctx);
    let report = report?;
    finished?;
    if let (Some(n), Some(path)) = (frames, &a.screenshot) {
        if report.frames < n as u64 {
            log::warn!(
                "the window closed after {} of {n} frames: {} was not written",
                report.frames,
                path.display()
            );
        }
    }
    let t = report.timings.as_ref();
    let finite = |x: f64| x.is_finite().then_some(x);
    if a.json {
        print_json(&serde_json::json!({
            "frames": report.frames,
            "width": report.width,
            "height": report.height,
            "view": report.view.map(View::name),
            "frame_ms": finite(report.frame_ms),
            "gpu_ms": finite(report.gpu_ms),
            "gpu_frames": report.gpu_frames,
            "passes": t.map(|t| &t.passes),
            "resizes": report.swapchain_recreations,
            "screenshot": a.screenshot.as_ref().map(|p| p.display().to_string()),
        }));
    } else {
        let ms = |x: f64| finite(x).map_or("-".to_string(), |x| format!("{x:.1}"));
        ui.say(&format!(
            "view: {} frames, last {}x{} ({}); means over the run: {} ms/frame, GPU {} ms \
             ({} frames timed)",
            report.frames,
            report.width,
            report.height,
            report.view.map_or("-", View::name),
            ms(report.frame_ms),
            ms(report.gpu_ms),
            report.gpu_frames,
        ));
    }
    Ok(true)
}
