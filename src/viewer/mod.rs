//! `deferred-phong view`: the renderer in a window, as a host renderer would embed it.
//!
//! The pieces, in the order a frame meets them:
//! - [`Display`]: the windowing system's connection (winit's event loop), opened before the
//!   device because the instance needs its surface extensions
//!   ([`Display::context_options`]);
//! - the window and its surface, made when the event loop starts
//!   ([`crate::vk::surface::Surface`]);
//! - [`present::Presenter`]: the swapchain, the viewer's command buffer, fence and semaphore,
//!   the HDR image the [`Renderer`] records into, and the blit or copy into the swapchain
//!   image;
//! - the viewer's state: the camera ([`camera`]), the view ([`crate::tools::views`]), the
//!   knobs on keys and the script ([`input`]), the live figures in the title.
//!
//! Every frame: the viewer builds the [`Frame`] at the swapchain's size from the scene, its
//! camera and knobs; the lit view asks the renderer to record into the viewer's command
//! buffer (`Renderer::record`); every other view renders with the G-buffer read back
//! (`Renderer::render_frame`) and shows the picture `render --view` writes. The lit view's
//! figures (lights per pixel, bound) come from a read-back frame rendered after each change
//! and every two seconds.
//!
//! Frames in flight: [`FRAMES_IN_FLIGHT`], the presenter's ring and the renderer's slots
//! alike; before the renderer renders a read-back frame of its own, the viewer waits for the
//! frames in flight. A window made smaller lets the renderer's larger targets go
//! (`Renderer::fit_targets`).
//!
//! Teardown: the presenter (swapchain, then surface), the renderer, then the window, and a
//! check that no allocation is left; the caller then finishes the context (device, instance),
//! where the validation layer reports any object left alive.

pub mod camera;
pub mod input;
pub mod present;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use ash::vk;
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use winit::window::{Window, WindowId};

use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::renderer::{RenderOptions, RenderOutput, Renderer, Timings};
use crate::scene::Scene;
use crate::settings::{Culling, LightBudget, Precision, SpecularModel};
use crate::tools::views::{self, View};
use crate::vk::{Context, ContextOptions};
use camera::CameraControl;
use input::Action;
use present::{Content, Presenter};

/// Frames the viewer records before the first of them completes: the host builds and
/// records the next frame while the GPU runs this one (`bench frames` measures what that
/// gains on a device).
pub const FRAMES_IN_FLIGHT: usize = 2;

/// The windowing system's connection.
pub struct Display {
    event_loop: EventLoop<()>,
}

impl Display {
    /// Connect to the display `DISPLAY` (X11) or `WAYLAND_DISPLAY` names.
    pub fn open() -> Result<Display> {
        let set = |v: &str| std::env::var_os(v).is_some_and(|x| !x.is_empty());
        if !set("DISPLAY") && !set("WAYLAND_DISPLAY") {
            return Err(Error::NoVulkan(
                "no display: DISPLAY and WAYLAND_DISPLAY are unset (run it on a desktop, or \
                 under Xvfb: xvfb-run deferred-phong view)"
                    .into(),
            ));
        }
        let event_loop = EventLoop::new().map_err(|e| {
            // winit's text starts with the source location of its check: keep the reason.
            let text = e.to_string();
            let reason = text.rsplit(": ").next().unwrap_or(&text).to_string();
            let name = |v: &str| std::env::var(v).ok().filter(|x| !x.is_empty());
            let which = name("WAYLAND_DISPLAY")
                .map(|d| format!("Wayland display {d}"))
                .or_else(|| name("DISPLAY").map(|d| format!("X display {d}")))
                .unwrap_or_default();
            Error::NoVulkan(format!("cannot open the {which}: {reason}"))
        })?;
        Ok(Display { event_loop })
    }

    /// `base` with the instance extensions a surface on this display needs and the
    /// swapchain extension.
    pub fn context_options(&self, base: ContextOptions) -> Result<ContextOptions> {
        let handle = self
            .event_loop
            .display_handle()
            .map_err(|e| Error::NoVulkan(format!("the display has no handle: {e}")))?;
        Ok(ContextOptions {
            instance_extensions: crate::vk::surface::instance_extensions(handle.as_raw())?,
            swapchain: true,
            ..base
        })
    }
}

