//! `check`: render on the GPU and compare with the f64 CPU reference; exit 0 if it passes, 1
//! if not.

use clap::Args as ClapArgs;
use deferred_phong::{check, Result};

use super::{finish, print_json, DeviceArgs, SceneArgs, Ui};

#[derive(ClapArgs, Clone)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub device: DeviceArgs,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Multiply every tolerance by S (0 demands bit-exact agreement with f64).
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub tolerance_scale: f64,
    /// Compare only N seeded random per-fragment-lit pixels against the exact f64 sum over
    /// every light (for scenes too large for a full reference).
    #[arg(long, value_name = "N")]
    pub sample: Option<u32>,
    /// The f64 reference: `exact` sums every light at every pixel; `tree` sums point lights
    /// without a range through a light hierarchy whose certified enclosure stays within 1/16
    /// of the tolerance (for a million such lights); `auto` picks the tree where the exact
    /// sum would take more than about a minute.
    #[arg(long, value_enum, value_name = "WHICH", default_value = "auto")]
    pub reference: check::ReferenceChoice,
}

pub fn exec(ui: Ui, a: &Args) -> Result<bool> {
    let s = a.scene.load()?;
    let ctx = a.device.open()?;
    let (s, choice) = super::planned(ui, &ctx, &s, a.scene.recalibrate)?;
    let bar = ui.bar(s.render.height as u64, "f64 reference rows");
    let progress = |done: u64, _total: u64| bar.set_position(done);
    let options = check::CheckOptions {
        tolerance_scale: a.tolerance_scale,
        progress: Some(&progress),
        sample: a.sample,
        reference: a.reference,
    };
    let report = check::check_with(&ctx, &s, &options);
    bar.finish_and_clear();
    let report = report?;
    finish(ctx)?;
    if a.json {
        let mut v = report.to_json();
        if let Some(c) = &choice {
            v["max_error_plan"] = c.to_json();
        }
        print_json(&v);
    } else {
        if let Some(c) = &choice {
            ui.say(&format!(
                "max_error {}: {}",
                c.max_error.name(),
                c.chosen.label
            ));
        }
        ui.say(&report.summary());
    }
    Ok(report.pass)
}
