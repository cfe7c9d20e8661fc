//! The `deferred-phong` command line: parse arguments, call the library, print.
//!
//! Exit status follows diff(1) and grep(1): 0 success (for `check`: it passed), 1 `check` ran
//! and the images differ beyond tolerance, 2 trouble (bad input, no device, usage error).
//! Every error is one line on stderr starting `deferred-phong: error:`. Library diagnostics
//! go through `log` to stderr (`-v`, `-vv`, or `RUST_LOG`); progress bars appear on stderr
//! only when it is a terminal and `--quiet` is not given.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use clap::{ArgAction, Args, Parser, Subcommand};
use deferred_phong::renderer as render;
use deferred_phong::tools::bench;
use deferred_phong::tools::sequence::{render_sequence, SequenceReport};
use deferred_phong::{check, output, scene, vk, Error, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

#[derive(Parser)]
#[command(
    name = "deferred-phong",
    version,
    about = "Classic local lighting as a Vulkan compute-shader deferred shader. \
             With no command, renders the built-in scene to deferred-phong.png.",
    after_help = "Exit status: 0 success (check: passed), 1 check found images that differ \
                  beyond tolerance, 2 trouble (bad input, no device, usage error)."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Print nothing but errors and requested JSON; no progress bars.
    #[arg(short, long, global = true)]
    quiet: bool,
    /// More diagnostics on stderr: -v info, -vv debug, -vvv trace (RUST_LOG overrides).
    #[arg(short, long, global = true, action = ArgAction::Count)]
    verbose: u8,
}

/// The scene and its size.
#[derive(Args, Clone, Default)]
struct SceneArgs {
    /// Scene file (TOML); the built-in scene when omitted.
    scene: Option<PathBuf>,
    /// Override [render] width (pixels).
    #[arg(long)]
    width: Option<u32>,
    /// Override [render] height (pixels).
    #[arg(long)]
    height: Option<u32>,
    /// Override [render] culling: auto, none, tiled or clustered.
    #[arg(long, value_name = "MODE", value_parser = parse_culling)]
    culling: Option<scene::Culling>,
    /// Override [render] light_error: certified bound per pixel and channel (linear radiance)
    /// on what culling drops; 0 drops only lights that contribute exactly nothing.
    #[arg(long, value_name = "EPS", conflicts_with = "light_cutoff")]
    light_error: Option<f64>,
    /// Override [render] light_cutoff: drop each light whose own bound over a tile is below
    /// TAU (the usual engines' finite light ranges); the bound it costs is still certified.
    #[arg(long, value_name = "TAU")]
    light_cutoff: Option<f64>,
    /// Set an accuracy/speed knob, as in [render] (repeatable): precision=f32|f64|f16,
    /// pow=builtin|squaring|exp2, positions=stored|depth, normals=f32|oct16|oct8,
    /// hdr=f32|f16, tile=4|8|16, culling=..., light_error=EPS, light_cutoff=TAU
    /// (README, "Knobs").
    #[arg(long = "set", value_name = "KNOB=VALUE")]
    set: Vec<String>,
}

fn parse_culling(s: &str) -> std::result::Result<scene::Culling, String> {
    use scene::Culling::*;
    [Auto, None, Tiled, Clustered]
        .into_iter()
        .find(|c| c.name() == s)
        .ok_or_else(|| format!("{s:?} is not one of auto, none, tiled, clustered"))
}

