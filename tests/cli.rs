//! The command line as a user runs it.

mod common;

use common::{cli, TempDir};

#[test]
fn no_arguments_renders_the_builtin_scene_to_deferred_phong_png() {
    let dir = TempDir::new("noargs");
    let run = cli().current_dir(&dir).output().unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let img = image::open(dir.join("deferred-phong.png"))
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
            "1,700",
            "--repeats",
            "1",
            "--max-evals",
            "2000000",
            "--json",
            "--validate",
        ])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&run.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    for (case, lights) in lines.iter().zip([1, 700]) {
        assert_eq!(case["lights"], lights);
        assert!(case["gpu_evals_per_s"].as_f64().unwrap() > 0.0);
        assert!(case["cpu_evals_per_s"].as_f64().unwrap() > 0.0);
        // The GPU pass and the CPU loop compute the same formula.
        assert!(case["max_rel_diff"].as_f64().unwrap() < 1e-4, "{case}");
    }
    assert_eq!(lines[1]["light_batches"], 2);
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
    let dir = TempDir::new("out");
    for name in ["a.png", "a.exr"] {
        let path = dir.join(name);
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
    let exr = image::open(dir.join("a.exr")).unwrap().to_rgb32f();
    let png = image::open(dir.join("a.png")).unwrap().to_rgb8();
    let (x, y) = (20, 15);
    let lin = exr.get_pixel(x, y).0[0];
    let enc = png.get_pixel(x, y).0[0] as f32 / 255.0;
    let want = deferred_phong::output::srgb_encode(lin);
    assert!((enc - want).abs() <= 1.0 / 255.0, "{enc} vs {want}");
}

#[test]
fn gbuffer_dump_writes_the_attachments() {
    let dir = TempDir::new("gbuf");
    let run = cli()
        .args(["render", "--width", "48", "--height", "27", "--out"])
        .arg(dir.join("img.exr"))
        .arg("--gbuffer")
        .arg(dir.join("g"))
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let ids = image::open(dir.join("g-ids.exr")).unwrap().to_rgba32f();
    let normal = image::open(dir.join("g-normal.exr")).unwrap().to_rgba32f();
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
        assert!(dir.join(name).is_file());
    }
}
