//! `max_error` (docs/plans.md, "max_error"): what it accepts and refuses, that a planned frame
//! keeps its error as `check` measures it (and that the measurement can fail: an explicit knob
//! that spends more is reported, not hidden), and the cost model's cache.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;
use deferred_phong::check::{check_with, CheckOptions};
use deferred_phong::scene::{builtin_scene, Scene};
use deferred_phong::settings::{apply, MaxError, Normals, Precision};
use deferred_phong::tools::cost_model::{CostModel, Source};
use deferred_phong::tools::max_error::{audit, choose, PlanOptions};
use deferred_phong::tools::sweep::{sweep, SweepOptions};

#[test]
fn max_error_reads_numbers_and_words_and_refuses_the_rest() {
    // Plans measure times: no other test of this binary beside them.
    let _one = one_at_a_time();
    let mut s = builtin_scene().render;
    for (text, want) in [
        ("8bit", MaxError::Srgb(8)),
        ("16bit", MaxError::Srgb(16)),
        ("1/256", MaxError::Radiance(1.0 / 256.0)),
        ("1e-4", MaxError::Radiance(1e-4)),
    ] {
        apply(&mut s, &format!("max_error={text}")).unwrap();
        assert_eq!(s.max_error, Some(want), "{text}");
    }
    apply(&mut s, "max_error=none").unwrap();
    assert_eq!(s.max_error, None);
    // Its name reads back as the same value; sweep's lists.
    for e in [
        MaxError::Radiance(1.0 / 64.0),
        MaxError::Radiance(1e-4),
        MaxError::Radiance(3.0),
        MaxError::Srgb(8),
    ] {
        apply(&mut s, &format!("max_error={}", e.name())).unwrap();
        assert_eq!(s.max_error, Some(e), "{}", e.name());
    }
    assert_eq!(MaxError::Radiance(1.0 / 256.0).name(), "1/256");
    assert_eq!(
        MaxError::parse_list("1/64, 8bit,1e-4").unwrap(),
        [
            MaxError::Radiance(1.0 / 64.0),
            MaxError::Srgb(8),
            MaxError::Radiance(1e-4)
        ]
    );
    for bad in ["", "1/64,", "8bit,8bit", "1/64,0", "x"] {
        assert!(MaxError::parse_list(bad).is_err(), "{bad}");
    }
    for bad in ["0", "-1", "nan", "inf", "1/0", "eightbit", "8 bits", ""] {
        let e = apply(&mut s, &format!("max_error={bad}")).unwrap_err();
        assert!(e.to_string().starts_with("max_error:"), "{bad}: {e}");
    }
    // In a scene file: the file, line and key.
    let e = deferred_phong::scene::parse_scene(
        "[render]\nmax_error = 0\n",
        "s.toml",
        std::path::Path::new("."),
    )
    .map(|_| ())
    .unwrap_err()
    .to_string();
    assert!(e.contains("s.toml:2") && e.contains("max_error"), "{e}");
}

#[test]
fn an_srgb_bound_is_half_the_step_at_the_value() {
    // Plans measure times: no other test of this binary beside them.
    let _one = one_at_a_time();
    let srgb = |v: f64| {
        if v <= 0.003_130_8 {
            12.92 * v
        } else {
            1.055 * v.powf(1.0 / 2.4) - 0.055
        }
    };
    let linear = |c: f64| {
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    for bits in [8, 16] {
        let e = MaxError::Srgb(bits);
        let steps = 2f64.powi(bits as i32) - 1.0;
        let mut last = 0.0;
        for k in 0..4000 {
            let v = 1e-5 * 1.003f64.powi(k);
            let at = e.at(v);
            assert!(at >= last, "{bits} bit: not monotone at {v}");
            last = at;
            if v < 1.0 {
                // Half the width of the code step containing v.
                let c = (srgb(v) * steps).round().max(1.0);
                let width = linear((c + 0.5) / steps) - linear((c - 0.5) / steps);
                let r = at / (0.5 * width);
                assert!(
                    (0.9..1.1).contains(&r),
                    "{bits} bit at {v}: {at} against {}",
                    0.5 * width
                );
            }
        }
        // Above 1 every value encodes to the top code: the bound reaches down to its edge.
        assert!((e.at(3.0) - (2.0 + e.at(1.0))).abs() < 1e-12);
    }
}

fn small_builtin() -> Scene {
    let mut s = builtin_scene();
    s.render.width = 96;
    s.render.height = 54;
    s
}

/// One calibration for the tests that plan, made before any of them plans (calibrations
/// running side by side on two cores would measure each other).
fn shared_cache() -> &'static std::path::Path {
    static DIR: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("max-error-cost-model");
        let ctx = ctx();
        CostModel::for_device(&ctx, Some(&dir), false).unwrap();
        assert_clean(ctx);
        dir
    })
}

