//! The command line's rough edges a new user hit (issue 16), each held: file modes under the
//! umask, a closed pipe, nothing written on failure, what `-v` says, `compile_ms`, and the
//! rules of frame sequences against `[animation]`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::{Command, Stdio};

use common::{cli, temp_dir};

fn ok(run: &std::process::Output) -> String {
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    String::from_utf8_lossy(&run.stderr).into_owned()
}

fn mode(p: &Path) -> u32 {
    std::fs::metadata(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .permissions()
        .mode()
        & 0o777
}

/// The program run under `sh -c "umask U; exec BIN ARGS"`.
fn under_umask(umask: &str, args: &[&str], dir: &Path) -> std::process::Output {
    let bin = env!("CARGO_BIN_EXE_deferred-phong");
    let quoted: Vec<String> = args.iter().map(|a| format!("'{a}'")).collect();
    Command::new("sh")
        .arg("-c")
        .arg(format!("umask {umask}; exec '{bin}' {}", quoted.join(" ")))
        .current_dir(dir)
        .output()
        .unwrap()
}

#[test]
fn written_files_get_the_mode_the_umask_gives() {
    let dir = temp_dir("modes");
    let small = ["--width", "16", "--height", "9"];
    let args = |extra: &[&'static str]| -> Vec<&'static str> {
        let mut v = vec!["render"];
        v.extend(small);
        v.extend(extra);
        v
    };
    ok(&under_umask(
        "022",
        &args(&["--out", "a.png", "--gbuffer", "g", "--bound", "b.exr"]),
        dir.path(),
    ));
    for f in ["a.png", "g-position.exr", "g-ids.exr", "b.exr"] {
        assert_eq!(mode(&dir.path().join(f)), 0o644, "{f}");
    }
    ok(&under_umask(
        "022",
        &args(&["--frames", "2", "--out", "seq/f-%d.png"]),
        dir.path(),
    ));
    assert_eq!(mode(&dir.path().join("seq/f-1.png")), 0o644);
    // A stricter umask is honoured too, and a replaced file takes the new mode.
    ok(&under_umask("077", &args(&["--out", "a.png"]), dir.path()));
    assert_eq!(mode(&dir.path().join("a.png")), 0o600);
}

#[test]
fn a_closed_stdout_ends_the_program_quietly() {
    for args in [
        &["check", "--json", "--width", "16", "--height", "9"][..],
        &["plan"][..],
    ] {
        let mut child = cli()
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Close the read end before the program writes anything.
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            !stderr.contains("panicked") && !stderr.contains("Broken pipe"),
            "{args:?}: {stderr}"
        );
        // As cat and grep: ended by SIGPIPE (a shell reports 141), not exit 101.
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(out.status.signal(), Some(13), "{args:?}: {:?}", out.status);
    }
}

#[test]
fn a_failed_command_writes_nothing() {
    let dir = temp_dir("nothing");
    let d = dir.path();
    std::fs::write(d.join("blocker"), b"a file, not a folder").unwrap();
    // The G-buffer's folder is a file: refused before rendering, no image written, the
    // message names what the user asked for.
    let run = cli()
        .args(["render", "--width", "16", "--height", "9", "--out"])
        .arg(d.join("new.png"))
        .arg("--gbuffer")
        .arg(d.join("blocker/g"))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains("blocker") && !err.contains(".deferred-phong"),
        "{err}"
    );
    assert!(!d.join("new.png").exists());
    assert_eq!(
        std::fs::read(d.join("blocker")).unwrap(),
        b"a file, not a folder"
    );
    // An output that is the folder of another output.
    let run = cli()
        .args(["render", "--width", "16", "--height", "9", "--out"])
        .arg(d.join("x.png"))
        .arg("--gbuffer")
        .arg(d.join("x.png/g"))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    assert!(!d.join("x.png").exists());
    // A bad --bound name is refused before the image is written.
    let run = cli()
        .args(["render", "--width", "16", "--height", "9", "--out"])
        .arg(d.join("y.png"))
        .arg("--bound")
        .arg(d.join("bound.txt"))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    assert!(!d.join("y.png").exists());
    // Missing folders are created, for every destination alike.
    ok(&cli()
        .args(["render", "--width", "16", "--height", "9", "--out"])
        .arg(d.join("a/b/img.png"))
        .arg("--gbuffer")
        .arg(d.join("c/d/g"))
        .arg("--bound")
        .arg(d.join("e/bound.exr"))
        .output()
        .unwrap());
    for f in ["a/b/img.png", "c/d/g-color.exr", "e/bound.exr"] {
        assert!(d.join(f).is_file(), "{f}");
    }
    // The sweep refuses an --out inside a file before rendering.
    let run = cli()
        .args([
            "sweep", "--width", "16", "--height", "9", "--set", "hdr=f32",
        ])
        .arg("--out")
        .arg(d.join("blocker/sweep"))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&run.stderr).contains("blocker"));
    // No temporary file is left anywhere.
    let mut stray = Vec::new();
    let mut stack = vec![d.to_path_buf()];
    while let Some(p) = stack.pop() {
        for e in std::fs::read_dir(&p).unwrap() {
            let e = e.unwrap().path();
            if e.is_dir() {
                stack.push(e);
            } else if e.to_string_lossy().contains(".deferred-phong") {
                stray.push(e);
            }
        }
    }
    assert!(stray.is_empty(), "{stray:?}");
}

