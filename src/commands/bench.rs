//! `bench`: four benchmarks as subcommands (`lighting`, `frames`, `many-lights`,
//! `specialization`). The flags of the one-command form (`bench --frames N`, `bench
//! --many-lights`, `bench --specialization`, plain `bench`) still work as aliases.

use std::path::PathBuf;

use clap::{Args as ClapArgs, Subcommand};
use deferred_phong::tools::{bench, many_lights, sequence, specialization};
use deferred_phong::{Error, Result};

use super::{finish, print_json, DeviceArgs, SceneArgs, Ui};

/// Defaults shared by each subcommand and the one-command form's alias of its flag.
const LIGHTS: &str = "1,16,256,4096";
const REPEATS: u32 = 3;
const MAX_EVALS: u64 = 250_000_000;
const COUNTS: &str = "1000,10000,100000";
const SAMPLE: u32 = 100;
const BRUTE_MAX_EVALS: u64 = 2_500_000_000;

#[derive(ClapArgs, Clone)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    pub which: Option<Bench>,
    /// The one-command form's flags (kept as aliases of the subcommands).
    #[command(flatten)]
    pub legacy: Legacy,
}

#[derive(Subcommand, Clone)]
pub enum Bench {
    /// The lighting pass against a CPU loop of the same formula, per light count.
    Lighting(Lighting),
    /// N frames through one renderer: first and steady frame, GPU and host times, compiles
    /// and allocations after the first frame, device memory.
    Frames(Frames),
    /// Brute force against light culling on the many-lights scene family (docs/many-lights.md).
    ManyLights(ManyLights),
    /// The general pipeline against each scene's plan on the documented scene set
    /// (docs/plans.md).
    Specialization(Specialization),
}

