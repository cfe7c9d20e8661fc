//! `deferred-phong view` in a real window: each test starts its own Xvfb (a headless X
//! server; `.ci/install-deps` installs it) and runs the viewer's scripted mode on lavapipe
//! with the validation layer on, which fails the run on any message. The screenshot is the
//! last presented image, read back from the swapchain.

#![cfg(feature = "viewer")]
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{cli, temp_dir};

/// A private X server, killed when dropped.
struct Xvfb {
    child: Child,
    display: String,
}

impl Xvfb {
    fn start() -> Xvfb {
        // -displayfd: the server picks a free display and writes its number on fd 1.
        let mut child = Command::new("Xvfb")
            .args([
                "-displayfd",
                "1",
                "-screen",
                "0",
                "1024x768x24",
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("Xvfb, for the viewer's tests (bash .ci/install-deps installs it)");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let n: u32 = line
            .trim()
            .parse()
            .expect("Xvfb printed its display number");
        Xvfb {
            child,
            display: format!(":{n}"),
        }
    }

    /// `deferred-phong view ARGS` on this display, validated; killed (and the test failed)
    /// after two minutes, so a hung window cannot hang the suite.
    fn view(&self, args: &[&str]) -> Output {
        self.view_with(args, &[])
    }

    /// [`Xvfb::view`] with more environment variables.
    fn view_with(&self, args: &[&str], env: &[(&str, &str)]) -> Output {
        let mut child = cli()
            .arg("view")
            .args(["--validate", "-q"])
            .args(args)
            .envs(env.iter().copied())
            .env("DISPLAY", &self.display)
            .env_remove("WAYLAND_DISPLAY")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(120);
        while child.try_wait().unwrap().is_none() {
            if Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                panic!("view {args:?} did not finish within 120 s");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        // The outputs are small (a JSON line, an error line): the pipes never filled.
        child.wait_with_output().unwrap()
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn ok(run: &Output) {
    assert!(
        run.status.success(),
        "exit {:?}: {}",
        run.status.code(),
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(
        run.stderr.is_empty(),
        "stderr: {}",
        String::from_utf8_lossy(&run.stderr)
    );
}

fn png(path: &Path) -> image::RgbImage {
    image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8()
}

/// The largest difference of any channel of any pixel (the images must be the same size).
fn max_diff(a: &image::RgbImage, b: &image::RgbImage) -> u8 {
    assert_eq!(a.dimensions(), b.dimensions());
    a.as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(x, y)| x.abs_diff(*y))
        .max()
        .unwrap_or(0)
}

fn render(args: &[&str], out: &Path) {
    let run = cli()
        .args(["render", "-q", "--out"])
        .arg(out)
        .args(args)
        .output()
        .unwrap();
    ok(&run);
}

const SIZE: [&str; 4] = ["--width", "160", "--height", "90"];

#[test]
fn the_lit_screenshot_equals_render_within_8_bit_rounding() {
    let x = Xvfb::start();
    let dir = temp_dir("viewer-lit");
    let (shot, png_out) = (dir.path().join("shot.png"), dir.path().join("render.png"));
    let mut args = SIZE.to_vec();
    args.extend(["--frames", "3", "--screenshot", shot.to_str().unwrap()]);
    ok(&x.view(&args));
    render(&SIZE, &png_out);
    let (a, b) = (png(&shot), png(&png_out));
    assert_eq!(a.dimensions(), (160, 90));
    // The swapchain blit encodes sRGB on the GPU, `render` on the host: a step at most.
    assert!(max_diff(&a, &b) <= 1, "differ by {}", max_diff(&a, &b));
    // Not a blank window: the picture has the scene's contrast.
    let lum: Vec<u32> = a
        .pixels()
        .map(|p| p.0.iter().map(|&c| c as u32).sum())
        .collect();
    assert!(lum.iter().max().unwrap() - lum.iter().min().unwrap() > 200);
}

#[test]
fn each_view_equals_its_headless_counterpart() {
    let x = Xvfb::start();
    let dir = temp_dir("viewer-views");
    let mut culled = SIZE.to_vec();
    culled.extend(["--culling", "tiled"]);
    for view in [
        "position", "normal", "material", "object", "lights", "bound", "tiles",
    ] {
        let shot = dir.path().join(format!("{view}-shot.png"));
        let headless = dir.path().join(format!("{view}.png"));
        // Reached by keys from the lit view: `view:NAME` after the first frame.
        let keys = format!("view:{view}");
        let mut args = culled.clone();
        args.extend(["--keys", &keys, "--screenshot", shot.to_str().unwrap()]);
        ok(&x.view(&args));
        let mut r = culled.clone();
        r.extend(["--view", view]);
        render(&r, &headless);
        let (a, b) = (png(&shot), png(&headless));
        assert_eq!(
            max_diff(&a, &b),
            0,
            "view {view} differs from render --view"
        );
    }
}

#[test]
fn a_resize_mid_run_renders_at_the_new_size() {
    let x = Xvfb::start();
    let dir = temp_dir("viewer-resize");
    let (shot, small) = (dir.path().join("shot.png"), dir.path().join("small.png"));
    let mut args = SIZE.to_vec();
    // Larger, then smaller than the first size: the renderer's targets follow both ways.
    args.extend([
        "--keys",
        "v,resize:240x160,wait,resize:120x80,shift+v,wait",
        "--screenshot",
        shot.to_str().unwrap(),
        "--json",
    ]);
    let start = std::time::Instant::now();
    let run = x.view(&args);
    let wall_ms = start.elapsed().as_secs_f64() * 1e3;
    ok(&run);
    let report: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    // The figures are means over the run: the frame interval's over every interval (so the
    // intervals fit in the run's wall time), the GPU time's over the frames whose timings
    // arrived, at most one per frame.
    let frames = report["frames"].as_u64().unwrap();
    let (frame_ms, gpu_ms) = (report["frame_ms"].as_f64(), report["gpu_ms"].as_f64());
    let gpu_frames = report["gpu_frames"].as_u64().unwrap();
    assert!(
        frames >= 4 && (1..=frames).contains(&gpu_frames),
        "{report}"
    );
    assert!(
        frame_ms.is_some_and(|f| f > 0.0 && f * (frames - 1) as f64 <= wall_ms),
        "{report}"
    );
    assert!(gpu_ms.is_some_and(|g| g > 0.0 && g.is_finite()), "{report}");
    assert_eq!(report["width"], 120);
    assert_eq!(report["view"], "lit");
    assert!(report["resizes"].as_u64().unwrap() >= 2, "{report}");
    render(&["--width", "120", "--height", "80"], &small);
    assert!(max_diff(&png(&shot), &png(&small)) <= 1);
}

#[test]
fn closing_mid_run_is_clean_and_writes_nothing() {
    let x = Xvfb::start();
    let dir = temp_dir("viewer-close");
    let shot = dir.path().join("shot.png");
    let mut args = SIZE.to_vec();
    // `esc` closes the window after the second frame of five: the run ends there, validation
    // silent and every allocation back (the viewer checks), and no screenshot of a frame that
    // was never presented.
    args.extend([
        "--frames",
        "5",
        "--keys",
        "v,esc",
        "--screenshot",
        shot.to_str().unwrap(),
        "--json",
    ]);
    let run = x.view(&args);
    ok(&run);
    let report: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(report["frames"], 2, "{report}");
    assert!(!shot.exists());
}

#[test]
fn knobs_and_the_camera_on_keys() {
    let x = Xvfb::start();
    let dir = temp_dir("viewer-knobs");
    let scene = dir.path().join("cloud.toml");
    std::fs::write(
        &scene,
        "[render]\nwidth = 128\nheight = 72\n\n[camera]\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n\n\
         [[light_cloud]]\ncount = 64\nseed = 3\nbounds_min = [-3, 0.2, -3]\nbounds_max = [3, 1, 3]\n\
         attenuation = [2, 0, 1]\n\n[[light]]\ntype = \"ambient\"\nintensity = 0.05\n\n\
         [[object]]\nprimitive = \"plane\"\nscale = 4\n\n[[object]]\nprimitive = \"sphere\"\n",
    )
    .unwrap();
    let s = scene.to_str().unwrap();
    let shot = dir.path().join("shot.png");
    let headless = dir.path().join("render.png");
    let run_keys = |keys: &str| {
        let run = x.view(&[
            s,
            "--keys",
            keys,
            "--screenshot",
            shot.to_str().unwrap(),
            "--json",
        ]);
        ok(&run);
        let report: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
        assert_eq!(
            report["frames"].as_u64().unwrap() as usize,
            keys.split(',').count() + 1
        );
        png(&shot)
    };
    render(&[s], &headless);
    let reference = png(&headless);
    // Every knob, both ways, then back to where it started (culling four times round, the
    // light cloud doubled and halved, the specular model and precision and camera reset).
    let all = "c,c,],[,b,p,l,k,space,space,orbit:80:20,look:5:-5,w,s,d,a,e,q,+,-,h,c,c,b,p,p,r";
    assert!(
        max_diff(&run_keys(all), &reference) <= 1,
        "keys left a change behind"
    );
    // The camera moves: an orbit changes the picture.
    assert!(max_diff(&run_keys("orbit:120:0"), &reference) > 16);
    // Blinn-Phong to Phong moves the highlights.
    assert!(max_diff(&run_keys("b"), &reference) > 1);
    // Halving the cloud darkens the floor.
    let fewer = run_keys("k");
    let sum = |i: &image::RgbImage| i.as_raw().iter().map(|&c| c as u64).sum::<u64>();
    assert!(sum(&fewer) < sum(&reference));
}

#[test]
fn no_display_is_one_clear_line() {
    let run = cli()
        .args(["view", "--frames", "1"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .stdout(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("no display"), "{err}");
    // A display that is not there: one line that names it.
    let run = cli()
        .args(["view", "--frames", "1"])
        .env("DISPLAY", ":65000")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("cannot open the X display :65000"), "{err}");
    // Bad scripts and destinations fail before any window opens.
    for args in [
        &["--keys", "v,,v"][..],
        &["--keys", "nope"],
        &["--frames", "2", "--keys", "v,v"],
        &["--frames", "0"],
        &["--view", "depth"],
        &["--screenshot", "a.exr", "--frames", "1"],
        &["--screenshot", "a.png"],
    ] {
        let run = cli().arg("view").args(args).output().unwrap();
        assert_eq!(run.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(!err.contains("no display"), "{args:?}: {err}");
    }
    // render --view: an unknown view, a view to EXR, a view of a sequence, each refused
    // before anything is written.
    let dir = temp_dir("viewer-render-view");
    for args in [
        &["--view", "depth", "--out", "a.png"][..],
        &["--view", "normal", "--out", "a.exr"],
        &["--view", "normal", "--frames", "2", "--out", "f-%d.png"],
    ] {
        let run = cli()
            .arg("render")
            .args(args)
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert_eq!(run.status.code(), Some(2), "{args:?}");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            0,
            "{args:?} wrote"
        );
    }
}

/// The script that aborted with heap corruption in 1 run of 11 (issue 29: culling turned
/// off under a read-back view, which replaced the targets, then a resize: the lighting
/// pass's unused bindings still named the destroyed cluster and bound images, and lavapipe
/// takes a reference on every binding of a bound set, docs/PLATFORM.md), and one through
/// every knob, view and resize, each run twice with glibc's heap checks on
/// (`libc_malloc_debug`, `MALLOC_CHECK_=3`, freed memory overwritten): every run exits 0 and
/// a script's runs write one screenshot. (`tests/lavapipe_stale_descriptor.rs` is the
/// driver's fault alone; docs/measurements.md, "Viewer soak", the 300-run loop.)
#[test]
fn scripted_runs_repeat_without_a_memory_fault() {
    let x = Xvfb::start();
    let dir = temp_dir("viewer-soak");
    let debug = "/lib/x86_64-linux-gnu/libc_malloc_debug.so.0";
    let mut env = vec![("MALLOC_CHECK_", "3"), ("MALLOC_PERTURB_", "165")];
    if Path::new(debug).exists() {
        env.push(("LD_PRELOAD", debug));
    }
    for (name, keys) in [
        ("issue", "v,v,c,c,c,c,resize:320x180,orbit:40:0,view:normal"),
        (
            "every",
            "c,view:bound,c,c,view:tiles,c,],[,b,p,view:lights,resize:200x120,l,k,v,r,view:lit",
        ),
    ] {
        let mut shots = Vec::new();
        for k in 0..2 {
            let shot = dir.path().join(format!("{name}-{k}.png"));
            let mut args = SIZE.to_vec();
            args.extend(["--frames", "20", "--keys", keys]);
            args.extend(["--screenshot", shot.to_str().unwrap()]);
            let run = x.view_with(&args, &env);
            ok(&run);
            shots.push(png(&shot));
        }
        assert_eq!(max_diff(&shots[0], &shots[1]), 0, "{name}: the runs differ");
    }
}