/// Which device, and whether to validate.
#[derive(Args, Clone, Default)]
struct DeviceArgs {
    /// Enable VK_LAYER_KHRONOS_validation; any warning or error it reports fails the command.
    #[arg(long)]
    validate: bool,
    /// Use the first Vulkan device whose name contains this text (case-insensitive).
    #[arg(long, value_name = "NAME")]
    device: Option<String>,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene (or a frame sequence) to PNG (clamped, sRGB) or EXR (linear float).
    Render {
        #[command(flatten)]
        scene: SceneArgs,
        #[command(flatten)]
        device: DeviceArgs,
        /// Output image; the extension (.png or .exr) picks the format. With --frames, a
        /// pattern with %d or %0Nd for the frame number, e.g. frames/frame-%04d.png.
        #[arg(long, default_value = "deferred-phong.png")]
        out: PathBuf,
        /// Render this many frames of the scene's [animation] through one renderer.
        #[arg(long, value_name = "N")]
        frames: Option<u32>,
        /// Also write the G-buffer as linear EXR files PREFIX-position.exr, -normal.exr,
        /// -ids.exr (object id + 1, primitive id, material as floats) and -color.exr.
        #[arg(long, value_name = "PREFIX")]
        gbuffer: Option<PathBuf>,
        /// Write the per-pixel certified bound of what light culling dropped (rgb, linear
        /// radiance; alpha: lights evaluated) as a linear EXR file.
        #[arg(long, value_name = "FILE.exr")]
        bound: Option<PathBuf>,
        /// Print one JSON object with the timings and counts instead of a summary line.
        #[arg(long)]
        json: bool,
    },
    /// Render on the GPU and compare with the f64 CPU reference; exit 0 if it passes, 1 if not.
    Check {
        #[command(flatten)]
        scene: SceneArgs,
        #[command(flatten)]
        device: DeviceArgs,
        /// Print one JSON object instead of a summary.
        #[arg(long)]
        json: bool,
        /// Multiply every tolerance by S (0 demands bit-exact agreement with f64).
        #[arg(long, value_name = "S", default_value_t = 1.0)]
        tolerance_scale: f64,
        /// Compare only N seeded random per-fragment-lit pixels against the exact f64 sum over
        /// every light (for scenes too large for a full reference).
        #[arg(long, value_name = "N")]
        sample: Option<u32>,
    },
    /// Error against run time: render every configuration of the accuracy/speed knobs K times,
    /// hold each against one f64 reference, and write DIR/sweep.csv, sweep.json, pareto.svg and
    /// pareto.png, with a Markdown table on stdout (README, "Error against run time").
    Sweep {
        /// Scene file (TOML); the built-in scene when omitted.
        scene: Option<PathBuf>,
        /// Override [render] width (pixels).
        #[arg(long)]
        width: Option<u32>,
        /// Override [render] height (pixels).
        #[arg(long)]
        height: Option<u32>,
        /// Sweep KNOB over V1,V2,... (repeatable: the cross product is swept). Without any,
        /// each knob is swept alone through its default values (README, "Knobs").
        #[arg(long = "set", value_name = "KNOB=V1,V2,...")]
        set: Vec<String>,
        /// Timed renders per configuration (median and spread reported).
        #[arg(long, default_value_t = 5)]
        repeats: u32,
        /// Directory for sweep.csv, sweep.json, pareto.svg and pareto.png.
        #[arg(long, default_value = "sweep")]
        out: PathBuf,
        /// Compare only N seeded lit pixels against the f64 reference (large scenes).
        #[arg(long, value_name = "N")]
        sample: Option<u32>,
        /// Print sweep.json to stdout instead of the Markdown table.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        device: DeviceArgs,
    },
    /// Print the scene's plan: the passes that run, the attachments with formats and bytes per
    /// pixel, the culling choice, the defines of every shader, and what is left out and why.
    Plan {
        #[command(flatten)]
        scene: SceneArgs,
        #[command(flatten)]
        device: DeviceArgs,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Run the catalogue of stiff and extreme inputs; exit 0 if every case behaves, 1 if not.
    Stress {
        /// Print one JSON object per case instead of a table.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        device: DeviceArgs,
    },
    /// Benchmark: the lighting pass against a CPU loop, or (with --frames) a frame sequence.
    Bench {
        /// Scene for --frames (TOML); the built-in scene when omitted.
        scene: Option<PathBuf>,
        /// Render N frames through one renderer and report first/steady frame, GPU and host
        /// times, compiles and allocations after the first frame, and device memory.
        #[arg(long, value_name = "N")]
        frames: Option<u32>,
        /// Override [render] width for --frames.
        #[arg(long)]
        width: Option<u32>,
        /// Override [render] height for --frames.
        #[arg(long)]
        height: Option<u32>,
        /// Light counts to measure (lighting benchmark).
        #[arg(long, value_delimiter = ',', default_value = "1,16,256,4096")]
        lights: Vec<u32>,
        /// Timed repeats per case, after one warm-up; the fastest is reported (lighting benchmark).
        #[arg(long, default_value_t = 3)]
        repeats: u32,
        /// Cap on light-fragment evaluations per pass; images shrink from 1280x720 to fit.
        #[arg(long, default_value_t = 250_000_000)]
        max_evals: u64,
        /// Lighting benchmark: every light gets its own L_a and L_s too (by default they share
        /// them, which the plan folds into constants; README "Plans").
        #[arg(long)]
        varied_intensities: bool,
        /// Brute force against light culling on the many-lights scene family (README, "Many
        /// lights"), one JSON line per (count, variant, configuration) with --json.
        #[arg(long)]
        many_lights: bool,
        /// The general pipeline against each scene's plan on the documented scene set (README,
        /// "Leave out what a scene does not need"); --repeats timed rounds each.
        #[arg(long, conflicts_with = "many_lights")]
        specialization: bool,
        /// Light counts for --many-lights.
        #[arg(long, value_delimiter = ',', default_value = "1000,10000,100000")]
        counts: Vec<u32>,
        /// Pixels at which --many-lights measures each culled image against the exact sum.
        #[arg(long, default_value_t = 100)]
        sample: u32,
        /// --many-lights runs brute force up to this many light-pixel evaluations and
        /// extrapolates beyond (from the measured rate).
        #[arg(long, default_value_t = 2_500_000_000)]
        brute_max_evals: u64,
        /// Print JSON (one object for --frames, else one line per case) instead of a table.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        device: DeviceArgs,
    },
}

/// Output settings every command shares.
#[derive(Clone, Copy)]
struct Ui {
    quiet: bool,
}

impl Ui {
    /// A progress bar on stderr, drawn only for a terminal and without --quiet.
    fn bar(&self, len: u64, what: &str) -> ProgressBar {
        let target = if self.quiet || !std::io::stderr().is_terminal() {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        };
        let bar = ProgressBar::with_draw_target(Some(len), target);
        let style = ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style.progress_chars("=> "));
        bar.set_message(what.to_string());
        bar
    }

