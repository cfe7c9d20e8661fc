//! The `deferred-phong` command line: parse arguments, run one command (src/commands/, one
//! module each), print one clear error.
//!
//! Exit status follows diff(1) and grep(1): 0 success (for `check`: it passed), 1 `check` ran
//! and the images differ beyond tolerance, 2 trouble (bad input, no device, usage error).
//! Every error is one line on stderr starting `deferred-phong: error:`. Library diagnostics
//! go through `log` to stderr (`-v`: device, plan, culling, compiles, per-pass times; `-vv`
//! debug; or `RUST_LOG`); progress bars appear on stderr only when it is a terminal and
//! `--quiet` is not given. A closed stdout ends the program quietly, as it does `cat`.

use std::io::Write;
use std::process::ExitCode;

use clap::{ArgAction, Parser, Subcommand};

mod commands;

use commands::Ui;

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

#[derive(Subcommand)]
enum Command {
    /// Render a scene (or a frame sequence) to PNG (clamped, sRGB) or EXR (linear float).
    Render(commands::render::Args),
    /// Render on the GPU and compare with the f64 CPU reference; exit 0 if it passes, 1 if not.
    Check(commands::check::Args),
    /// Error against run time: render every configuration of the accuracy/speed knobs K times,
    /// hold each against one f64 reference, and write DIR/sweep.csv, sweep.json, pareto.svg and
    /// pareto.png, with a Markdown table on stdout (docs/knobs.md).
    Sweep(commands::sweep::Args),
    /// Print the scene's plan: the passes that run, the attachments with formats and bytes per
    /// pixel, the culling choice, the defines of every shader, and what is left out and why.
    Plan(commands::plan::Args),
    /// Run the catalogue of stiff and extreme inputs; exit 0 if every case behaves, 1 if not.
    Stress(commands::stress::Args),
    /// Benchmarks: `bench lighting` (the default), `bench frames`, `bench many-lights`,
    /// `bench specialization`.
    Bench(commands::bench::Args),
    /// Show the scene in a window: orbit and fly, views of the G-buffer and light culling on
    /// keys, knobs on keys, live figures in the title; scripted with --frames/--keys.
    #[cfg(feature = "viewer")]
    View(commands::view::Args),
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

/// Let a write to a closed pipe end the process, as it does `cat` and `grep` (Rust ignores
/// SIGPIPE, so `println!` would panic with "Broken pipe" instead).
fn default_sigpipe() {
    #[cfg(unix)]
    {
        extern "C" {
            fn signal(signum: i32, handler: usize) -> usize;
        }
        const SIGPIPE: i32 = 13;
        const SIG_DFL: usize = 0;
        // SAFETY: restoring the default disposition of one signal before any thread starts;
        // `signal` has no other preconditions.
        unsafe {
            signal(SIGPIPE, SIG_DFL);
        }
    }
}

fn main() -> ExitCode {
    default_sigpipe();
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
    let result = match &cli.command {
        None => commands::render::exec(ui, &Default::default()),
        Some(Command::Render(a)) => commands::render::exec(ui, a),
        Some(Command::Check(a)) => commands::check::exec(ui, a),
        Some(Command::Sweep(a)) => commands::sweep::exec(ui, a),
        Some(Command::Plan(a)) => commands::plan::exec(ui, a),
        Some(Command::Stress(a)) => commands::stress::exec(ui, a),
        Some(Command::Bench(a)) => commands::bench::exec(ui, a),
        #[cfg(feature = "viewer")]
        Some(Command::View(a)) => commands::view::exec(ui, a),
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
                // Doc comments become help text: no rustdoc link syntax reaches a user.
                let values = a.get_possible_values();
                let mut texts: Vec<String> = [a.get_help(), a.get_long_help()]
                    .into_iter()
                    .flatten()
                    .map(|t| t.to_string())
                    .collect();
                texts.extend(
                    values
                        .iter()
                        .filter_map(|v| v.get_help().map(|h| h.to_string())),
                );
                for t in texts {
                    if t.contains("[`") {
                        missing.push(format!("{path} {}: rustdoc link in {t:?}", a.get_id()));
                    }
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
    fn set_help_is_the_registry() {
        let help = commands::set_help();
        for k in deferred_phong::settings::all() {
            assert!(help.contains(k.name), "{}", k.name);
        }
        assert!(help.contains("auto, builtin, squaring, exp2"));
    }
}
