//! The `deferred-phong` command line: parse arguments, call the library, print. Errors become
//! one message on stderr and exit code 1 (2 for a failed `check`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use deferred_phong::{bench, check, output, render, scene, vk, Error, Result};

#[derive(Parser)]
#[command(
    name = "deferred-phong",
    version,
    about = "Classic local lighting as a Vulkan compute-shader deferred shader. \
             With no command, renders the built-in scene to deferred-phong.png."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Args, Clone)]
struct Common {
    /// Scene file (TOML); the built-in scene when omitted.
    scene: Option<PathBuf>,
    /// Override [render] width.
    #[arg(long)]
    width: Option<u32>,
    /// Override [render] height.
    #[arg(long)]
    height: Option<u32>,
    /// Enable VK_LAYER_KHRONOS_validation; any warning or error fails the command.
    #[arg(long)]
    validate: bool,
    /// Use the first Vulkan device whose name contains this text.
    #[arg(long)]
    device: Option<String>,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene to a PNG (clamped, sRGB) or EXR (linear float) file.
    Render {
        #[command(flatten)]
        common: Common,
        /// Output image; the extension (.png or .exr) picks the format.
        #[arg(long, default_value = "deferred-phong.png")]
        out: PathBuf,
        /// Also write the G-buffer as linear EXR files PREFIX-position.exr, -normal.exr,
        /// -ids.exr (object id + 1, primitive id, material as floats) and -color.exr.
        #[arg(long, value_name = "PREFIX")]
        gbuffer: Option<PathBuf>,
    },
    /// Render on the GPU and compare with the f64 CPU reference; exit 0 exactly when it passes.
    Check {
        #[command(flatten)]
        common: Common,
        /// Print one JSON object instead of a summary.
        #[arg(long)]
        json: bool,
    },
    /// Benchmark the lighting pass against a CPU loop (light-fragment evaluations per second).
    Bench {
        /// Light counts to measure.
        #[arg(long, value_delimiter = ',', default_value = "1,16,256,4096")]
        lights: Vec<u32>,
        /// Timed repeats per case (after one warm-up); the fastest is reported.
        #[arg(long, default_value_t = 3)]
        repeats: u32,
        /// Cap on light-fragment evaluations per pass; images shrink from 1280x720 to fit.
        #[arg(long, default_value_t = 250_000_000)]
        max_evals: u64,
        /// Print JSON lines instead of a table.
        #[arg(long)]
        json: bool,
        #[arg(long)]
        validate: bool,
        #[arg(long)]
        device: Option<String>,
    },
}

fn load(common: &Common) -> Result<scene::Scene> {
    let mut s = match &common.scene {
        Some(path) => scene::load_scene(path)?,
        None => scene::builtin_scene(),
    };
    if let Some(w) = common.width {
        s.render.width = w;
    }
    if let Some(h) = common.height {
        s.render.height = h;
    }
    let origin = common
        .scene
        .as_deref()
        .map_or_else(|| "built-in scene".to_string(), |p| p.display().to_string());
    s.validate(&format!("{origin} (with --width/--height)"))?;
    Ok(s)
}

fn open(validate: bool, device: &Option<String>) -> Result<vk::Context> {
    vk::Context::new(&vk::ContextOptions {
        validate,
        device: device.clone(),
    })
}

/// Tear the device down; validation messages (teardown's included) are failures.
fn validation_result(ctx: vk::Context) -> Result<()> {
    let msgs = ctx.finish();
    if msgs.is_empty() {
        Ok(())
    } else {
        Err(Error::Invalid(format!(
            "the validation layer reported {} message(s):\n{}",
            msgs.len(),
            msgs.join("\n")
        )))
    }
}