    /// A spinner for one step of unknown length.
    fn spinner(&self, what: &str) -> ProgressBar {
        let bar = self.bar(0, what);
        bar.set_style(
            ProgressStyle::with_template("{spinner} {msg} {elapsed}")
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        bar.enable_steady_tick(Duration::from_millis(120));
        bar
    }

    fn say(&self, line: &str) {
        if !self.quiet {
            println!("{line}");
        }
    }
}

fn load(args: &SceneArgs) -> Result<scene::Scene> {
    let mut s = match &args.scene {
        Some(path) => scene::load_scene(path)?,
        None => scene::builtin_scene(),
    };
    if let Some(w) = args.width {
        s.render.width = w;
    }
    if let Some(h) = args.height {
        s.render.height = h;
    }
    if let Some(c) = args.culling {
        s.render.culling = c;
    }
    if let Some(e) = args.light_error {
        s.render.light_budget = scene::LightBudget::Error(e);
    }
    if let Some(t) = args.light_cutoff {
        s.render.light_budget = scene::LightBudget::Cutoff(t);
    }
    for a in &args.set {
        deferred_phong::settings::apply(&mut s.render, a)?;
    }
    let origin = args
        .scene
        .as_deref()
        .map_or_else(|| "built-in scene".to_string(), |p| p.display().to_string());
    s.validate(&format!("{origin} (with the command line's overrides)"))?;
    Ok(s)
}

fn open(d: &DeviceArgs) -> Result<vk::Context> {
    vk::Context::new(&vk::ContextOptions {
        validate: d.validate,
        device: d.device.clone(),
    })
}

/// Tear the device down; validation messages (teardown's included) are failures.
fn validation_result(ctx: vk::Context) -> Result<()> {
    let msgs = ctx.finish();
    if msgs.is_empty() {
        Ok(())
    } else {
        Err(Error::Invalid(format!(
            "the validation layer reported {} message(s): {}",
            msgs.len(),
            msgs.join(" | ")
        )))
    }
}

/// `frame-%04d.png` with k = 7 -> `frame-0007.png`; `%d` -> `7`; `%%` -> `%`.
fn expand_pattern(pattern: &str, k: u32) -> Option<String> {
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

fn culling_name(image: &render::RenderOutput) -> &'static str {
    image.culling.map_or("none", |p| p.culling.name())
}

fn write_gbuffer(prefix: &Path, image: &render::RenderOutput) -> Result<()> {
    let Some(g) = &image.gbuffer else {
        return Ok(());
    };
    let ids: Vec<[f32; 4]> = g
        .ids
        .iter()
        .map(|i| [i[0] as f32, i[1] as f32, i[2] as f32, 1.0])
        .collect();
    for (name, pixels) in [
        ("position", &g.position),
        ("normal", &g.normal),
        ("ids", &ids),
        ("color", &g.color),
    ] {
        let mut path = prefix.as_os_str().to_owned();
        path.push(format!("-{name}.exr"));
        output::write_image(Path::new(&path), image.width, image.height, pixels)?;
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)] // one per command-line option of `render`
fn run_render(
    ui: Ui,
    args: &SceneArgs,
    dev: &DeviceArgs,
    out: &Path,
    frames: Option<u32>,
    gbuffer: Option<&Path>,
    bound: Option<&Path>,
    json: bool,
) -> Result<()> {
    let s = load(args)?;
    match frames {
        None => {
            // Refuse a bad output name before doing any work.
            output::ImageFormat::from_path(out)?;
            let ctx = open(dev)?;
            let options = render::RenderOptions {
                read_gbuffer: gbuffer.is_some(),
                ..Default::default()
            };
            let spin = ui.spinner("rendering");
            let image = render::render(&ctx, &s, &options);
            spin.finish_and_clear();
            let image = image?;
            let device = ctx.device_name.clone();
            validation_result(ctx)?;
            output::write_image(out, image.width, image.height, &image.hdr)?;
            if let Some(prefix) = gbuffer {
                write_gbuffer(prefix, &image)?;
            }
            if let Some(path) = bound {
                // Without culling nothing was dropped: the bound is 0 everywhere.
                let zero = vec![[0.0f32; 4]; image.hdr.len()];
                let b = image.bound.as_ref().unwrap_or(&zero);
                output::write_image(path, image.width, image.height, b)?;
            }
            let t = image.timings.clone().unwrap_or_default();
            if json {
                let v = serde_json::json!({
                    "out": out.display().to_string(),
                    "width": image.width,
                    "height": image.height,
                    "objects": s.objects.len(),
                    "lights": s.lights.len(),
                    "light_batches": image.batches.count,
                    "device": device,
                    "frames": 1,
                    "gpu_ms": image.timings.as_ref().map(|t| t.frame_ms),
                    "gbuffer_ms": image.timings.as_ref().map(|t| t.gbuffer_ms),
                    "lighting_ms": image.timings.as_ref().map(|t| t.lighting_min_ms()),
                    "passes": t.passes,
                    "saturated_pixels": image.saturated_pixels,
                    "culling": culling_name(&image),
                    "cull_ms": image.timings.as_ref().map(|t| t.cull_ms),
                    "bound_max": image.bound_max(),
                    "lists_overflowed": image.lists_overflowed,
                });
                println!("{v}");
            } else {
                let ms = image
                    .timings
                    .as_ref()
                    .map(|t| format!(", GPU {:.2} ms", t.frame_ms))
                    .unwrap_or_default();
                let cull = match image.culling {
                    Some(_) => format!(
                        ", culling {} (certified bound {:.3e})",
                        culling_name(&image),
                        image.bound_max()
                    ),
                    None => ", culling none".into(),
                };
                ui.say(&format!(
                    "{}: {}x{}, {} objects, {} lights on {device}{ms}{cull}",
                    out.display(),
                    image.width,
                    image.height,
                    s.objects.len(),
                    s.lights.len(),
                ));
            }
        }
        Some(n) => {
            if n == 0 {
                return Err(Error::Invalid("--frames must be at least 1".into()));
            }
            if gbuffer.is_some() {
                return Err(Error::Invalid(
                    "--gbuffer writes one frame; drop --frames".into(),
                ));
            }
            let pattern = out.to_string_lossy().into_owned();
            let name = |k: u32| {
                expand_pattern(&pattern, k)
                    .map(PathBuf::from)
                    .ok_or_else(|| {
                        Error::Invalid(format!(
                            "--out {pattern:?}: with --frames it needs one %d or %0Nd for the \
                         frame number, e.g. frames/frame-%04d.png"
                        ))
                    })
            };
            output::ImageFormat::from_path(&name(0)?)?;
            if let Some(dir) = name(0)?.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|source| Error::Io {
                    path: dir.to_path_buf(),
                    source,
                })?;
            }
            let ctx = open(dev)?;
            let bar = ui.bar(n as u64, "rendering frames");
            let report = render_sequence(&ctx, &s, n, |k, image| {
                output::write_image(&name(k)?, image.width, image.height, &image.hdr)?;
                bar.inc(1);
                Ok(())
            });
            bar.finish_and_clear();
            let report = report?;
            validation_result(ctx)?;
            if json {
                println!("{}", sequence_json(&report, Some(&pattern)));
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
        }
    }
    Ok(())
}