/// How the viewer runs.
#[derive(Clone, Debug)]
pub struct ViewerOptions {
    /// The window title's first part (the scene's name).
    pub title: String,
    /// Render this many frames, then close (scripted mode); `None`: until the window closes.
    pub frames: Option<u32>,
    /// One action applied after each frame (scripted mode).
    pub script: Vec<Action>,
    /// Write the last presented image here (PNG) when the run ends.
    pub screenshot: Option<PathBuf>,
    pub view: View,
    /// FIFO presentation (otherwise MAILBOX or IMMEDIATE where offered).
    pub vsync: bool,
    /// Start with the animation playing.
    pub play: bool,
    /// Print the key help and each change on stdout.
    pub verbose: bool,
}

impl ViewerOptions {
    /// Refuse what cannot run: no frames, or more script entries than frames to apply them
    /// after (the command calls this before it opens a window).
    pub fn check(&self) -> Result<()> {
        if let Some(n) = self.frames {
            if n == 0 {
                return Err(Error::Invalid("--frames must be at least 1".into()));
            }
            if self.script.len() >= n as usize {
                return Err(Error::Invalid(format!(
                    "--keys has {} entries, each applied after a frame: --frames must be more \
                     (got {n})",
                    self.script.len()
                )));
            }
        }
        Ok(())
    }
}

/// What a run did.
#[derive(Clone, Debug, Default)]
pub struct ViewerReport {
    pub frames: u64,
    pub width: u32,
    pub height: u32,
    /// The view of the last frame.
    pub view: Option<View>,
    /// Mean wall time between frames on the host over the run, milliseconds (NaN with one
    /// frame: there is no interval).
    pub frame_ms: f64,
    /// Mean GPU time of the frames whose timings arrived ([`ViewerReport::gpu_frames`]), each
    /// frame's own (NaN if none did).
    pub gpu_ms: f64,
    pub gpu_frames: u64,
    /// The newest GPU timings of the last view's own frames.
    pub timings: Option<Timings>,
    pub swapchain_recreations: u64,
}

/// A running mean.
#[derive(Clone, Copy, Debug, Default)]
struct Mean {
    sum: f64,
    n: u64,
}

impl Mean {
    fn add(&mut self, x: f64) {
        if x.is_finite() {
            self.sum += x;
            self.n += 1;
        }
    }

    fn get(&self) -> f64 {
        match self.n {
            0 => f64::NAN,
            n => self.sum / n as f64,
        }
    }
}

/// Frame and GPU times, over the run (the report) and since the view shown was chosen (the
/// title), each GPU time that of the frame that drew the picture shown: a lit frame's record,
/// or a read-back view's own frame; never the lit view's measuring frames, nor an earlier
/// view's frame still completing.
#[derive(Clone, Debug, Default)]
struct Times {
    run_frame: Mean,
    run_gpu: Mean,
    view_frame: Mean,
    view_gpu: Mean,
    /// The renderer's frames that drew this view's pictures and whose timings have not
    /// arrived yet, oldest first.
    pending: std::collections::VecDeque<u64>,
    /// The newest timings of this view's frames.
    last: Option<Timings>,
}

impl Times {
    /// A new view: its own figures start now.
    fn new_view(&mut self) {
        self.view_frame = Mean::default();
        self.view_gpu = Mean::default();
        self.pending.clear();
        self.last = None;
    }

    fn interval(&mut self, ms: f64) {
        self.run_frame.add(ms);
        self.view_frame.add(ms);
    }

    /// Timings the renderer reports: counted once, if they are one of this view's frames.
    fn offer(&mut self, t: Timings) {
        if !self.pending.contains(&t.frame) {
            return;
        }
        self.pending.retain(|&f| f > t.frame);
        self.run_gpu.add(t.frame_ms);
        self.view_gpu.add(t.frame_ms);
        self.last = Some(t);
    }
}

