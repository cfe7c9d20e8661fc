//! The commands, one module each: a clap `Args` struct and an `exec` that calls the library
//! and prints what it returns (the library formats its own tables). What they share is here:
//! the scene and device arguments, progress bars, and the checks that run before any work
//! (every destination writable, every override valid).

use std::borrow::Cow;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Duration;

use clap::Args;
use deferred_phong::tools::max_error;
use deferred_phong::{scene, settings, vk, Error, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

pub mod bench;
pub mod check;
pub mod plan;
pub mod render;
pub mod stress;
pub mod sweep;
#[cfg(feature = "viewer")]
pub mod view;

/// `--set`'s help: every `[render]` key with its values, from the registry.
pub fn set_help() -> String {
    format!(
        "Set a [render] key, as in the scene file (repeatable; later ones win):\n{}\
         (docs/knobs.md has what each knob trades)",
        settings::help()
    )
}

/// The scene and its overrides.
#[derive(Args, Clone, Default)]
pub struct SceneArgs {
    /// Scene file (TOML); the built-in scene when omitted.
    pub scene: Option<PathBuf>,
    /// Override [render] width (pixels).
    #[arg(long, allow_hyphen_values = true)]
    pub width: Option<String>,
    /// Override [render] height (pixels).
    #[arg(long, allow_hyphen_values = true)]
    pub height: Option<String>,
    /// Override [render] culling: auto, none, tiled or clustered (= --set culling=MODE).
    #[arg(long, value_name = "MODE")]
    pub culling: Option<String>,
    /// Override [render] light_error: certified bound per pixel and channel (linear radiance)
    /// on what culling drops; 0 drops only lights that contribute exactly nothing
    /// (= --set light_error=EPS).
    #[arg(
        long,
        value_name = "EPS",
        conflicts_with = "light_cutoff",
        allow_hyphen_values = true
    )]
    pub light_error: Option<String>,
    /// Override [render] light_error_relative: the bound may grow to R times a certified lower
    /// bound of each pixel's value where that exceeds light_error (lightcuts' relative rule,
    /// certified; = --set light_error_relative=R).
    #[arg(
        long,
        value_name = "R",
        conflicts_with = "light_cutoff",
        allow_hyphen_values = true
    )]
    pub light_error_relative: Option<String>,
    /// Override [render] light_cutoff: drop each light whose own bound over a tile is below
    /// TAU (the usual engines' finite light ranges); the bound it costs is still certified
    /// (= --set light_cutoff=TAU).
    #[arg(long, value_name = "TAU", allow_hyphen_values = true)]
    pub light_cutoff: Option<String>,
    /// Set a [render] key (repeatable); `--help` lists every key and its values.
    #[arg(long = "set", value_name = "KEY=VALUE", long_help = set_help(), allow_hyphen_values = true)]
    pub set: Vec<String>,
    /// The largest error per channel (= --set max_error=E): a number > 0 (or a/b) in linear
    /// radiance, 8bit or 16bit (half a step of that sRGB encoding at the pixel's value); the
    /// knobs not set explicitly are chosen to keep it in the least predicted time (`sweep`:
    /// a comma-separated list, each a row).
    #[arg(long, value_name = "E", allow_hyphen_values = true)]
    pub max_error: Option<String>,
    /// Calibrate the cost model max_error plans with again, even where one is cached.
    #[arg(long)]
    pub recalibrate: bool,
}

impl SceneArgs {
    /// The scene file's name for titles: the file name as given, or "built-in scene".
    pub fn name(&self) -> String {
        self.scene
            .as_deref()
            .and_then(Path::file_name)
            .map_or("built-in scene".to_string(), |n| {
                n.to_string_lossy().into_owned()
            })
    }

    /// Load the scene and apply the overrides, every one through the settings registry.
    pub fn load(&self) -> Result<scene::Scene> {
        let mut s = match &self.scene {
            Some(path) => scene::load_scene(path)?,
            None => scene::builtin_scene(),
        };
        // (what the user typed, the registry assignment it stands for)
        let mut sets: Vec<(String, String)> = Vec::new();
        let named = [
            ("width", self.width.clone()),
            ("height", self.height.clone()),
            ("culling", self.culling.clone()),
            ("light_error", self.light_error.clone()),
            ("light_error_relative", self.light_error_relative.clone()),
            ("light_cutoff", self.light_cutoff.clone()),
            ("max_error", self.max_error.clone()),
        ];
        for (key, value) in named {
            if let Some(v) = value {
                let flag = key.replace('_', "-");
                sets.push((format!("--{flag} {v}"), format!("{key}={v}")));
            }
        }
        sets.extend(self.set.iter().map(|a| (format!("--set {a}"), a.clone())));
        // The command line's budget is one, as a scene file's is: a certified bound or the
        // anchors' cutoff, never both (the later would silently win).
        let key = |a: &str| a.split_once('=').map_or(a, |(k, _)| k).trim().to_string();
        let first = |keys: &[&str]| sets.iter().find(|(_, a)| keys.contains(&key(a).as_str()));
        if let (Some((certified, _)), Some((cutoff, _))) = (
            first(&["light_error", "light_error_relative"]),
            first(&["light_cutoff"]),
        ) {
            return Err(Error::Invalid(format!(
                "{certified} and {cutoff}: set light_error or light_cutoff, not both"
            )));
        }
        for (typed, a) in &sets {
            settings::apply(&mut s.render, a)
                .map_err(|e| Error::Invalid(format!("{typed}: {e}")))?;
        }
        let origin = self
            .scene
            .as_deref()
            .map_or_else(|| "built-in scene".to_string(), |p| p.display().to_string());
        s.validate(&format!("{origin} (with the command line's overrides)"))?;
        Ok(s)
    }
}