fn sequence_json(report: &SequenceReport, out: Option<&str>) -> serde_json::Value {
    let mut v = serde_json::to_value(report).unwrap_or_default();
    if let Some(o) = out {
        v["out"] = serde_json::json!(o);
    }
    v
}

fn run_check(
    ui: Ui,
    args: &SceneArgs,
    dev: &DeviceArgs,
    json: bool,
    tolerance_scale: f64,
    sample: Option<u32>,
) -> Result<bool> {
    let s = load(args)?;
    let ctx = open(dev)?;
    let bar = ui.bar(s.render.height as u64, "f64 reference rows");
    let progress = |done: u64, _total: u64| bar.set_position(done);
    let options = check::CheckOptions {
        tolerance_scale,
        progress: Some(&progress),
        sample,
    };
    let report = check::check_with(&ctx, &s, &options);
    bar.finish_and_clear();
    let report = report?;
    validation_result(ctx)?;
    if json {
        println!("{}", report.to_json());
    } else {
        let e = &report.end_to_end;
        let sh = &report.shading_only;
        ui.say(&format!(
            "{}: end to end max abs {:.3e}, max rel {:.3e}, PSNR {:.1} dB over {} pixels ({} excluded, limit {}; \
             {} ill-conditioned, {} wrong); shading only max abs {:.3e}, max rel {:.3e} over {} pixels \
             ({} ill-conditioned, {} wrong); NaN {}, Inf {}",
            if report.pass { "PASS" } else { "FAIL" },
            e.max_abs_error,
            e.max_rel_error,
            e.psnr_db(),
            e.pixels_compared,
            e.pixels_excluded,
            report.excluded_limit,
            e.pixels_ill_conditioned,
            e.pixels_wrong,
            sh.max_abs_error,
            sh.max_rel_error,
            sh.pixels_compared,
            sh.pixels_ill_conditioned,
            sh.pixels_wrong,
            e.nan_count,
            e.inf_count
        ));
    }
    Ok(report.pass)
}