#[test]
fn verbose_says_device_plan_culling_compiles_and_pass_times() {
    let err = ok(&cli()
        .args(["-v", "render", "--width", "16", "--height", "9", "--out"])
        .arg(temp_dir("verbose").path().join("v.png"))
        .output()
        .unwrap());
    for want in [
        "info: device: ",
        "info: plan: ",
        "info: culling: ",
        "info: shader ",
        "gbuffer ",
        "lighting ",
    ] {
        assert!(err.contains(want), "render -v lacks {want:?}:\n{err}");
    }
    let err = ok(&cli()
        .args(["-v", "check", "--width", "16", "--height", "9"])
        .output()
        .unwrap());
    for want in [
        "info: device: ",
        "info: plan: ",
        "info: culling: ",
        "info: shader ",
    ] {
        assert!(err.contains(want), "check -v lacks {want:?}:\n{err}");
    }
    let err = ok(&cli().args(["-v", "plan"]).output().unwrap());
    for want in ["info: device: ", "info: plan: "] {
        assert!(err.contains(want), "plan -v lacks {want:?}:\n{err}");
    }
    // Without -v: warnings only.
    let quiet = ok(&cli().args(["plan"]).output().unwrap());
    assert!(!quiet.contains("info:"), "{quiet}");
}

#[test]
fn render_json_reports_compile_time_apart_from_the_frame() {
    let run = cli()
        .args([
            "render", "--width", "32", "--height", "18", "--json", "--out",
        ])
        .arg(temp_dir("compile").path().join("c.png"))
        .output()
        .unwrap();
    ok(&run);
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let compile = v["compile_ms"].as_f64().unwrap();
    let gpu = v["gpu_ms"].as_f64().unwrap();
    // Three GLSL compiles happen in the first frame of every process.
    assert_eq!(v["shader_compiles"], 3);
    assert!(compile > 0.0 && gpu > 0.0, "{v}");
    assert!(v["first_frame_gpu_ms"].as_f64().unwrap() > 0.0, "{v}");
    // The passes reported are the warm frame's: they add up to at most its GPU time.
    let passes: f64 = v["passes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["ms"].as_f64().unwrap())
        .sum();
    assert!(passes <= gpu * 1.01 + 0.05, "{passes} > {gpu}");
    // --once: one frame, no compile time of its own to report.
    let run = cli()
        .args([
            "render", "--width", "32", "--height", "18", "--json", "--once", "--out",
        ])
        .arg(temp_dir("once").path().join("c.png"))
        .output()
        .unwrap();
    ok(&run);
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert!(
        v["compile_ms"].is_null() && v["gpu_ms"] == v["first_frame_gpu_ms"],
        "{v}"
    );
}

const ANIMATED: &str = r#"
[render]
width = 24
height = 16
[camera]
position = [0, 1, 4]
target = [0, 0, 0]
[[light]]
type = "point"
position = [1, 2, 2]
[[object]]
primitive = "cube"
[animation]
frames = 3
orbit_deg = 90
"#;

#[test]
fn frame_sequences_follow_the_animation_and_warn_where_they_surprise() {
    let dir = temp_dir("anim");
    let d = dir.path();
    std::fs::write(d.join("anim.toml"), ANIMATED).unwrap();
    std::fs::write(
        d.join("still.toml"),
        ANIMATED.split("[animation]").next().unwrap(),
    )
    .unwrap();
    // A pattern without --frames renders the animation's frames.
    ok(&cli()
        .arg("render")
        .arg(d.join("anim.toml"))
        .arg("--out")
        .arg(d.join("a/f-%02d.png"))
        .output()
        .unwrap());
    for k in 0..3 {
        assert!(d.join(format!("a/f-{k:02}.png")).is_file(), "frame {k}");
    }
    assert!(!d.join("a/f-03.png").exists());
    // Past its frames the animation loops (frame 3 is frame 0), with a warning.
    let err = ok(&cli()
        .arg("render")
        .arg(d.join("anim.toml"))
        .args(["--frames", "4", "--out"])
        .arg(d.join("b/f-%d.png"))
        .output()
        .unwrap());
    assert!(err.contains("warn") && err.contains("loops"), "{err}");
    let px = |p: &str| image::open(d.join(p)).unwrap().to_rgb8().into_raw();
    assert_eq!(px("b/f-3.png"), px("b/f-0.png"));
    assert_ne!(px("b/f-1.png"), px("b/f-0.png"));
    // No [animation]: --frames warns that every frame is the same.
    let err = ok(&cli()
        .arg("render")
        .arg(d.join("still.toml"))
        .args(["--frames", "2", "--out"])
        .arg(d.join("c/f-%d.png"))
        .output()
        .unwrap());
    assert!(err.contains("no [animation]"), "{err}");
    // A plain --out renders frame 0 alone, silently.
    let err = ok(&cli()
        .arg("render")
        .arg(d.join("anim.toml"))
        .arg("--out")
        .arg(d.join("one.png"))
        .output()
        .unwrap());
    assert!(!err.contains("warn"), "{err}");
    assert_eq!(px("one.png"), px("a/f-00.png"));
}

#[test]
fn bench_subcommands_and_their_old_flags_agree() {
    let new = cli()
        .args([
            "bench", "frames", "-n", "2", "--width", "16", "--height", "9", "--json",
        ])
        .output()
        .unwrap();
    ok(&new);
    let old = cli()
        .args([
            "bench", "--frames", "2", "--width", "16", "--height", "9", "--json",
        ])
        .output()
        .unwrap();
    ok(&old);
    for run in [&new, &old] {
        let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
        assert_eq!(v["frames"], 2);
        assert_eq!(v["width"], 16);
    }
    let lighting = cli()
        .args([
            "bench",
            "lighting",
            "--lights",
            "1",
            "--repeats",
            "1",
            "--max-evals",
            "20000",
            "--json",
        ])
        .output()
        .unwrap();
    ok(&lighting);
    let v: serde_json::Value = serde_json::from_slice(&lighting.stdout).unwrap();
    assert_eq!(v["lights"], 1);
    // A subcommand and the old flags together are a usage error.
    let both = cli()
        .args(["bench", "--many-lights", "lighting"])
        .output()
        .unwrap();
    assert_eq!(both.status.code(), Some(2));
}

#[test]
fn set_help_lists_every_key_from_the_registry() {
    let run = cli().args(["render", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&run.stdout);
    for k in deferred_phong::settings::all() {
        assert!(help.contains(k.name), "render --help lacks {}", k.name);
    }
    assert!(help.contains("auto, builtin, squaring, exp2"), "{help}");
    // Every scene key is settable from the command line, and refused with the registry's words.
    let run = cli()
        .args(["plan", "--set", "specular=phong", "--json"])
        .output()
        .unwrap();
    ok(&run);
    let run = cli()
        .args(["plan", "--set", "specular=mirror"])
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&run.stderr).contains("blinn, phong"));
}