/// `--max-error E1,E2,...` (sweep, stress): the list, or one line saying what is wrong.
pub fn max_error_list(text: &str) -> Result<Vec<deferred_phong::settings::MaxError>> {
    deferred_phong::settings::MaxError::parse_list(text)
        .map_err(|m| Error::Invalid(format!("--max-error {text}: {m}")))
}

/// `scene` with the knobs its `max_error` chooses (as it is without one), and the choice;
/// refused (nothing rendered or written) where no configuration keeps it.
pub fn planned<'a>(
    ui: Ui,
    ctx: &vk::Context,
    scene: &'a scene::Scene,
    recalibrate: bool,
) -> Result<(Cow<'a, scene::Scene>, Option<max_error::Choice>)> {
    let Some(e) = scene.render.max_error else {
        return Ok((Cow::Borrowed(scene), None));
    };
    let bar = ui.bar(scene.render.height as u64, "max_error: ledger rows");
    let progress = |done: u64, _total: u64| bar.set_position(done);
    // Then the calibration (the first time on a device), the anchor and the probe: the bar
    // says which runs, so a first plan is never silent.
    let stage = |what: &str, done: u64, total: u64| {
        bar.set_message(format!("max_error: {what}"));
        bar.set_length(total.max(1));
        bar.set_position(done);
    };
    let choice = max_error::choose(
        ctx,
        scene,
        e,
        &max_error::PlanOptions {
            cache: deferred_phong::tools::cost_model::default_cache_dir(),
            recalibrate,
            progress: Some(&progress),
            stage: Some(&stage),
        },
    );
    bar.finish_and_clear();
    let choice = choice?;
    log::info!(
        "max_error {}: {} (predicted {:.2} ms, worst pixel {:.3} x E){}",
        e.name(),
        choice.chosen.label,
        choice.chosen.predicted.total_ms,
        choice.chosen.share,
        if choice.kept {
            ""
        } else {
            "; NOT kept: explicit knobs spend more"
        }
    );
    if !choice.kept {
        log::warn!(
            "max_error {} is not kept: the explicit knobs {} spend {:.3} x E (`plan` says where)",
            e.name(),
            choice.explicit.join(" "),
            choice.chosen.share
        );
    }
    Ok((Cow::Owned(choice.apply(scene)), Some(choice)))
}

/// Which device, and whether to validate.
#[derive(Args, Clone, Default)]
pub struct DeviceArgs {
    /// Enable VK_LAYER_KHRONOS_validation; any warning or error it reports fails the command.
    #[arg(long)]
    pub validate: bool,
    /// Use the first Vulkan device whose name contains this text (case-insensitive).
    #[arg(long, value_name = "NAME")]
    pub device: Option<String>,
}

impl DeviceArgs {
    pub fn open(&self) -> Result<vk::Context> {
        vk::Context::new(&vk::ContextOptions {
            validate: self.validate,
            device: self.device.clone(),
            ..Default::default()
        })
    }
}

/// Tear the device down; validation messages (teardown's included) are failures.
pub fn finish(ctx: vk::Context) -> Result<()> {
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

/// Output settings every command shares.
#[derive(Clone, Copy)]
pub struct Ui {
    pub quiet: bool,
}

impl Ui {
    /// A progress bar on stderr, drawn only for a terminal and without --quiet.
    pub fn bar(&self, len: u64, what: &str) -> ProgressBar {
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
    pub fn spinner(&self, what: &str) -> ProgressBar {
        let bar = self.bar(0, what);
        bar.set_style(
            ProgressStyle::with_template("{spinner} {msg} {elapsed}")
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        bar.enable_steady_tick(Duration::from_millis(120));
        bar
    }

    /// A line of the command's report on stdout (nothing with --quiet).
    pub fn say(&self, text: &str) {
        if !self.quiet {
            println!("{}", text.trim_end());
        }
    }
}

/// Requested machine-readable output: printed even with --quiet.
pub fn print_json(v: &serde_json::Value) {
    println!("{v}");
}

/// Every destination must be writable before any work starts (nothing is written when one is
/// not; missing folders are created only when the files are written), and no two may be one
/// file. Each comes with the flag that named it, which a refusal quotes.
pub fn check_destinations(paths: &[(&str, &Path)]) -> Result<()> {
    deferred_phong::output::check_distinct_named(paths)?;
    for (_, p) in paths {
        deferred_phong::output::check_writable(p)?;
    }
    Ok(())
}
