//! `stress`: the catalogue of stiff and extreme inputs; exit 0 if every case behaves, 1 if
//! not.

use clap::Args as ClapArgs;
use deferred_phong::tools::stress;
use deferred_phong::Result;

use super::{finish, print_json, DeviceArgs, Ui};

#[derive(ClapArgs, Clone)]
pub struct Args {
    /// Print one JSON object per case instead of a table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub device: DeviceArgs,
}

pub fn exec(ui: Ui, a: &Args) -> Result<bool> {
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