/// Open a window on `display` and run the viewer on `scene` until it closes or the script
/// ends. The context must come from [`Display::context_options`].
pub fn run(
    display: Display,
    ctx: &Context,
    scene: Scene,
    mut options: ViewerOptions,
) -> Result<ViewerReport> {
    if !ctx.swapchain {
        return Err(Error::Invalid(
            "the viewer needs a context opened with Display::context_options".into(),
        ));
    }
    options.check()?;
    scene.validate("scene")?;
    let renderer = Renderer::with_frames_in_flight(ctx, FRAMES_IN_FLIGHT)?;
    let script = std::mem::take(&mut options.script).into_iter();
    let mut app = App {
        ctx,
        control: CameraControl::new(&scene.camera),
        scene,
        view: options.view,
        playing: options.play,
        options,
        renderer: Some(renderer),
        window: None,
        presenter: None,
        frame: None,
        anim_k: 0,
        script,
        waiting: None,
        frames: 0,
        cursor: None,
        buttons: (false, false),
        figures: Figures::default(),
        times: Times::default(),
        measure_at: None,
        error: None,
        report: ViewerReport::default(),
        last_frame: None,
        title_at: None,
        legend: (None, String::new()),
    };
    if app.options.verbose {
        println!("{}", input::HELP);
    }
    let ran = display.event_loop.run_app(&mut app);
    let App {
        mut presenter,
        renderer,
        window,
        error,
        mut report,
        times,
        ..
    } = app;
    report.frame_ms = times.run_frame.get();
    report.gpu_ms = times.run_gpu.get();
    report.gpu_frames = times.run_gpu.n;
    report.timings = times.last;
    if let Some(p) = presenter.as_mut() {
        p.destroy(ctx);
    }
    if let Some(r) = renderer {
        r.destroy(ctx);
    }
    drop(window);
    if let Some(e) = error {
        return Err(e);
    }
    // Closing is clean: everything the viewer and its renderer allocated is back.
    let live = ctx.live_allocations();
    if !live.is_empty() {
        return Err(Error::Invalid(format!(
            "the viewer left {} allocation(s) alive: {}",
            live.len(),
            live.join(", ")
        )));
    }
    ran.map_err(|e| Error::NoVulkan(format!("the window's event loop failed: {e}")))?;
    Ok(report)
}

/// The figures of the last read-back frame (its G-buffer read back, so that brute-force
/// pixels are known too).
#[derive(Clone, Copy, Debug, Default)]
struct Figures {
    /// Mean and largest lights a pixel lit per fragment evaluated; `None` where no pixel ran
    /// a light loop (everything vertex-lit, or nothing drawn).
    lights: Option<(f64, f64)>,
    bound_max: f64,
    culling: Option<&'static str>,
}

impl Figures {
    fn of(out: &RenderOutput, lights: usize) -> Figures {
        let counts: Vec<f64> = crate::tools::heatmap::lights_per_pixel(out, lights)
            .into_iter()
            .filter(|v| v.is_finite())
            .collect();
        let n = counts.len();
        Figures {
            lights: (n > 0).then(|| {
                let mean = counts.iter().sum::<f64>() / n as f64;
                (mean, counts.iter().copied().fold(0.0, f64::max))
            }),
            bound_max: out.report.bound_max() as f64,
            culling: Some(out.report.culling.map_or("none", |c| c.culling.name())),
        }
    }

    /// "lights/px 3 mean, 3 max" (or "lights/px -" without a light loop).
    fn lights_text(&self) -> String {
        match self.lights {
            Some((mean, max)) => format!("lights/px {mean:.1} mean, {max:.0} max"),
            None => "lights/px - (no pixel lit per fragment)".into(),
        }
    }
}

struct App<'a> {
    ctx: &'a Context,
    scene: Scene,
    options: ViewerOptions,
    control: CameraControl,
    renderer: Option<Renderer>,
    window: Option<Window>,
    presenter: Option<Presenter>,
    frame: Option<Frame>,
    view: View,
    playing: bool,
    anim_k: u32,
    script: std::vec::IntoIter<Action>,
    /// A scripted resize: the size asked for, and when to give up.
    waiting: Option<((u32, u32), Instant)>,
    frames: u64,
    cursor: Option<(f64, f64)>,
    /// Left, right mouse buttons held.
    buttons: (bool, bool),
    figures: Figures,
    times: Times,
    /// When the lit view's figures are next measured (`None`: now).
    measure_at: Option<Instant>,
    error: Option<Error>,
    report: ViewerReport,
    last_frame: Option<Instant>,
    title_at: Option<Instant>,
    /// The last picture's view and what its colours mean (the title shows it).
    legend: (Option<View>, String),
}