#[test]
fn the_sweep_header_names_the_scene_file_as_given() {
    let dir = temp_dir("sweep-title");
    std::fs::write(dir.path().join("my.toml"), ANIMATED).unwrap();
    let run = cli()
        .current_dir(dir.path())
        .args([
            "sweep",
            "my.toml",
            "--width",
            "24",
            "--height",
            "16",
            "--repeats",
            "1",
        ])
        .args(["--set", "hdr=f32", "--out", "out"])
        .output()
        .unwrap();
    ok(&run);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        stdout.starts_with("my.toml, 24x16: error against GPU time"),
        "{stdout}"
    );
    let svg = std::fs::read_to_string(dir.path().join("out/pareto.svg")).unwrap();
    assert!(
        svg.contains("my.toml") && svg.contains("legend"),
        "svg title or legend"
    );
}

/// What a new user typed (issue 29): each refused in one line that says what is wrong, in
/// plain words, before anything is rendered or written.
#[test]
fn inputs_a_user_types_get_one_plain_line() {
    let dir = temp_dir("inputs");
    let d = dir.path();
    let refused = |args: &[&str], want: &str| {
        let run = cli().current_dir(d).args(args).output().unwrap();
        let err = String::from_utf8_lossy(&run.stderr).into_owned();
        assert_eq!(run.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        for leak in ["os error", "entity not found", "[`", "unexpected argument"] {
            assert!(!err.contains(leak), "{args:?}: {err}");
        }
        err
    };
    let small = ["--width", "16", "--height", "9"];
    let with = |extra: &[&'static str]| -> Vec<&'static str> {
        let mut v = vec!["render"];
        v.extend(small);
        v.extend(extra);
        v
    };
    // Two outputs that are one file, by name, by the G-buffer's naming, through `..` and a
    // symbolic link.
    refused(
        &with(&["--out", "same.png", "--heatmap", "same.png"]),
        "are one file",
    );
    refused(
        &with(&["--gbuffer", "g2", "--bound", "g2-position.exr"]),
        "--bound",
    );
    std::fs::create_dir(d.join("sub")).unwrap();
    std::os::unix::fs::symlink(d.join("sub"), d.join("link")).unwrap();
    refused(
        &with(&["--out", "sub/a.png", "--heatmap", "link/a.png"]),
        "are one file",
    );
    refused(
        &with(&["--out", "x/a.png", "--heatmap", "x/b/../a.png"]),
        "are one file",
    );
    assert!(std::fs::read_dir(d.join("sub")).unwrap().next().is_none());
    assert!(!d.join("same.png").exists() && !d.join("x").exists());
    // A folder as the image.
    refused(&["render", "--out", "."], "is a folder");
    // Budgets that contradict each other, however they are typed.
    refused(
        &[
            "plan",
            "--set",
            "light_error=1/256",
            "--set",
            "light_cutoff=0.01",
        ],
        "not both",
    );
    // Negative numbers reach the registry's message, not the argument parser's.
    refused(&["render", "--width", "-160"], "width: -160");
    refused(&["plan", "--max-error", "-1"], "max_error: -1 must be");
    // check over no pixel.
    refused(
        &["check", "--sample", "0", "--width", "16", "--height", "9"],
        "--sample 0",
    );
    // sweep --replot of a folder no sweep wrote.
    refused(&["sweep", "--replot", "nowhere"], "no such file");
    // Scene files: the table of a missing field, one number of segments, a missing mesh's
    // object.
    let scene = |name: &str, text: &str| {
        std::fs::write(d.join(name), text).unwrap();
        name.to_string()
    };
    let cam = scene(
        "cam.toml",
        "[render]\nwidth = 16\nheight = 9\n[camera]\ntarget = [0, 0, 0]\n",
    );
    refused(
        &["plan", &cam],
        "cam.toml:4:1: [camera] missing field `position`",
    );
    let body = "[camera]\nposition = [0, 2, 5]\ntarget = [0, 0, 0]\n[[material]]\nname = \"m\"\n";
    let mesh = scene(
        "mesh.toml",
        &format!("{body}[[object]]\nmesh = \"nope.obj\"\n"),
    );
    refused(&["plan", &mesh], "object[0].mesh");
    let two = scene(
        "plane.toml",
        &format!("{body}[[object]]\nprimitive = \"plane\"\nsegments = [4, 8]\n"),
    );
    refused(&["plan", &two], "a plane has N x N cells");
    let one = scene(
        "one.toml",
        &format!("{body}[[object]]\nprimitive = \"plane\"\nsegments = 4\n"),
    );
    let run = cli().current_dir(d).args(["plan", &one]).output().unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}