fn plan_options(cache: &std::path::Path) -> PlanOptions<'static> {
    PlanOptions {
        cache: Some(cache.to_path_buf()),
        recalibrate: false,
        progress: None,
        stage: None,
    }
}

/// Plan `s` for `e`, render the choice and measure it against the f64 reference.
fn planned_check(
    ctx: &deferred_phong::vk::Context,
    s: &Scene,
    e: MaxError,
    cache: &std::path::Path,
) -> (
    deferred_phong::tools::max_error::Choice,
    deferred_phong::check::CheckReport,
) {
    let choice = choose(ctx, s, e, &plan_options(cache)).unwrap();
    let mut planned = choice.apply(s);
    planned.render.max_error = Some(e);
    let report = check_with(ctx, &planned, &CheckOptions::default()).unwrap();
    println!(
        "{}: {} -> {}",
        e.name(),
        choice.chosen.label,
        report.summary()
    );
    (choice, report)
}

#[test]
fn a_planned_frame_keeps_its_error() {
    // Plans measure times: no other test of this binary beside them.
    let _one = one_at_a_time();
    let ctx = ctx();
    let cache = shared_cache();
    let s = small_builtin();
    for e in [
        MaxError::Srgb(8),
        MaxError::Radiance(1.0 / 64.0),
        MaxError::Radiance(1.0 / 256.0),
        MaxError::Radiance(1e-4),
    ] {
        let (choice, report) = planned_check(&ctx, &s, e, cache);
        assert!(choice.kept && choice.chosen.share <= 1.0);
        let m = report.max_error.unwrap();
        assert!(
            m.met(),
            "{}: measured {} x E",
            e.name(),
            m.measured_share_max
        );
        assert!(report.pass, "{}", report.summary());
    }
    // 1e-4 is below f32's end-to-end tolerance (atol 1e-4): only f64 lighting keeps it.
    let choice = choose(&ctx, &s, MaxError::Radiance(1e-4), &plan_options(cache)).unwrap();
    assert_eq!(
        choice.chosen.knobs.precision,
        deferred_phong::settings::Precision::F64
    );
    assert_clean(ctx);
}

/// Same command, same machine, same image: the planner's choice does not follow timing
/// noise (every time it rests on is measured until steady, and within noise the fewest
/// changes win), so three runs of `render --max-error 8bit` write one image.
#[test]
fn the_same_command_writes_the_same_image() {
    // Plans measure times: no other test of this binary beside them.
    let _one = one_at_a_time();
    let cache = shared_cache();
    let dir = temp_dir("same-command");
    let mut images = Vec::new();
    let mut chosen = Vec::new();
    for k in 0..3 {
        let out = dir.path().join(format!("run{k}.png"));
        let run = cli()
            .args([
                "render",
                "--width",
                "96",
                "--height",
                "54",
                "--max-error",
                "8bit",
            ])
            .arg("--out")
            .arg(&out)
            .arg("--json")
            .env("DEFERRED_PHONG_CACHE", cache)
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
        chosen.push(v["max_error"]["chosen"]["label"].clone());
        images.push(std::fs::read(&out).unwrap());
    }
    assert!(chosen.iter().all(|c| *c == chosen[0]), "{chosen:?}");
    assert!(images.iter().all(|i| *i == images[0]), "the images differ");
}