#[derive(ClapArgs, Clone)]
pub struct Lighting {
    /// Light counts to measure.
    #[arg(long, value_delimiter = ',', default_value = LIGHTS)]
    pub lights: Vec<u32>,
    /// Timed repeats per case, after one warm-up; the fastest is reported.
    #[arg(long, default_value_t = REPEATS)]
    pub repeats: u32,
    /// Cap on light-fragment evaluations per pass; images shrink from 1280x720 to fit.
    #[arg(long, default_value_t = MAX_EVALS)]
    pub max_evals: u64,
    /// Every light gets its own L_a and L_s too (by default they share them, which the plan
    /// folds into constants; docs/plans.md).
    #[arg(long)]
    pub varied_intensities: bool,
    /// One JSON line per case instead of a table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

#[derive(ClapArgs, Clone)]
pub struct Frames {
    /// Frames to render (at least 2: the first is not steady state).
    #[arg(long = "count", short = 'n', value_name = "N", default_value_t = 60)]
    pub frames: u32,
    #[command(flatten)]
    pub scene: SceneArgs,
    /// One JSON object instead of a summary line.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

#[derive(ClapArgs, Clone)]
pub struct ManyLights {
    /// Light counts.
    #[arg(long, value_delimiter = ',', default_value = COUNTS)]
    pub counts: Vec<u32>,
    /// Scene variants: point (unbounded falloff), spot (15-degree cones), range (point lights
    /// with the range window, culled exactly).
    #[arg(long, value_delimiter = ',', default_value = "point,spot,range")]
    pub variants: Vec<String>,
    /// Only these rules (default: every rule each variant measures): cutoff,
    /// cutoff-clustered, cutoff-tree, exact, exact-clustered, exact-tree, certified,
    /// certified-no-far, certified-tree, certified-pixel, relative.
    #[arg(long, value_delimiter = ',')]
    pub rules: Vec<String>,
    /// Pixels at which each culled image is measured against the exact sum.
    #[arg(long, default_value_t = SAMPLE)]
    pub sample: u32,
    /// Brute force runs up to this many light-pixel evaluations and is extrapolated beyond
    /// (from the measured rate).
    #[arg(long, default_value_t = BRUTE_MAX_EVALS)]
    pub brute_max_evals: u64,
    /// One JSON line per (count, variant, configuration) instead of a table.
    #[arg(long)]
    pub json: bool,
    /// The frame's size, WxH (default the family's 640x360; the documented numbers are
    /// measured there).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    #[command(flatten)]
    pub device: DeviceArgs,
}

/// `WxH`, each side 1 to 16384.
fn parse_size(text: &str) -> std::result::Result<(u32, u32), String> {
    let (w, h) = text
        .split_once('x')
        .ok_or_else(|| format!("{text:?} is not WxH (e.g. 160x90)"))?;
    let side = |t: &str| match t.trim().parse::<u32>() {
        Ok(v) if (1..=16384).contains(&v) => Ok(v),
        _ => Err(format!(
            "{text:?}: each side must be a whole number from 1 to 16384"
        )),
    };
    Ok((side(w)?, side(h)?))
}

#[derive(ClapArgs, Clone)]
pub struct Specialization {
    /// Timed rounds per scene (each renders the general and the planned pipeline).
    #[arg(long, default_value_t = REPEATS)]
    pub repeats: u32,
    /// One JSON line per scene instead of a table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

/// The one-command form: `bench [SCENE] [--frames N | --many-lights | --specialization]`.
#[derive(ClapArgs, Clone, Default)]
pub struct Legacy {
    /// Scene for --frames (TOML); the built-in scene when omitted.
    pub scene: Option<PathBuf>,
    /// Alias of `bench frames --count N`.
    #[arg(long, value_name = "N")]
    pub frames: Option<u32>,
    /// Override [render] width for --frames.
    #[arg(long, allow_hyphen_values = true)]
    pub width: Option<String>,
    /// Override [render] height for --frames.
    #[arg(long, allow_hyphen_values = true)]
    pub height: Option<String>,
    /// Light counts to measure (`bench lighting`).
    #[arg(long, value_delimiter = ',', default_value = LIGHTS)]
    pub lights: Vec<u32>,
    /// Timed repeats per case (`bench lighting`, `bench specialization`).
    #[arg(long, default_value_t = REPEATS)]
    pub repeats: u32,
    /// Cap on light-fragment evaluations per pass (`bench lighting`).
    #[arg(long, default_value_t = MAX_EVALS)]
    pub max_evals: u64,
    /// Every light its own L_a and L_s (`bench lighting`).
    #[arg(long)]
    pub varied_intensities: bool,
    /// Alias of `bench many-lights`.
    #[arg(long)]
    pub many_lights: bool,
    /// Alias of `bench specialization`.
    #[arg(long, conflicts_with = "many_lights")]
    pub specialization: bool,
    /// Light counts (`bench many-lights`).
    #[arg(long, value_delimiter = ',', default_value = COUNTS)]
    pub counts: Vec<u32>,
    /// Pixels measured against the exact sum (`bench many-lights`).
    #[arg(long, default_value_t = SAMPLE)]
    pub sample: u32,
    /// Brute-force evaluations before extrapolating (`bench many-lights`).
    #[arg(long, default_value_t = BRUTE_MAX_EVALS)]
    pub brute_max_evals: u64,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

impl Legacy {
    /// The subcommand these flags stand for.
    fn resolve(&self) -> Result<Bench> {
        let device = self.device.clone();
        let json = self.json;
        if let Some(frames) = self.frames {
            return Ok(Bench::Frames(Frames {
                frames,
                scene: SceneArgs {
                    scene: self.scene.clone(),
                    width: self.width.clone(),
                    height: self.height.clone(),
                    ..Default::default()
                },
                json,
                device,
            }));
        }
        if self.scene.is_some() || self.width.is_some() || self.height.is_some() {
            return Err(Error::Invalid(
                "a scene, --width and --height apply to bench frames (or --frames); the \
                 lighting benchmark uses its own scene"
                    .into(),
            ));
        }
        Ok(if self.many_lights {
            Bench::ManyLights(ManyLights {
                counts: self.counts.clone(),
                variants: many_lights::VARIANTS.map(String::from).to_vec(),
                rules: Vec::new(),
                sample: self.sample,
                brute_max_evals: self.brute_max_evals,
                json,
                size: None,
                device,
            })
        } else if self.specialization {
            Bench::Specialization(Specialization {
                repeats: self.repeats,
                json,
                device,
            })
        } else {
            Bench::Lighting(Lighting {
                lights: self.lights.clone(),
                repeats: self.repeats,
                max_evals: self.max_evals,
                varied_intensities: self.varied_intensities,
                json,
                device,
            })
        })
    }
}

pub fn exec(ui: Ui, a: &Args) -> Result<bool> {
    let which = match &a.which {
        Some(b) => b.clone(),
        None => a.legacy.resolve()?,
    };
    match &which {
        Bench::Lighting(b) => lighting(ui, b),
        Bench::Frames(b) => frames(ui, b),
        Bench::ManyLights(b) => run_many_lights(ui, b),
        Bench::Specialization(b) => run_specialization(ui, b),
    }
}

fn lighting(ui: Ui, a: &Lighting) -> Result<bool> {
    let ctx = a.device.open()?;
    if !a.json {
        ui.say(&format!(
            "lighting pass on {} vs CPU loop ({} rayon threads)",
            ctx.device_name(),
            rayon::current_num_threads()
        ));
        ui.say(bench::BenchCase::HEADER);
    }
    let bar = ui.bar(a.lights.len() as u64, "cases");
    for &n in &a.lights {
        let (w, h) = bench::case_size(n, a.max_evals);
        let c = bench::run_case(&ctx, n, w, h, a.repeats, a.varied_intensities);
        bar.inc(1);
        let c = c?;
        bar.suspend(|| {
            if a.json {
                print_json(&serde_json::json!(c));
            } else {
                ui.say(&c.row());
            }
        });
    }
    bar.finish_and_clear();
    finish(ctx)?;
    Ok(true)
}

fn frames(ui: Ui, a: &Frames) -> Result<bool> {
    if a.frames < 2 {
        return Err(Error::Invalid(
            "bench frames needs at least 2 frames (the first is not steady state)".into(),
        ));
    }
    let s = a.scene.load()?;
    let (_, warnings) = sequence::frame_count(s.animation.as_ref(), Some(a.frames), true);
    for w in &warnings {
        log::warn!("{w}");
    }
    let ctx = a.device.open()?;
    let bar = ui.bar(a.frames as u64, "frames");
    let report = sequence::render_sequence(&ctx, &s, a.frames, |_, _| {
        bar.inc(1);
        Ok(())
    });
    bar.finish_and_clear();
    let report = report?;
    // The same frames recorded into a host's command buffers with one, then two, frames in
    // flight: how much of the host's time hides behind the GPU's.
    let spin = ui.spinner("frames in flight: 1, 2");
    let in_flight: Result<Vec<_>> = [1, 2]
        .into_iter()
        .map(|n| deferred_phong::tools::in_flight::run(&ctx, &s, a.frames, n))
        .collect();
    spin.finish_and_clear();
    let in_flight = in_flight?;
    finish(ctx)?;
    if a.json {
        let mut v = report.to_json(None);
        v["in_flight"] = serde_json::json!(in_flight);
        print_json(&v);
    } else {
        ui.say(&report.summary());
        for f in &in_flight {
            ui.say(&format!(
                "{} frame(s) in flight (Renderer::record): {:.2} ms/frame, GPU {:.2} ms, frame / \
                 GPU {:.3}",
                f.frames_in_flight, f.steady_frame_ms, f.steady_gpu_ms, f.frame_over_gpu
            ));
        }
        if let [one, two] = &in_flight[..] {
            ui.say(&format!(
                "two in flight: {:.3} x the frame time of one",
                two.steady_frame_ms / one.steady_frame_ms
            ));
        }
    }
    Ok(true)
}

fn run_many_lights(ui: Ui, a: &ManyLights) -> Result<bool> {
    let ctx = a.device.open()?;
    let spin = ui.spinner("many-lights cases");
    let cases = many_lights::run(
        &ctx,
        &a.counts,
        &a.variants,
        &a.rules,
        a.size,
        a.sample,
        a.brute_max_evals,
        |c| {
            spin.set_message(format!("{} {} lights, {}", c.lights, c.variant, c.culling));
        },
    );
    spin.finish_and_clear();
    let cases = cases?;
    finish(ctx)?;
    if a.json {
        for c in &cases {
            print_json(&serde_json::json!(c));
        }
    } else {
        ui.say(&many_lights::table(&cases));
    }
    Ok(cases.iter().all(|c| c.bound_violations == 0))
}

fn run_specialization(ui: Ui, a: &Specialization) -> Result<bool> {
    let ctx = a.device.open()?;
    let spin = ui.spinner("specialization");
    let cases = specialization::run(&ctx, a.repeats, |name| spin.set_message(name.to_string()));
    spin.finish_and_clear();
    let cases = cases?;
    finish(ctx)?;
    if a.json {
        for c in &cases {
            print_json(&serde_json::json!(c));
        }
    } else {
        ui.say(&specialization::table(&cases));
    }
    Ok(true)
}