struct SweepArgs {
    scene: SceneArgs,
    set: Vec<String>,
    repeats: u32,
    out: PathBuf,
    sample: Option<u32>,
    json: bool,
}

fn run_sweep(ui: Ui, a: &SweepArgs, dev: &DeviceArgs) -> Result<bool> {
    let s = load(&a.scene)?;
    // Refuse a bad --set before opening the device or rendering anything.
    let configs = deferred_phong::tools::sweep::configurations(&s.render, &a.set)?;
    let ctx = open(dev)?;
    let bar = ui.bar(configs.len() as u64, "sweep");
    let progress = |done: usize, _total: usize, what: &str| {
        bar.set_position(done as u64);
        bar.set_message(what.to_string());
    };
    let options = deferred_phong::tools::sweep::SweepOptions {
        sets: a.set.clone(),
        repeats: a.repeats,
        sample: a.sample,
        progress: Some(&progress),
    };
    let report = deferred_phong::tools::sweep::sweep(&ctx, &s, &options);
    bar.finish_and_clear();
    let report = report?;
    validation_result(ctx)?;
    let name = a
        .scene
        .scene
        .as_deref()
        .and_then(|p| p.file_name())
        .map_or("built-in scene".to_string(), |n| {
            n.to_string_lossy().into_owned()
        });
    let title = format!(
        "{name}, {}x{}: error against GPU time ({})",
        report.width, report.height, report.device
    );
    let written = report.write(&a.out, &title)?;
    if a.json {
        println!("{}", report.to_json());
    } else {
        ui.say(&format!(
            "{title}; {} repeats, reference {}",
            report.repeats, report.reference
        ));
        ui.say("");
        print!("{}", report.to_markdown());
        let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
        ui.say(&format!("\nwrote {}", names.join(", ")));
    }
    Ok(true)
}

