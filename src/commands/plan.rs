//! `plan`: what the renderer runs for a scene (passes, attachments, culling, every shader's
//! defines) and what it leaves out, without rendering.

use clap::Args as ClapArgs;
use deferred_phong::frame::Frame;
use deferred_phong::Result;

use super::{finish, print_json, DeviceArgs, SceneArgs, Ui};

#[derive(ClapArgs, Clone)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub device: DeviceArgs,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn exec(ui: Ui, a: &Args) -> Result<bool> {
    let s = a.scene.load()?;
    let ctx = a.device.open()?;
    let (s, choice) = super::planned(ui, &ctx, &s, a.scene.recalibrate)?;
    let report = deferred_phong::plan::report(&ctx, &Frame::new(&s));
    finish(ctx)?;
    let mut report = report?;
    if let Some(c) = &choice {
        let explicit = s.render.explicit.contains("culling");
        report.planned_by(&c.max_error.name(), explicit);
    }
    log::info!(
        "plan: {} passes run, {} B/px of G-buffer, culling {}",
        report.passes.iter().filter(|p| p.1).count(),
        report.gbuffer_bytes_per_pixel,
        report.culling
    );
    if a.json {
        let mut v = report.to_json();
        v["max_error"] = choice
            .as_ref()
            .map_or(serde_json::Value::Null, |c| c.to_json());
        print_json(&v);
    } else {
        if let Some(c) = &choice {
            ui.say(&c.to_text());
        }
        ui.say(&report.to_text());
    }
    Ok(true)
}