#[test]
fn many_lights_keep_8bit_with_culling_planned() {
    // Plans measure times: no other test of this binary beside them.
    let _one = one_at_a_time();
    let ctx = ctx();
    let cache = shared_cache();
    let mut s = deferred_phong::tools::many_lights::scene(1024, "point").unwrap();
    s.render.width = 128;
    s.render.height = 72;
    // The family's scenes cull with a cutoff of their own: here the planner chooses, first
    // everything, then the budget of the tiled culling asked for.
    s.render.explicit.clear();
    let (choice, report) = planned_check(&ctx, &s, MaxError::Srgb(8), cache);
    println!("{}", choice.to_text());
    assert!(report.max_error.unwrap().met(), "{}", report.summary());
    assert!(report.pass);
    apply(&mut s.render, "culling=tiled").unwrap();
    let (choice, report) = planned_check(&ctx, &s, MaxError::Srgb(8), cache);
    println!("{}", choice.to_text());
    let probe = choice.probe.expect("culling asked for: the probe ran");
    assert!(probe.lights_per_pixel_mean < 1024.0, "{probe:?}");
    assert!(matches!(
        choice.chosen.light_budget,
        deferred_phong::settings::LightBudget::Relative(..)
    ));
    assert!(report.culling.bound_max > 0.0, "the budget was spent");
    assert!(report.max_error.unwrap().met(), "{}", report.summary());
    assert!(report.pass);
    assert_clean(ctx);
}

#[test]
fn an_explicit_knob_wins_and_the_measurement_says_it_breaks_e() {
    // Plans measure times: no other test of this binary beside them.
    let _one = one_at_a_time();
    let ctx = ctx();
    let cache = shared_cache();
    let mut s = small_builtin();
    // f64 lighting rebuilds its normals: with it, oct8 would cost nothing.
    apply(&mut s.render, "normals=oct8").unwrap();
    apply(&mut s.render, "precision=f32").unwrap();
    let (choice, report) = planned_check(&ctx, &s, MaxError::Srgb(8), cache);
    assert!(!choice.kept, "oct8 normals spend more than 8 bits");
    assert_eq!(choice.chosen.knobs.normals, Normals::Oct8);
    assert_eq!(
        choice.explicit,
        vec!["precision=f32".to_string(), "normals=oct8".to_string()]
    );
    assert!(choice.to_text().contains("NOT kept"));
    // The planner's ledger said so, and the measurement agrees: the check fails on E alone.
    let m = report.max_error.unwrap();
    assert!(
        !m.met() && m.measured_share_max > 1.0,
        "{}",
        report.summary()
    );
    assert!(!report.pass);
    // Without the explicit knobs the planner does not choose oct8 for a G-buffer lighting.
    let choice = choose(
        &ctx,
        &small_builtin(),
        MaxError::Srgb(8),
        &plan_options(cache),
    )
    .unwrap();
    let k = choice.chosen.knobs;
    assert!(
        k.normals != Normals::Oct8 || k.precision == Precision::F64,
        "{k:?}"
    );
    assert_clean(ctx);
}

#[test]
fn an_error_no_configuration_keeps_is_refused_with_the_smallest_that_is() {
    // Plans measure times: no other test of this binary beside them.
    let _one = one_at_a_time();
    let ctx = ctx();
    let cache = shared_cache();
    let e = choose(
        &ctx,
        &small_builtin(),
        MaxError::Radiance(1e-12),
        &plan_options(cache),
    )
    .map(|_| ())
    .unwrap_err()
    .to_string();
    assert!(
        e.starts_with("max_error 1e-12: cannot be kept")
            && e.contains("the smallest error any configuration keeps here is"),
        "{e}"
    );
    assert_clean(ctx);
}

#[test]
fn the_cost_model_is_cached_per_device() {
    // Plans measure times: no other test of this binary beside them.
    let _one = one_at_a_time();
    let ctx = ctx();
    let dir = temp_dir("cost-model-cache");
    let cache = dir.path();
    let file = cache.join(deferred_phong::tools::cost_model::CACHE_FILE);
    // A cache that holds this device under another driver version (the shared calibration's
    // entry, its version changed): calibrated again, and the new entry replaces the old.
    let shared = shared_cache().join(deferred_phong::tools::cost_model::CACHE_FILE);
    let mut entries: Vec<CostModel> =
        serde_json::from_slice(&std::fs::read(shared).unwrap()).unwrap();
    assert_eq!(entries.len(), 1);
    entries[0].key.driver_version = entries[0].key.driver_version.wrapping_add(1);
    std::fs::write(&file, serde_json::to_vec(&entries).unwrap()).unwrap();
    let (m, first) = CostModel::for_device(&ctx, Some(cache), false).unwrap();
    assert!(matches!(first, Source::Calibrated(Some(_))), "{first:?}");
    let entries: Vec<CostModel> = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    assert_eq!(entries.len(), 1);
    assert_eq!(entries[0].key, m.key);
    // Then read from the cache, the same numbers (JSON keeps about 16 digits).
    let (again, second) = CostModel::for_device(&ctx, Some(cache), false).unwrap();
    assert!(matches!(second, Source::Cached(_)), "{second:?}");
    assert_eq!(m.key, again.key);
    for (a, b) in [
        (m.per_tile, again.per_tile),
        (m.raster_per_byte, again.raster_per_byte),
        (m.tile_factor[0], again.tile_factor[0]),
    ] {
        assert!((a - b).abs() <= 1e-12 * a.abs(), "{a} {b}");
    }
    // Every coefficient is a finite, non-negative time.
    for x in [
        m.raster_per_pixel,
        m.raster_per_byte,
        m.per_tile,
        m.per_tile_light,
        m.per_culled_light,
    ]
    .into_iter()
    .chain(m.per_pixel.iter().flatten().copied())
    .chain(m.per_light.iter().flatten().copied())
    {
        assert!(x.is_finite() && x >= 0.0, "{m:?}");
    }
    assert_clean(ctx);
}