fn run_specialization(ui: Ui, dev: &DeviceArgs, repeats: u32, json: bool) -> Result<bool> {
    let ctx = open(dev)?;
    let spin = ui.spinner("specialization");
    let cases = deferred_phong::tools::specialization::run(&ctx, repeats, |name| {
        spin.set_message(name.to_string())
    });
    spin.finish_and_clear();
    let cases = cases?;
    validation_result(ctx)?;
    if json {
        for c in &cases {
            println!("{}", serde_json::json!(c));
        }
        return Ok(true);
    }
    ui.say("| scene | lights | pipeline | frame ms | GPU ms | gbuffer | cull | lighting | G-buffer B/px | SPIR-V bytes | speedup | max abs diff |");
    ui.say("|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for c in &cases {
        for (name, p) in [("general", &c.general), ("plan", &c.planned)] {
            let (speedup, diff) = if name == "plan" {
                (
                    format!("{:.2}x", c.speedup),
                    format!("{:.1e}", c.max_abs_diff),
                )
            } else {
                (String::new(), String::new())
            };
            ui.say(&format!(
                "| {} | {} | {name} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {} | {} | {speedup} | {diff} |",
                c.scene,
                c.lights,
                p.frame_ms,
                p.gpu_ms,
                p.gbuffer_ms,
                p.cull_ms,
                p.lighting_ms,
                p.gbuffer_bytes_per_pixel,
                p.spirv_bytes
            ));
        }
    }
    Ok(true)
}

fn run_plan(ui: Ui, args: &SceneArgs, dev: &DeviceArgs, json: bool) -> Result<bool> {
    let s = load(args)?;
    let ctx = open(dev)?;
    let report = deferred_phong::plan::report(&ctx, &deferred_phong::frame::Frame::new(&s));
    validation_result(ctx)?;
    if json {
        println!("{}", report.to_json());
    } else {
        ui.say(report.to_text().trim_end());
    }
    Ok(true)
}

fn run_stress(ui: Ui, json: bool, dev: &DeviceArgs) -> Result<bool> {
    let ctx = open(dev)?;
    let cases = deferred_phong::tools::stress::catalogue();
    let bar = ui.bar(cases.len() as u64, "cases");
    let outcomes = deferred_phong::tools::stress::run(&ctx, &cases, |k| bar.set_position(k as u64));
    bar.finish_and_clear();
    let outcomes = outcomes?;
    validation_result(ctx)?;
    if json {
        for o in &outcomes {
            println!("{}", serde_json::to_string(o).unwrap_or_default());
        }
    } else {
        ui.say("| case | class | expectation | outcome | max abs error | out-of-tolerance px | ill-conditioned px | wrong px | saturated px | ok |");
        ui.say("|---|---|---|---|---:|---:|---:|---:|---:|---|");
        let opt = |x: Option<u64>| x.map_or("-".to_string(), |v| v.to_string());
        for o in &outcomes {
            ui.say(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                o.name,
                o.class,
                o.expectation,
                o.outcome.replace('|', "/"),
                o.max_abs_error.map_or("-".into(), |e| format!("{e:.1e}")),
                opt(o.pixels_failed),
                opt(o.pixels_ill_conditioned),
                opt(o.pixels_wrong),
                opt(o.pixels_saturated),
                if o.ok { "yes" } else { "**NO**" }
            ));
        }
    }
    let bad = outcomes.iter().filter(|o| !o.ok).count();
    if bad > 0 {
        log::error!("{bad} of {} stress cases misbehaved", outcomes.len());
    }
    Ok(bad == 0)
}