fn run_render(common: &Common, out: &Path, gbuffer: Option<&Path>) -> Result<()> {
    // Refuse a bad output name before doing any work.
    output::ImageFormat::from_path(out)?;
    let s = load(common)?;
    let ctx = open(common.validate, &common.device)?;
    let options = render::RenderOptions {
        read_gbuffer: gbuffer.is_some(),
        ..Default::default()
    };
    let image = render::render(&ctx, &s, &options)?;
    let device = ctx.device_name.clone();
    validation_result(ctx)?;
    output::write_image(out, image.width, image.height, &image.hdr)?;
    if let (Some(prefix), Some(g)) = (gbuffer, &image.gbuffer) {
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
    }
    let ms = image
        .timings
        .map(|t| format!(", GPU {:.2} ms", t.gbuffer_ms + t.lighting_min_ms()))
        .unwrap_or_default();
    println!(
        "{}: {}x{}, {} objects, {} lights on {}{ms}",
        out.display(),
        image.width,
        image.height,
        s.objects.len(),
        s.lights.len(),
        device
    );
    Ok(())
}

fn run_check(common: &Common, json: bool) -> Result<bool> {
    let s = load(common)?;
    let ctx = open(common.validate, &common.device)?;
    let report = check::check(&ctx, &s)?;
    validation_result(ctx)?;
    if json {
        println!("{}", report.to_json());
    } else {
        let e = &report.end_to_end;
        let sh = &report.shading_only;
        println!(
            "{}: end to end max abs {:.3e}, max rel {:.3e}, PSNR {:.1} dB over {} pixels ({} excluded, limit {}); \
             shading only max abs {:.3e}, max rel {:.3e} over {} pixels; NaN {}, Inf {}",
            if report.pass { "PASS" } else { "FAIL" },
            e.max_abs_error,
            e.max_rel_error,
            e.psnr_db(),
            e.pixels_compared,
            e.pixels_excluded,
            report.excluded_limit,
            sh.max_abs_error,
            sh.max_rel_error,
            sh.pixels_compared,
            e.nan_count,
            e.inf_count
        );
    }
    Ok(report.pass)
}

fn run_bench(
    lights: &[u32],
    repeats: u32,
    max_evals: u64,
    json: bool,
    validate: bool,
    device: &Option<String>,
) -> Result<()> {
    let ctx = open(validate, device)?;
    if !json {
        println!(
            "lighting pass on {} vs CPU loop ({} rayon threads)",
            ctx.device_name,
            rayon::current_num_threads()
        );
        println!("| lights | image | GPU ms | CPU ms | GPU evals/s | CPU evals/s | GPU/CPU |");
        println!("|---:|---|---:|---:|---:|---:|---:|");
    }
    for &n in lights {
        let (w, h) = bench::case_size(n, max_evals);
        let c = bench::run_case(&ctx, n, w, h, repeats)?;
        if json {
            println!("{}", serde_json::to_string(&c).unwrap_or_default());
        } else {
            println!(
                "| {} | {}x{} | {:.2} | {:.2} | {:.1} M | {:.1} M | {:.2} |",
                c.lights,
                c.width,
                c.height,
                c.gpu_ms,
                c.cpu_ms,
                c.gpu_evals_per_s / 1e6,
                c.cpu_evals_per_s / 1e6,
                c.gpu_over_cpu
            );
        }
    }
    validation_result(ctx)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => run_render(
            &Common {
                scene: None,
                width: None,
                height: None,
                validate: false,
                device: None,
            },
            Path::new("deferred-phong.png"),
            None,
        )
        .map(|_| true),
        Some(Command::Render {
            common,
            out,
            gbuffer,
        }) => run_render(&common, &out, gbuffer.as_deref()).map(|_| true),
        Some(Command::Check { common, json }) => run_check(&common, json),
        Some(Command::Bench {
            lights,
            repeats,
            max_evals,
            json,
            validate,
            device,
        }) => run_bench(&lights, repeats, max_evals, json, validate, &device).map(|_| true),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(2),
        Err(e) => {
            eprintln!("deferred-phong: error: {e}");
            ExitCode::FAILURE
        }
    }
}