/// `sweep --max-error`: each E's choice is a row that measurably keeps it, every row is
/// measured against every E as `check` measures it, the choice is held against the fastest
/// row that meets E, and an E no configuration keeps is a refusal, not the end of the sweep.
#[test]
fn sweep_marks_what_max_error_picks() {
    // Plans measure times: no other test of this binary beside them.
    let _one = one_at_a_time();
    let ctx = ctx();
    let cache = shared_cache();
    let s = small_builtin();
    let es = [
        MaxError::Radiance(1.0 / 64.0),
        MaxError::Srgb(8),
        MaxError::Radiance(1e-12),
    ];
    let options = SweepOptions {
        sets: vec!["hdr=f32,f16".into(), "normals=f32,oct8".into()],
        repeats: 2,
        sample: None,
        max_errors: es.to_vec(),
        cache: Some(cache.to_path_buf()),
        recalibrate: false,
        progress: None,
    };
    let report = sweep(&ctx, &s, &options).unwrap();
    assert_eq!(report.max_error.len(), 3);
    for p in &report.max_error[..2] {
        let i = p
            .row
            .unwrap_or_else(|| panic!("{}: {:?}", p.asked.name(), p.refused));
        let row = &report.rows[i];
        assert!(row.max_error.contains(&p.asked), "{}", row.label);
        assert!(p.kept);
        // Never violated: the planned row meets E as measured.
        assert!(
            row.meets(p.asked),
            "{}: {} x E",
            row.label,
            row.share(p.asked)
        );
        // The measured share is check's, for the same settings and E.
        let mut one = s.clone();
        for (k, v) in &row.knobs {
            if v != "-" {
                apply(&mut one.render, &format!("{k}={v}")).unwrap();
            }
        }
        one.render.max_error = Some(p.asked);
        let c = check_with(&ctx, &one, &CheckOptions::default()).unwrap();
        let m = c.max_error.unwrap();
        assert_eq!(m.measured_share_max, row.share(p.asked), "{}", row.label);
        // Held against the fastest row that meets E (there is one: the choice).
        let f = &report.rows[p.fastest_meeting.unwrap()];
        assert!(f.meets(p.asked) && f.gpu_ms.median <= row.gpu_ms.median);
        assert!(p.ratio >= 1.0 && p.tolerance >= 0.15, "{p:?}");
    }
    let refused = &report.max_error[2];
    assert!(refused.row.is_none());
    assert!(refused.refused.as_ref().unwrap().contains("cannot be kept"));
    for row in &report.rows {
        assert_eq!(row.shares.len(), 3, "{}", row.label);
    }
    // 1/64 is looser than 8bit's bound at every value below 1: what meets 8bit meets 1/64.
    for row in &report.rows {
        if row.meets(MaxError::Srgb(8)) {
            assert!(
                row.share(MaxError::Radiance(1.0 / 64.0)) <= 1.0,
                "{}",
                row.label
            );
        }
    }
    // The files: a share column per E, the picks in the JSON, the marks on the plot (and
    // drawn again from the JSON).
    let dir = temp_dir("sweep-max-error");
    report.write(dir.path(), "test").unwrap();
    let csv = std::fs::read_to_string(dir.path().join("sweep.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.ends_with("share_1/64,share_8bit,share_1e-12,error"),
        "{header}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("sweep.json")).unwrap())
            .unwrap();
    let picks = json["max_error"].as_array().unwrap();
    assert_eq!(picks.len(), 3);
    assert_eq!(picks[1]["max_error"], "8bit");
    assert!(picks[1]["on_front"].is_boolean());
    let svg = std::fs::read_to_string(dir.path().join("pareto.svg")).unwrap();
    assert!(svg.contains("max_error 8bit") && svg.contains("E = 1/64"));
    let marks = deferred_phong::tools::sweep::plot_marks_of_json(&json);
    assert_eq!(marks.len(), 2);
    assert!((marks[0].level - 1.0 / 64.0).abs() < 1e-15);
    assert!(report.to_markdown().contains("| 8bit |"));
    drop(report);
    assert_clean(ctx);
}

/// Never violated: on every kind of scene the tests render (the built-in scene, the scene
/// file with every feature, lights in a cloud over floor, sphere and torus, the many-lights
/// family's three variants), a plan that claims `E` keeps it as measured, for every `E` the
/// issue names (1e-7 only with f64, or refused with the smallest reachable). A refusal is
/// allowed (the plan telling the truth); a claim the frame breaks is not.
#[test]
fn a_plan_never_claims_an_error_its_frame_breaks() {
    // Plans measure times: no other test of this binary beside them.
    let _one = one_at_a_time();
    let ctx = ctx();
    let cache = shared_cache();
    let es = [
        MaxError::Radiance(1.0 / 64.0),
        MaxError::Radiance(1.0 / 256.0),
        MaxError::Srgb(8),
        MaxError::Radiance(1e-4),
        MaxError::Radiance(1e-7),
    ];
    let small = |mut s: Scene, w: u32, h: u32| {
        s.render.width = w;
        s.render.height = h;
        s.render.explicit.clear();
        s
    };
    let mut scenes: Vec<(String, Scene)> = vec![
        ("built-in".into(), small_builtin()),
        (
            "all_features.toml".into(),
            small(
                deferred_phong::scene::load_scene(&scenes_dir().join("all_features.toml")).unwrap(),
                64,
                48,
            ),
        ),
        (
            "light cloud".into(),
            floor_sphere_torus(
                "[[light_cloud]]\ncount = 12\nseed = 3\ntype = \"point\"\nbounds_min = [-3, 0.2, -3]\n\
                 bounds_max = [3, 1.0, 2]\nambient = [0, 0]\ndiffuse = [0.05, 0.15]\nspecular = [0.05, 0.2]\n\
                 attenuation = [2, 0, 1]\n",
            ),
        ),
    ];
    for variant in ["point", "spot", "range"] {
        let s = deferred_phong::tools::many_lights::scene(256, variant).unwrap();
        scenes.push((format!("many lights, 256 {variant}"), small(s, 64, 36)));
    }
    let mut claims = 0;
    for (name, s) in &scenes {
        let audits = audit(&ctx, s, &es, &plan_options(cache)).unwrap();
        for a in &audits {
            println!(
                "{name}, {}: {:?} {:?} planned {:.3} measured {:.3}",
                a.max_error, a.chosen, a.refused, a.planned_share, a.measured_share
            );
            assert!(!a.violated(), "{name}, {}: {a:?}", a.max_error);
            if a.kept {
                claims += 1;
                assert!(a.check_passed, "{name}, {}: {a:?}", a.max_error);
            }
        }
        // The loose ones are kept everywhere: a refusal there would make this test vacuous.
        assert!(audits[0].kept && audits[2].kept, "{name}: {audits:?}");
    }
    assert!(claims >= 3 * scenes.len(), "{claims} claims");
    assert_clean(ctx);
}

#[test]
fn the_command_line_refuses_before_writing() {
    // Plans measure times: no other test of this binary beside them.
    let _one = one_at_a_time();
    let dir = temp_dir("max-error-cli");
    let out = dir.path().join("a.png");
    for (e, says) in [
        ("0", "must be a finite number > 0"),
        ("8bits", "is not a number"),
        ("1e-12", "cannot be kept on this device"),
    ] {
        let run = cli()
            .args([
                "render",
                "--width",
                "32",
                "--height",
                "18",
                "--max-error",
                e,
            ])
            .arg("--out")
            .arg(&out)
            .env("DEFERRED_PHONG_CACHE", shared_cache())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{e}");
        assert!(
            err.contains(says) && err.trim().lines().count() == 1,
            "{e}: {err}"
        );
        assert!(!out.exists(), "{e}: nothing is written");
    }
}
