//! The command line as a user runs it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{cli, temp_dir};

#[test]
fn no_arguments_renders_the_builtin_scene_to_deferred_phong_png() {
    let dir = temp_dir("noargs");
    let run = cli().current_dir(dir.path()).output().unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let img = image::open(dir.path().join("deferred-phong.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(img.dimensions(), (960, 540));
    // Not a blank frame: the three spheres are red, green and blue.
    let saturated = |c: usize| {
        img.pixels()
            .filter(|p| {
                p.0[c] > 120
                    && p.0
                        .iter()
                        .enumerate()
                        .all(|(k, &v)| k == c || v as u32 + 40 < p.0[c] as u32)
            })
            .count()
    };
    for c in 0..3 {
        assert!(saturated(c) > 1000, "channel {c} has no sphere");
    }
}

#[test]
fn bench_mode_reports_each_case() {
    let run = cli()
        .args([
            "bench",
            "--lights",
            "1,1100",
            "--repeats",
            "1",
            "--max-evals",
            "2000000",
            "--json",
            "--validate",
        ])
        .output()
        .unwrap();
    let lines = json_lines(&run);
    assert_eq!(lines.len(), 2);
    for (case, lights) in lines.iter().zip([1, 1100]) {
        assert_eq!(case["lights"], lights);
        assert!(case["gpu_evals_per_s"].as_f64().unwrap() > 0.0);
        assert!(case["cpu_evals_per_s"].as_f64().unwrap() > 0.0);
        // The GPU pass and the CPU loop compute the same formula.
        assert!(case["max_rel_diff"].as_f64().unwrap() < 1e-4, "{case}");
    }
    // Point lights only: 64-byte records, 1,024 per batch on lavapipe (682 with 96 bytes).
    assert_eq!(lines[1]["light_batches"], 2);
    // The lights share L_a and L_s, which the plan folds; with --varied-intensities it cannot.
    let folded = |case: &serde_json::Value| {
        case["left_out"]
            .as_array()
            .unwrap()
            .iter()
            .any(|l| l.as_str().unwrap().contains("has L_s ="))
    };
    assert!(folded(&lines[1]), "{}", lines[1]);
    let run = cli()
        .args([
            "bench",
            "--lights",
            "64",
            "--repeats",
            "1",
            "--max-evals",
            "200000",
            "--varied-intensities",
            "--json",
        ])
        .output()
        .unwrap();
    let varied = json_lines(&run);
    assert_eq!(varied[0]["varied_intensities"], true);
    assert!(!folded(&varied[0]), "{}", varied[0]);
    assert!(varied[0]["max_rel_diff"].as_f64().unwrap() < 1e-4);
}

#[test]
fn cli_check_json_has_every_field_and_exit_code_follows_pass() {
    let run = cli()
        .args([
            "check",
            "--width",
            "48",
            "--height",
            "27",
            "--json",
            "--validate",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    let v: serde_json::Value =
        serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("{e}: {stdout}"));
    for k in [
        "pass",
        "tolerance",
        "pixels_compared",
        "pixels_excluded",
        "max_abs_error",
        "max_rel_error",
        "mean_abs_error",
        "psnr_db",
        "nan_count",
        "inf_count",
        "gpu_ms",
        "shading_only",
    ] {
        assert!(v.get(k).is_some(), "missing {k} in {v}");
    }
    for k in [
        "pixels_compared",
        "max_abs_error",
        "max_rel_error",
        "mean_abs_error",
        "psnr_db",
        "nan_count",
        "inf_count",
    ] {
        assert!(
            v["shading_only"].get(k).is_some(),
            "missing shading_only.{k}"
        );
    }
    assert_eq!(v["pass"], serde_json::json!(true));
    assert_eq!(run.status.code(), Some(0));
}

#[test]
fn cli_renders_png_and_exr() {
    let dir = temp_dir("out");
    for name in ["a.png", "a.exr"] {
        let path = dir.path().join(name);
        let run = cli()
            .args([
                "render",
                "--width",
                "40",
                "--height",
                "30",
                "--validate",
                "--out",
            ])
            .arg(&path)
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let img = image::open(&path).unwrap();
        assert_eq!((img.width(), img.height()), (40, 30));
    }
    // EXR keeps linear HDR values; PNG is sRGB-encoded and clamped.
    let exr = image::open(dir.path().join("a.exr")).unwrap().to_rgb32f();
    let png = image::open(dir.path().join("a.png")).unwrap().to_rgb8();
    let (x, y) = (20, 15);
    let lin = exr.get_pixel(x, y).0[0];
    let enc = png.get_pixel(x, y).0[0] as f32 / 255.0;
    let want = deferred_phong::output::srgb_encode(lin);
    assert!((enc - want).abs() <= 1.0 / 255.0, "{enc} vs {want}");
}

#[test]
fn gbuffer_dump_writes_the_attachments() {
    let dir = temp_dir("gbuf");
    let run = cli()
        .args(["render", "--width", "48", "--height", "27", "--out"])
        .arg(dir.path().join("img.exr"))
        .arg("--gbuffer")
        .arg(dir.path().join("g"))
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let ids = image::open(dir.path().join("g-ids.exr"))
        .unwrap()
        .to_rgba32f();
    let normal = image::open(dir.path().join("g-normal.exr"))
        .unwrap()
        .to_rgba32f();
    let mut covered = 0;
    for (i, n) in ids.pixels().zip(normal.pixels()) {
        if i.0[0] > 0.0 {
            covered += 1;
            let len = (n.0[0].powi(2) + n.0[1].powi(2) + n.0[2].powi(2)).sqrt();
            assert!((len - 1.0).abs() < 1e-3, "normal length {len}");
            assert!(i.0[0] <= 6.0 && i.0[0].fract() == 0.0);
        }
    }
    assert!(covered > 300);
    for name in ["g-position.exr", "g-color.exr"] {
        assert!(dir.path().join(name).is_file());
    }
}

/// stderr as lines, for the one-line error contract.
/// The JSON object on each stdout line of a run that must have succeeded.
fn json_lines(run: &std::process::Output) -> Vec<serde_json::Value> {
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    String::from_utf8_lossy(&run.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The one JSON object a successful run printed.
fn json_object(run: &std::process::Output) -> serde_json::Value {
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    serde_json::from_slice(&run.stdout).unwrap()
}

fn stderr_lines(run: &std::process::Output) -> Vec<String> {
    String::from_utf8_lossy(&run.stderr)
        .lines()
        .map(str::to_string)
        .collect()
}

#[test]
fn usage_errors_exit_2_with_one_error_line() {
    for args in [
        &["check", "--no-such-flag"][..],
        &["render", "--width", "wide"][..],
        &["no-such-command"][..],
    ] {
        let run = cli().args(args).output().unwrap();
        assert_eq!(run.status.code(), Some(2), "{args:?}");
        let lines = stderr_lines(&run);
        assert_eq!(lines.len(), 1, "{args:?}: {lines:?}");
        assert!(lines[0].starts_with("deferred-phong: error: "), "{lines:?}");
        assert!(run.stdout.is_empty());
    }
    // Help is not an error.
    let run = cli().args(["bench", "--help"]).output().unwrap();
    assert_eq!(run.status.code(), Some(0));
    let help = String::from_utf8_lossy(&run.stdout);
    assert!(help.contains("--validate") && help.contains("Enable VK_LAYER_KHRONOS_validation"));
}

#[test]
fn a_failed_check_exits_1_and_a_passed_one_0() {
    let base = ["check", "--width", "48", "--height", "27", "--json"];
    let run = cli()
        .args(base)
        .args(["--tolerance-scale", "0"])
        .output()
        .unwrap();
    assert_eq!(
        run.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(v["pass"], serde_json::json!(false));
    assert!(v["pixels_failed"].as_u64().unwrap() > 0);
    let run = cli().args(base).output().unwrap();
    assert_eq!(run.status.code(), Some(0));
    // Trouble is 2, not 1.
    let run = cli()
        .args(base)
        .args(["--tolerance-scale", "-1"])
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
}

#[test]
fn quiet_prints_nothing_on_success() {
    let dir = temp_dir("quiet");
    let run = cli()
        .args(["-q", "render", "--width", "16", "--height", "9", "--out"])
        .arg(dir.path().join("q.png"))
        .output()
        .unwrap();
    assert!(run.status.success());
    assert!(run.stdout.is_empty() && run.stderr.is_empty(), "{run:?}");
    assert!(dir.path().join("q.png").is_file());
}

#[test]
fn render_json_reports_timings_and_counts() {
    let dir = temp_dir("json");
    let run = cli()
        .args([
            "render", "--width", "32", "--height", "18", "--json", "--out",
        ])
        .arg(dir.path().join("j.exr"))
        .output()
        .unwrap();
    let v = json_object(&run);
    for k in [
        "width", "height", "objects", "lights", "device", "gpu_ms", "passes",
    ] {
        assert!(v.get(k).is_some(), "missing {k} in {v}");
    }
    let passes: Vec<&str> = v["passes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(passes, ["upload", "gbuffer", "lighting", "readback"]);
}

#[test]
fn render_frames_writes_a_numbered_sequence() {
    let dir = temp_dir("frames");
    let pattern = dir.path().join("seq").join("f-%03d.png");
    let run = cli()
        .args([
            "render",
            "--width",
            "48",
            "--height",
            "27",
            "--frames",
            "3",
            "--validate",
        ])
        .arg("--out")
        .arg(&pattern)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let frames: Vec<Vec<u8>> = (0..3)
        .map(|k| {
            let p = dir.path().join("seq").join(format!("f-{k:03}.png"));
            image::open(&p).unwrap().to_rgb8().into_raw()
        })
        .collect();
    // The built-in animation moves camera and lights: every frame differs.
    assert_ne!(frames[0], frames[1]);
    assert_ne!(frames[1], frames[2]);
    // Without a %d pattern a sequence has nowhere to go.
    let run = cli()
        .args(["render", "--frames", "2", "--out"])
        .arg(dir.path().join("plain.png"))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&run.stderr).contains("%d"));
}

#[test]
fn bench_frames_reports_steady_state_with_no_compiles_or_allocations() {
    let run = cli()
        .args([
            "bench",
            "--frames",
            "4",
            "--width",
            "64",
            "--height",
            "36",
            "--json",
            "--validate",
        ])
        .output()
        .unwrap();
    let v = json_object(&run);
    for k in [
        "frames",
        "first_frame_ms",
        "steady_frame_ms",
        "steady_gpu_ms",
        "steady_host_ms",
        "shader_compiles_after_first",
        "allocations_after_first",
        "device_bytes_first",
        "device_bytes_last",
    ] {
        assert!(v.get(k).is_some(), "missing {k} in {v}");
    }
    assert_eq!(v["frames"], 4);
    assert_eq!(v["shader_compiles_after_first"], 0);
    assert_eq!(v["allocations_after_first"], 0);
    assert_eq!(v["device_bytes_first"], v["device_bytes_last"]);
    assert!(v["steady_gpu_ms"].as_f64().unwrap() > 0.0);
}

/// `--rules` keeps only the rules named, in every variant that measures them, and names
/// each row's rule; an unknown rule is refused with the list.
#[test]
fn bench_many_lights_runs_only_the_rules_asked_for() {
    let run = cli()
        .args([
            "bench",
            "many-lights",
            "--counts",
            "100",
            "--sample",
            "10",
            "--size",
            "64x36",
            "--rules",
            "certified,exact",
            "--json",
        ])
        .output()
        .unwrap();
    let lines = json_lines(&run);
    // point: certified; spot: exact; range: exact
    let rules: Vec<&str> = lines.iter().map(|l| l["rule"].as_str().unwrap()).collect();
    assert_eq!(rules, ["certified", "exact", "exact"], "{lines:?}");
    let bad = cli()
        .args([
            "bench",
            "many-lights",
            "--counts",
            "100",
            "--rules",
            "fastest",
        ])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("`fastest` is not one of cutoff"), "{err}");
}

#[test]
fn bench_many_lights_prints_one_line_per_configuration() {
    let run = cli()
        .args([
            "bench",
            "many-lights",
            "--counts",
            "100,200",
            "--sample",
            "20",
            "--brute-max-evals",
            "2000000",
            "--size",
            "160x90",
            "--json",
        ])
        .output()
        .unwrap();
    let lines = json_lines(&run);
    // point: 8 configurations per count (cutoff tiled, clustered and through the light tree,
    // error with and without the far field, with the light tree and with its per-pixel cut,
    // relative); spot: 1; range: 3 (exact, tiled, clustered and through the light tree)
    assert_eq!(lines.len(), 24, "{lines:?}");
    for l in &lines {
        for k in [
            "lights",
            "culling",
            "light_error",
            "light_cutoff",
            "cull_ms",
            "shade_ms",
            "frame_ms",
            "brute_ms",
            "brute_extrapolated",
            "speedup",
            "lights_per_pixel_mean",
            "lights_per_pixel_max",
            "lights_needed_per_pixel_mean",
            "lights_needed_per_pixel_max",
            "bound_max",
            "measured_max_abs_error",
            "far_field",
            "light_error_relative",
            "light_tree",
            "pixel_cut",
            "tree_ms",
            "far_nodes_per_tile_mean",
            "tree_fallback_tiles",
            "light_buffer_bytes",
            "tree_bytes",
            "list_bytes",
            "specular_floor_per_tile_mean",
            "specular_floor_per_tile_max",
        ] {
            assert!(l.get(k).is_some(), "missing {k} in {l}");
        }
        assert_eq!(l["light_tree"], l["tree_ms"].is_number(), "{l}");
        // the specular floor: in the rows certified per tile by an absolute budget, and no
        // more than the lights
        let floor = &l["specular_floor_per_tile_max"];
        let per_tile = ["certified", "certified-no-far", "certified-tree"];
        assert_eq!(
            floor.is_number(),
            per_tile.contains(&l["rule"].as_str().unwrap()),
            "{l}"
        );
        if let Some(f) = floor.as_u64() {
            assert!(f <= l["lights"].as_u64().unwrap(), "{l}");
        }
        assert_eq!(l["bound_violations"], 0, "{l}");
        assert!(
            l["measured_max_abs_error"].as_f64().unwrap()
                <= l["bound_max"].as_f64().unwrap() + 1e-3,
            "{l}"
        );
        // 100 lights x 160x90 is measured, 200 extrapolated from its rate
        assert_eq!(l["brute_extrapolated"], l["lights"] == 200, "{l}");
        if l["variant"] == "range" {
            // exact culling by range: nothing certified, nothing lost
            assert_eq!(l["bound_max"], 0.0, "{l}");
            assert!(l["measured_max_abs_error"].as_f64().unwrap() < 1e-4, "{l}");
        }
    }
}

#[test]
fn plan_prints_passes_attachments_defines_and_what_is_left_out() {
    let run = cli()
        .args(["plan", "--json", "--set", "normals=oct16"])
        .output()
        .unwrap();
    let v = json_object(&run);
    for k in [
        "plan",
        "passes",
        "attachments",
        "culling",
        "shaders",
        "left_out",
    ] {
        assert!(v.get(k).is_some(), "missing {k} in {v}");
    }
    assert_eq!(v["gbuffer_bytes_per_pixel"], 48);
    let text = cli().args(["plan"]).output().unwrap();
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("left out:") && text.contains("lighting.comp:"),
        "{text}"
    );
    // The budget in force, and what it promises.
    let culled = cli()
        .args(["plan", "--culling", "tiled", "--light-cutoff", "1/256"])
        .output()
        .unwrap();
    let culled = String::from_utf8_lossy(&culled.stdout);
    assert!(
        culled.contains("budget: light_cutoff = 1/256: the anchors' rule")
            && culled.contains("nothing is promised in advance"),
        "{culled}"
    );
}

#[test]
fn sweep_writes_its_files_and_refuses_a_bad_set() {
    let dir = tempfile::tempdir().unwrap();
    let run = cli()
        .args(["sweep", "--width", "48", "--height", "32", "--repeats", "1"])
        .args(["--set", "hdr=f32,f16", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let table = String::from_utf8_lossy(&run.stdout);
    assert!(
        table.contains("| default |") && table.contains("| hdr=f16 |"),
        "{table}"
    );
    for f in ["sweep.csv", "sweep.json", "pareto.svg", "pareto.png"] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
    let bad = cli().args(["sweep", "--set", "tile=5"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("tile"));
}
