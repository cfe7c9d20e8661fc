//! `sweep`: error against run time over the accuracy/speed knobs.

use std::path::PathBuf;

use clap::Args as ClapArgs;
use deferred_phong::tools::sweep;
use deferred_phong::Result;

use super::{check_destinations, finish, print_json, DeviceArgs, Ui};

#[derive(ClapArgs, Clone)]
pub struct Args {
    /// Scene file (TOML); the built-in scene when omitted.
    pub scene: Option<PathBuf>,
    /// Override [render] width (pixels).
    #[arg(long, allow_hyphen_values = true)]
    pub width: Option<String>,
    /// Override [render] height (pixels).
    #[arg(long, allow_hyphen_values = true)]
    pub height: Option<String>,
    /// Sweep KNOB over V1,V2,... (repeatable: the cross product is swept). Without any, each
    /// knob is swept alone through its default values (docs/knobs.md).
    #[arg(long = "set", value_name = "KNOB=V1,V2,...")]
    pub set: Vec<String>,
    /// Timed renders per configuration (median and spread reported).
    #[arg(long, default_value_t = 5)]
    pub repeats: u32,
    /// Directory for sweep.csv, sweep.json, pareto.svg and pareto.png (created if missing).
    #[arg(long, default_value = "sweep")]
    pub out: PathBuf,
    /// Compare only N seeded lit pixels against the f64 reference (large scenes).
    #[arg(long, value_name = "N")]
    pub sample: Option<u32>,
    /// Plan each E of a comma-separated list (a radiance, a/b, 8bit, 16bit) with max_error
    /// first: each choice is a row, every row is measured against every E (its share_E
    /// column), and a table says whether each choice lands on the measured front.
    #[arg(
        long = "max-error",
        value_name = "E1,E2,...",
        allow_hyphen_values = true
    )]
    pub max_error: Option<String>,
    /// Calibrate the cost model --max-error plans with again, even where one is cached.
    #[arg(long, requires = "max_error")]
    pub recalibrate: bool,
    /// Print sweep.json to stdout instead of the Markdown table.
    #[arg(long)]
    pub json: bool,
    /// Measure nothing: draw DIR/pareto.svg and pareto.png again from DIR/sweep.json (a
    /// sweep's saved rows; SCENE names the plot's title).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["set", "json", "sample", "max_error"])]
    pub replot: Option<PathBuf>,
    #[command(flatten)]
    pub device: DeviceArgs,
}

pub fn exec(ui: Ui, a: &Args) -> Result<bool> {
    let scene = super::SceneArgs {
        scene: a.scene.clone(),
        width: a.width.clone(),
        height: a.height.clone(),
        ..Default::default()
    };
    if let Some(dir) = &a.replot {
        let written = sweep::replot(dir, &scene.name())?;
        let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
        ui.say(&format!("wrote {}", names.join(", ")));
        return Ok(true);
    }
    let s = scene.load()?;
    // Refuse a bad --set or an unwritable --out before opening the device.
    let configs = sweep::configurations(&s.render, &a.set)?;
    let max_errors = match &a.max_error {
        Some(v) => super::max_error_list(v)?,
        None => Vec::new(),
    };
    check_destinations(&[("--out", a.out.join("sweep.csv").as_path())])?;
    let ctx = a.device.open()?;
    let bar = ui.bar((configs.len() + max_errors.len()) as u64, "sweep");
    let progress = |done: usize, total: usize, what: &str| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
        bar.set_message(what.to_string());
    };
    let options = sweep::SweepOptions {
        sets: a.set.clone(),
        repeats: a.repeats,
        sample: a.sample,
        max_errors,
        cache: deferred_phong::tools::cost_model::default_cache_dir(),
        recalibrate: a.recalibrate,
        progress: Some(&progress),
    };
    let report = sweep::sweep(&ctx, &s, &options);
    bar.finish_and_clear();
    let report = report?;
    finish(ctx)?;
    let title = sweep::title(
        &scene.name(),
        report.width as u64,
        report.height as u64,
        &report.device,
    );
    let written = report.write(&a.out, &title)?;
    if a.json {
        print_json(&report.to_json());
    } else {
        ui.say(&format!(
            "{title}; {} repeats, reference {}",
            report.repeats, report.reference
        ));
        ui.say("");
        ui.say(&report.to_markdown());
        let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
        ui.say(&format!("\nwrote {}", names.join(", ")));
    }
    Ok(true)
}