impl App<'_> {
    fn fail(&mut self, event_loop: &ActiveEventLoop, e: Error) {
        if self.error.is_none() {
            self.error = Some(e);
        }
        event_loop.exit();
    }

    fn say(&self, text: &str) {
        if self.options.verbose {
            println!("{text}");
        }
    }

    fn open_window(&mut self, event_loop: &ActiveEventLoop) -> Result<()> {
        let r = &self.scene.render;
        let attributes = Window::default_attributes()
            .with_title(self.options.title.clone())
            .with_inner_size(PhysicalSize::new(r.width, r.height));
        let window = event_loop
            .create_window(attributes)
            .map_err(|e| Error::NoVulkan(format!("cannot open a window: {e}")))?;
        let handles = window
            .display_handle()
            .and_then(|d| window.window_handle().map(|w| (d.as_raw(), w.as_raw())));
        let (display, handle) =
            handles.map_err(|e| Error::NoVulkan(format!("the window has no handle: {e}")))?;
        // SAFETY: the handles come from a live window, which outlives the surface: `run`
        // destroys the presenter (and its surface) before it drops the window.
        let surface = unsafe { crate::vk::surface::Surface::new(self.ctx, display, handle) }?;
        self.presenter = Some(Presenter::new(
            self.ctx,
            surface,
            self.options.vsync,
            FRAMES_IN_FLIGHT,
        )?);
        self.window = Some(window);
        Ok(())
    }

    /// Apply one action to the viewer's state.
    fn apply(&mut self, event_loop: &ActiveEventLoop, action: Action) -> Result<()> {
        let r = &mut self.scene.render;
        let message = match action {
            Action::StepView(forward) => {
                self.view = self.view.step(forward);
                self.times.new_view();
                format!("view: {}", self.view.name())
            }
            Action::ShowView(v) => {
                if v != self.view {
                    self.times.new_view();
                }
                self.view = v;
                format!("view: {}", v.name())
            }
            Action::Culling => {
                r.culling = match r.culling {
                    Culling::Auto => Culling::None,
                    Culling::None => Culling::Tiled,
                    Culling::Tiled => Culling::Clustered,
                    Culling::Clustered => Culling::Auto,
                };
                format!("culling: {}", r.culling.name())
            }
            Action::Budget(up) => {
                let step = |x: f64| match (up, x) {
                    (true, 0.0) => 1e-4,
                    (true, x) => x * 4.0,
                    // Below the first step up: back to 0 (only what contributes nothing).
                    (false, x) if x / 4.0 < 1e-4 => 0.0,
                    (false, x) => x / 4.0,
                };
                r.light_budget = match r.light_budget {
                    LightBudget::Error(e) => LightBudget::Error(step(e)),
                    LightBudget::Cutoff(t) => LightBudget::Cutoff(step(t)),
                    LightBudget::Relative(e, k) => LightBudget::Relative(step(e), k),
                };
                match r.light_budget {
                    LightBudget::Cutoff(t) => format!("light_cutoff: {}", crate::math::plain(t)),
                    b => format!(
                        "light_error: {}",
                        crate::math::plain(b.absolute().unwrap_or(0.0))
                    ),
                }
            }
            Action::Specular => {
                r.specular = match r.specular {
                    SpecularModel::Phong => SpecularModel::Blinn,
                    SpecularModel::Blinn => SpecularModel::Phong,
                };
                format!("specular: {}", specular_name(r.specular))
            }
            Action::Precision => {
                let k = &mut r.knobs;
                let order = [Precision::F32, Precision::F16, Precision::F64];
                let offered = |p: Precision| match p {
                    Precision::F16 => self.ctx.float16,
                    Precision::F64 => self.ctx.float64,
                    Precision::F32 => true,
                };
                let at = order.iter().position(|&p| p == k.precision).unwrap_or(0);
                k.precision = (1..=3)
                    .map(|i| order[(at + i) % 3])
                    .find(|&p| offered(p))
                    .unwrap_or(Precision::F32);
                format!("precision: {}", crate::settings::name_of(&k.precision))
            }
            Action::Lights(more) => {
                if self.scene.clouds.is_empty() {
                    "this scene has no [[light_cloud]] to grow or shrink".to_string()
                } else {
                    for i in 0..self.scene.clouds.len() {
                        let n = self.scene.clouds[i].count;
                        let n = if more {
                            n.saturating_mul(2)
                        } else {
                            (n / 2).max(1)
                        };
                        if let Err(e) = self.scene.set_cloud_count(i, n) {
                            self.say(&format!("light cloud {i}: {e}"));
                        }
                    }
                    format!("lights: {}", self.scene.lights.len())
                }
            }
            Action::Play => {
                self.playing = !self.playing;
                match (self.playing, &self.scene.animation) {
                    (_, None) => "this scene has no [animation]".to_string(),
                    (true, _) => "animation: playing".to_string(),
                    (false, _) => "animation: paused".to_string(),
                }
            }
            Action::ResetCamera => {
                self.control.reset();
                "camera: the scene's".to_string()
            }
            Action::Fly(f, r, u) => {
                self.control.fly(f as f64, r as f64, u as f64);
                return Ok(());
            }
            Action::Zoom(s) => {
                self.control.zoom(s);
                return Ok(());
            }
            Action::Orbit(dx, dy) => {
                self.control.orbit(dx, dy);
                return Ok(());
            }
            Action::Look(dx, dy) => {
                self.control.look(dx, dy);
                return Ok(());
            }
            Action::Resize(w, h) => {
                if let Some(window) = &self.window {
                    let _ = window.request_inner_size(PhysicalSize::new(w, h));
                }
                self.waiting = Some(((w, h), Instant::now() + Duration::from_secs(10)));
                format!("resize: {w}x{h}")
            }
            Action::Wait => return Ok(()),
            Action::Help => input::HELP.to_string(),
            Action::Quit => {
                event_loop.exit();
                return Ok(());
            }
        };
        // A knob or the scene changed: measure the figures again.
        self.measure_at = None;
        self.say(&message);
        Ok(())
    }

    /// The scene as this frame shows it: the viewer's camera and knobs, the animation's
    /// frame, the window's size.
    fn scene_now(&self, extent: vk::Extent2D) -> Scene {
        let mut s = self.scene.clone();
        s.camera = self.control.camera.clone();
        s.render.width = extent.width;
        s.render.height = extent.height;
        match self.scene.animation {
            Some(_) => s.at_frame(self.anim_k),
            None => s,
        }
    }

    /// Render and present one frame; `Ok(false)` when nothing could be drawn now.
    fn draw(&mut self) -> Result<bool> {
        let Some(size) = self.window.as_ref().map(Window::inner_size) else {
            return Ok(false);
        };
        if size.width == 0 || size.height == 0 {
            return Ok(false);
        }
        let wanted = vk::Extent2D {
            width: size.width,
            height: size.height,
        };
        let Some(presenter) = self.presenter.as_mut() else {
            return Ok(false);
        };
        let Some(extent) = presenter.begin(self.ctx, wanted)? else {
            return Ok(false);
        };
        if let Some(r) = self.renderer.as_mut() {
            let before = (self.report.width, self.report.height);
            if extent.width < before.0 || extent.height < before.1 {
                // The window shrank: the renderer's targets follow it down.
                r.fit_targets(self.ctx, extent)?;
            }
        }
        let scene = self.scene_now(extent);
        match self.frame.as_mut() {
            Some(f) => f.update(&scene),
            None => self.frame = Some(Frame::new(&scene)),
        }
        let (Some(frame), Some(renderer), Some(presenter)) = (
            self.frame.as_ref(),
            self.renderer.as_mut(),
            self.presenter.as_mut(),
        ) else {
            return Ok(false);
        };
        let lights = frame.non_ambient_lights();
        let last = self.frames + 1 == self.options.frames.map_or(0, u64::from);
        let shot = last && self.options.screenshot.is_some();
        let now = Instant::now();
        let rgb = match self.view {
            View::Lit => {
                if self.measure_at.is_none_or(|t| now >= t) {
                    // The lit view records without reading back: a read-back frame gives
                    // the figures (its G-buffer too, so that brute-force pixels count). The
                    // renderer's own frame comes after every frame in flight.
                    presenter.wait_all(self.ctx)?;
                    let options = RenderOptions {
                        read_gbuffer: true,
                        ..Default::default()
                    };
                    let out = renderer.render_frame(self.ctx, frame, &options)?;
                    self.figures = Figures::of(&out, lights);
                    self.measure_at = Some(now + Duration::from_secs(2));
                }
                let content = Content::Lit { renderer, frame };
                let rgb = presenter.finish(self.ctx, content, shot)?;
                if let (Some(r), Some(last)) = (self.renderer.as_ref(), self.renderer_frame()) {
                    self.times.pending.push_back(last);
                    // The newest completed frame's spans: this view's, or nothing.
                    if let Some(t) = r.last_timings(self.ctx)? {
                        self.times.offer(t);
                    }
                }
                rgb
            }
            view => {
                let options = RenderOptions {
                    read_gbuffer: true,
                    ..Default::default()
                };
                presenter.wait_all(self.ctx)?;
                let out = renderer.render_frame(self.ctx, frame, &options)?;
                self.figures = Figures::of(&out, lights);
                if let Some(t) = out.timings.clone() {
                    self.times.pending.push_back(t.frame);
                    self.times.offer(t);
                }
                let picture = views::pixels(view, &out, lights)?;
                let rgb = presenter.finish(self.ctx, Content::Picture(&picture), shot)?;
                if self.legend.0 != Some(view) && self.options.verbose {
                    // What the colours mean, once per view shown.
                    println!("{}: {}", view.name(), picture.legend);
                }
                self.legend = (Some(view), picture.legend);
                rgb
            }
        };
        if let Some(rgb) = rgb {
            self.write_screenshot(extent, rgb)?;
        }
        self.frames += 1;
        if self.playing {
            if let Some(a) = &self.scene.animation {
                self.anim_k = (self.anim_k + 1) % a.frames.max(1);
            }
        }
        if let Some(t) = self.last_frame {
            self.times
                .interval(now.duration_since(t).as_secs_f64() * 1e3);
        }
        self.last_frame = Some(now);
        self.report.frames = self.frames;
        self.report.width = extent.width;
        self.report.height = extent.height;
        self.report.view = Some(self.view);
        if self.title_at.is_none_or(|t| now >= t) {
            self.title_at = Some(now + Duration::from_millis(250));
            self.set_title();
        }
        Ok(true)
    }

    /// The number of the renderer's last recorded frame.
    fn renderer_frame(&self) -> Option<u64> {
        let n = self.renderer.as_ref()?.stats().frames;
        n.checked_sub(1)
    }

    /// The title: what the view's colours mean, then the figures of the view shown (mean
    /// frame and GPU time since it was chosen, its newest frame's passes).
    fn set_title(&self) {
        let Some(window) = &self.window else { return };
        let r = &self.scene.render;
        let f = &self.figures;
        let t = &self.times;
        let ms = |x: f64| match x.is_finite() {
            true => format!("{x:.1}"),
            false => "-".into(),
        };
        let passes = t.last.as_ref().map_or(String::new(), |l| {
            let p: Vec<String> = l
                .passes
                .iter()
                .map(|p| format!("{} {:.1}", p.name, p.ms))
                .collect();
            format!(": {}", p.join(", "))
        });
        window.set_title(&format!(
            "{} | {} | {} lights | {} ms/frame (GPU {} ms{passes}) | culling {} ({}) | {} | \
             bound {:.1e} | {} {}",
            self.options.title,
            match &self.legend {
                (Some(v), legend) if *v == self.view => legend.as_str(),
                _ => self.view.name(),
            },
            self.scene.lights.len(),
            ms(t.view_frame.get()),
            ms(t.view_gpu.get()),
            r.culling.name(),
            f.culling.unwrap_or("?"),
            f.lights_text(),
            f.bound_max,
            specular_name(r.specular),
            crate::settings::name_of(&r.knobs.precision),
        ));
    }

    fn write_screenshot(&self, extent: vk::Extent2D, rgb: Vec<[u8; 3]>) -> Result<()> {
        let Some(path) = &self.options.screenshot else {
            return Ok(());
        };
        let picture = views::Picture {
            width: extent.width,
            height: extent.height,
            rgb,
            legend: String::new(),
        };
        crate::output::write_atomically(path, &views::png(&picture)?)
    }

    /// After a frame: the next script entry, or the end of the run.
    fn advance(&mut self, event_loop: &ActiveEventLoop) -> Result<()> {
        if let Some(((w, h), deadline)) = self.waiting {
            let size = self.window.as_ref().map(|w| w.inner_size());
            if size.is_some_and(|s| (s.width, s.height) == (w, h)) {
                self.waiting = None;
            } else if Instant::now() > deadline {
                return Err(Error::NoVulkan(format!(
                    "the window was not resized to {w}x{h} within 10 s (it is {:?})",
                    size.map(|s| (s.width, s.height))
                )));
            } else {
                // Frames rendered while the window manager resizes do not count.
                self.frames -= 1;
                return Ok(());
            }
        }
        if self.options.frames.is_some_and(|n| self.frames >= n as u64) {
            event_loop.exit();
            return Ok(());
        }
        if let Some(a) = self.script.next() {
            self.apply(event_loop, a)?;
        }
        Ok(())
    }
}

