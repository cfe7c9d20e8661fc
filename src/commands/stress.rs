//! `stress`: the catalogue of stiff and extreme inputs; exit 0 if every case behaves, 1 if
//! not.

use clap::Args as ClapArgs;
use deferred_phong::tools::{max_error, stress};
use deferred_phong::Result;

use super::{finish, print_json, DeviceArgs, Ui};

#[derive(ClapArgs, Clone)]
pub struct Args {
    /// Print one JSON object per case instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Plan every case that renders for each E (comma-separated: a radiance, a/b, 8bit,
    /// 16bit), render the choice and measure it: exit 1 if any plan that claims E breaks it.
    #[arg(long = "max-error", value_name = "E1,E2,...")]
    pub max_error: Option<String>,
    /// Calibrate the cost model --max-error plans with again, even where one is cached.
    #[arg(long, requires = "max_error")]
    pub recalibrate: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

pub fn exec(ui: Ui, a: &Args) -> Result<bool> {
    if let Some(v) = &a.max_error {
        return audit(ui, a, v);
    }
    let ctx = a.device.open()?;
    let cases = stress::catalogue();
    let bar = ui.bar(cases.len() as u64, "cases");
    let outcomes = stress::run(&ctx, &cases, |k| bar.set_position(k as u64));
    bar.finish_and_clear();
    let outcomes = outcomes?;
    finish(ctx)?;
    if a.json {
        for o in &outcomes {
            print_json(&serde_json::json!(o));
        }
    } else {
        ui.say(&stress::table(&outcomes));
    }
    let bad = outcomes.iter().filter(|o| !o.ok).count();
    if bad > 0 {
        log::error!("{bad} of {} stress cases misbehaved", outcomes.len());
    }
    Ok(bad == 0)
}

/// `stress --max-error`: every case planned for each E, and measured.
fn audit(ui: Ui, a: &Args, list: &str) -> Result<bool> {
    let es = super::max_error_list(list)?;
    let ctx = a.device.open()?;
    let cases = stress::catalogue();
    let bar = ui.bar(cases.len() as u64, "cases planned");
    let options = max_error::PlanOptions {
        cache: deferred_phong::tools::cost_model::default_cache_dir(),
        recalibrate: a.recalibrate,
        progress: None,
        stage: None,
    };
    let rows = stress::audit(&ctx, &cases, &es, &options, |k| bar.set_position(k as u64));
    bar.finish_and_clear();
    let rows = rows?;
    finish(ctx)?;
    if a.json {
        for r in &rows {
            print_json(&serde_json::json!(r));
        }
    }
    let violated = rows.iter().filter(|r| r.audit.violated()).count();
    let refused = rows.iter().filter(|r| r.audit.refused.is_some()).count();
    if !a.json {
        ui.say(&stress::audit_table(&rows));
        ui.say(&format!(
            "{} plans: {violated} violated, {refused} refused",
            rows.len()
        ));
    }
    if violated > 0 {
        log::error!(
            "{violated} of {} plans broke the E they claimed",
            rows.len()
        );
    }
    Ok(violated == 0)
}