fn run_many_lights(
    ui: Ui,
    dev: &DeviceArgs,
    counts: &[u32],
    sample: u32,
    brute_max_evals: u64,
    json: bool,
) -> Result<bool> {
    let ctx = open(dev)?;
    let spin = ui.spinner("many-lights cases");
    let cases =
        deferred_phong::tools::many_lights::run(&ctx, counts, sample, brute_max_evals, |c| {
            spin.set_message(format!("{} {} lights, {}", c.lights, c.variant, c.culling));
        });
    spin.finish_and_clear();
    let cases = cases?;
    validation_result(ctx)?;
    if json {
        for c in &cases {
            println!("{}", serde_json::to_string(c).unwrap_or_default());
        }
    } else {
        ui.say("| lights | variant | culling | budget | frame ms | cull ms | brute ms | speedup | lights/px mean | max | needed/px mean | bound max | measured max err | violations |");
        ui.say("|---:|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
        for c in &cases {
            let budget = match (c.light_error, c.light_cutoff) {
                (Some(e), _) => format!("light_error {e}"),
                (_, Some(t)) => format!("light_cutoff {t}"),
                _ => "-".into(),
            };
            ui.say(&format!(
                "| {} | {} | {} | {} | {:.1} | {:.1} | {:.1}{} | {:.1}x | {:.1} | {} | {:.1} | {:.3e} | {:.3e} | {} |",
                c.lights,
                c.variant,
                c.culling,
                budget,
                c.frame_ms,
                c.cull_ms,
                c.brute_ms,
                if c.brute_extrapolated { " (extrapolated)" } else { "" },
                c.speedup,
                c.lights_per_pixel_mean,
                c.lights_per_pixel_max,
                c.lights_needed_per_pixel_mean,
                c.bound_max,
                c.measured_max_abs_error,
                c.bound_violations
            ));
        }
    }
    Ok(cases.iter().all(|c| c.bound_violations == 0))
}

struct BenchArgs<'a> {
    scene: Option<&'a Path>,
    frames: Option<u32>,
    width: Option<u32>,
    height: Option<u32>,
    lights: &'a [u32],
    repeats: u32,
    max_evals: u64,
    varied: bool,
    json: bool,
    device: &'a DeviceArgs,
}

fn run_bench(ui: Ui, a: BenchArgs<'_>) -> Result<()> {
    if let Some(n) = a.frames {
        if n < 2 {
            return Err(Error::Invalid(
                "--frames needs at least 2 frames (the first is not steady state)".into(),
            ));
        }
        let s = load(&SceneArgs {
            scene: a.scene.map(Path::to_path_buf),
            width: a.width,
            height: a.height,
            ..Default::default()
        })?;
        let ctx = open(a.device)?;
        let bar = ui.bar(n as u64, "frames");
        let report = render_sequence(&ctx, &s, n, |_, _| {
            bar.inc(1);
            Ok(())
        });
        bar.finish_and_clear();
        let report = report?;
        validation_result(ctx)?;
        if a.json {
            println!("{}", sequence_json(&report, None));
        } else {
            ui.say(&format!(
                "{} frames {}x{} on {}: first {:.1} ms; steady {:.2} ms/frame (p10 {:.2}, p90 {:.2}), \
                 GPU {:.2} ms, host {:.2} ms ({:.1}% of GPU); after the first frame {} compiles, \
                 {} allocations; device memory {} -> {} bytes",
                report.frames,
                report.width,
                report.height,
                report.device,
                report.first_frame_ms,
                report.steady_frame_ms,
                report.steady_frame_ms_p10,
                report.steady_frame_ms_p90,
                report.steady_gpu_ms,
                report.steady_host_ms,
                100.0 * report.host_over_gpu,
                report.shader_compiles_after_first,
                report.allocations_after_first,
                report.device_bytes_first,
                report.device_bytes_last
            ));
        }
        return Ok(());
    }
    if a.scene.is_some() || a.width.is_some() || a.height.is_some() {
        return Err(Error::Invalid(
            "a scene, --width and --height apply to bench --frames; the lighting benchmark \
             uses its own scene"
                .into(),
        ));
    }
    let ctx = open(a.device)?;
    if !a.json {
        ui.say(&format!(
            "lighting pass on {} vs CPU loop ({} rayon threads)",
            ctx.device_name,
            rayon::current_num_threads()
        ));
        ui.say("| lights | image | GPU ms | CPU ms | GPU evals/s | CPU evals/s | GPU/CPU |");
        ui.say("|---:|---|---:|---:|---:|---:|---:|");
    }
    let bar = ui.bar(a.lights.len() as u64, "cases");
    for &n in a.lights {
        let (w, h) = bench::case_size(n, a.max_evals);
        let c = bench::run_case(&ctx, n, w, h, a.repeats, a.varied);
        bar.inc(1);
        let c = c?;
        if a.json {
            bar.suspend(|| println!("{}", serde_json::to_string(&c).unwrap_or_default()));
        } else {
            bar.suspend(|| {
                ui.say(&format!(
                    "| {} | {}x{} | {:.2} | {:.2} | {:.1} M | {:.1} M | {:.2} |",
                    c.lights,
                    c.width,
                    c.height,
                    c.gpu_ms,
                    c.cpu_ms,
                    c.gpu_evals_per_s / 1e6,
                    c.cpu_evals_per_s / 1e6,
                    c.gpu_over_cpu
                ))
            });
        }
    }
    bar.finish_and_clear();
    validation_result(ctx)
}