fn specular_name(s: SpecularModel) -> &'static str {
    match s {
        SpecularModel::Phong => "phong",
        SpecularModel::Blinn => "blinn-phong",
    }
}

/// The name [`input::key_action`] knows a key by.
fn key_name(key: &Key) -> Option<String> {
    match key {
        Key::Named(NamedKey::Space) => Some("space".into()),
        Key::Named(NamedKey::Escape) => Some("esc".into()),
        Key::Character(c) => {
            let c = c.as_str();
            match c.chars().next() {
                Some(ch) if ch.is_ascii_uppercase() => {
                    Some(format!("shift+{}", ch.to_ascii_lowercase()))
                }
                _ => Some(c.to_string()),
            }
        }
        _ => None,
    }
}

impl ApplicationHandler for App<'_> {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.window.is_some() {
            return;
        }
        if let Err(e) = self.open_window(event_loop) {
            self.fail(event_loop, e);
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        let result = match event {
            WindowEvent::CloseRequested => {
                event_loop.exit();
                Ok(())
            }
            WindowEvent::Resized(_) => {
                if let Some(p) = self.presenter.as_mut() {
                    p.resized();
                }
                self.report.swapchain_recreations += 1;
                Ok(())
            }
            WindowEvent::RedrawRequested => match self.draw() {
                Ok(true) => self.advance(event_loop),
                Ok(false) => Ok(()),
                Err(e) => Err(e),
            },
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed => {
                let action = key_name(&event.logical_key)
                    .as_deref()
                    .and_then(input::key_action);
                match action {
                    // Held keys repeat only movement.
                    Some(a @ (Action::Fly(..) | Action::Zoom(_))) => self.apply(event_loop, a),
                    Some(a) if !event.repeat => self.apply(event_loop, a),
                    _ => Ok(()),
                }
            }
            WindowEvent::MouseInput { state, button, .. } => {
                let down = state == ElementState::Pressed;
                match button {
                    MouseButton::Left => self.buttons.0 = down,
                    MouseButton::Right => self.buttons.1 = down,
                    _ => {}
                }
                Ok(())
            }
            WindowEvent::CursorMoved { position, .. } => {
                let now = (position.x, position.y);
                let moved = self.cursor.map(|(x, y)| (now.0 - x, now.1 - y));
                self.cursor = Some(now);
                match (moved, self.buttons) {
                    (Some((dx, dy)), (true, _)) => self.apply(event_loop, Action::Orbit(dx, dy)),
                    (Some((dx, dy)), (false, true)) => self.apply(event_loop, Action::Look(dx, dy)),
                    _ => Ok(()),
                }
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let steps = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y as f64,
                    MouseScrollDelta::PixelDelta(p) => p.y / 50.0,
                };
                self.apply(event_loop, Action::Zoom(steps))
            }
            _ => Ok(()),
        };
        if let Err(e) = result {
            self.fail(event_loop, e);
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        // Render continuously while there is something to draw into; a minimized window
        // waits for the next event.
        match &self.window {
            Some(w) if w.inner_size().width > 0 && w.inner_size().height > 0 => {
                event_loop.set_control_flow(ControlFlow::Poll);
                w.request_redraw();
            }
            _ => event_loop.set_control_flow(ControlFlow::Wait),
        }
    }
}
