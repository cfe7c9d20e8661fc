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
    /// Also write each shader the scene runs, after the preprocessor (includes expanded,
    /// every #if decided, the defines listed at its top), to DIR: exactly what glslang
    /// compiles, one file per variant (gbuffer.vert, gbuffer.frag, cull-level-N.comp,
    /// lighting.comp).
    #[arg(long, value_name = "DIR")]
    pub dump_glsl: Option<std::path::PathBuf>,
}

pub fn exec(ui: Ui, a: &Args) -> Result<bool> {
    let s = a.scene.load()?;
    let ctx = a.device.open()?;
    let (s, choice) = super::planned(ui, &ctx, &s, a.scene.recalibrate)?;
    let frame = Frame::new(&s);
    let report = deferred_phong::plan::report(&ctx, &frame);
    let dumped = match (&report, &a.dump_glsl) {
        (Ok(_), Some(dir)) => Some(dump_glsl(&ctx, &frame, dir)),
        _ => None,
    };
    finish(ctx)?;
    let mut report = report?;
    if let Some(d) = dumped {
        let files = d?;
        log::info!(
            "plan: wrote {files} shaders to {}",
            a.dump_glsl
                .as_ref()
                .map_or_else(String::new, |p| p.display().to_string())
        );
    }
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

/// Write each shader variant `frame` runs on `ctx`'s device, preprocessed, to `dir`: all of
/// them or none (`output::write_all_or_nothing`). Returns how many.
fn dump_glsl(
    ctx: &deferred_phong::vk::Context,
    frame: &Frame,
    dir: &std::path::Path,
) -> Result<usize> {
    use deferred_phong::plan;
    let p = plan::Plan::for_frame(frame);
    let mut files = Vec::new();
    for v in plan::shader_variants(ctx, frame, &p) {
        let text = deferred_phong::vk::shader::preprocess(v.file, &v.defines)?;
        let mut head = format!(
            "// {}: glsl/{} after glslang's preprocessor (deferred-phong plan --dump-glsl),\n\
             // with these defines:\n",
            v.label, v.file
        );
        for (k, val) in &v.defines {
            head.push_str(&format!("//   {k} = {val}\n"));
        }
        files.push((dir.join(dump_name(&v.label)), (head + &text).into_bytes()));
    }
    let n = files.len();
    deferred_phong::output::write_all_or_nothing(&files)?;
    Ok(n)
}

/// A variant's file name: its label with the culling level folded in
/// (`cull.comp (level 2)` -> `cull-level-2.comp`).
fn dump_name(label: &str) -> String {
    match label.split_once(" (level ") {
        Some((file, rest)) => {
            let level = rest.trim_end_matches(')');
            match file.rsplit_once('.') {
                Some((stem, ext)) => format!("{stem}-level-{level}.{ext}"),
                None => format!("{file}-level-{level}"),
            }
        }
        None => label.to_string(),
    }
}