/// `env_logger` on stderr, `deferred-phong: LEVEL: message`, at the level -q/-v ask for.
fn init_logging(quiet: bool, verbose: u8) {
    let level = match (quiet, verbose) {
        (true, _) => "error",
        (false, 0) => "warn",
        (false, 1) => "info",
        (false, 2) => "debug",
        _ => "trace",
    };
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(level))
        .format(|buf, record| {
            let level = record.level().to_string().to_lowercase();
            writeln!(buf, "deferred-phong: {level}: {}", record.args())
        })
        .init();
}

/// One line: `deferred-phong: error: ...`, with any inner line breaks folded.
fn print_error(message: &str) {
    let one_line: Vec<&str> = message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    eprintln!("deferred-phong: error: {}", one_line.join(" | "));
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            // clap's first line is "error: <what>"; the rest is usage and tips.
            let text = e.render().to_string();
            let first = text.lines().next().unwrap_or("invalid arguments");
            let first = first.strip_prefix("error: ").unwrap_or(first);
            print_error(&format!("{first} (see deferred-phong --help)"));
            return ExitCode::from(2);
        }
    };
    init_logging(cli.quiet, cli.verbose);
    let ui = Ui { quiet: cli.quiet };
    let result = match cli.command {
        None => run_render(
            ui,
            &SceneArgs::default(),
            &DeviceArgs::default(),
            Path::new("deferred-phong.png"),
            None,
            None,
            None,
            false,
        )
        .map(|_| true),
        Some(Command::Render {
            scene,
            device,
            out,
            frames,
            gbuffer,
            bound,
            json,
        }) => run_render(
            ui,
            &scene,
            &device,
            &out,
            frames,
            gbuffer.as_deref(),
            bound.as_deref(),
            json,
        )
        .map(|_| true),
        Some(Command::Check {
            scene,
            device,
            json,
            tolerance_scale,
            sample,
        }) => run_check(ui, &scene, &device, json, tolerance_scale, sample),
        Some(Command::Sweep {
            scene,
            width,
            height,
            set,
            repeats,
            out,
            sample,
            json,
            device,
        }) => {
            let a = SweepArgs {
                scene: SceneArgs {
                    scene,
                    width,
                    height,
                    ..Default::default()
                },
                set,
                repeats,
                out,
                sample,
                json,
            };
            run_sweep(ui, &a, &device)
        }
        Some(Command::Plan {
            scene,
            device,
            json,
        }) => run_plan(ui, &scene, &device, json),
        Some(Command::Stress { json, device }) => run_stress(ui, json, &device),
        Some(Command::Bench {
            json,
            device,
            many_lights,
            counts,
            sample,
            brute_max_evals,
            ..
        }) if many_lights => run_many_lights(ui, &device, &counts, sample, brute_max_evals, json),
        Some(Command::Bench {
            json,
            device,
            specialization,
            repeats,
            ..
        }) if specialization => run_specialization(ui, &device, repeats, json),
        Some(Command::Bench {
            scene,
            frames,
            width,
            height,
            lights,
            repeats,
            max_evals,
            varied_intensities,
            json,
            device,
            ..
        }) => run_bench(
            ui,
            BenchArgs {
                scene: scene.as_deref(),
                frames,
                width,
                height,
                lights: &lights,
                repeats,
                max_evals,
                varied: varied_intensities,
                json,
                device: &device,
            },
        )
        .map(|_| true),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            print_error(&e.to_string());
            ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    /// Every flag and positional of every subcommand says what it does in --help.
    #[test]
    fn every_argument_has_help_text() {
        fn walk(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            for a in cmd.get_arguments() {
                let builtin = matches!(a.get_id().as_str(), "help" | "version");
                if !builtin && a.get_help().is_none() && a.get_long_help().is_none() {
                    missing.push(format!("{path} {}", a.get_id()));
                }
            }
            for sub in cmd.get_subcommands() {
                if sub.get_about().is_none() && sub.get_name() != "help" {
                    missing.push(format!("{path} {} (about)", sub.get_name()));
                }
                walk(sub, &format!("{path} {}", sub.get_name()), missing);
            }
        }
        let mut missing = Vec::new();
        walk(&Cli::command(), "deferred-phong", &mut missing);
        assert!(missing.is_empty(), "arguments without help: {missing:?}");
        Cli::command().debug_assert();
    }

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
