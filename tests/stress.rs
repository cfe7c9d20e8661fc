//! The stress catalogue: every stiff and extreme case behaves as it says, on lavapipe with the
//! validation layer on; and the harness can tell when a case does not.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{assert_clean, cli, ctx, one_at_a_time};
use deferred_phong::tools::stress::{catalogue, run};

#[test]
fn every_stress_case_behaves() {
    let _one = one_at_a_time();
    let ctx = ctx();
    let cases = catalogue();
    assert!(cases.len() >= 40, "only {} cases", cases.len());
    let classes: std::collections::BTreeSet<_> = cases.iter().map(|c| c.class).collect();
    assert!(classes.len() >= 8, "{classes:?}");
    let outcomes = run(&ctx, &cases, |_| {}).unwrap();
    let bad: Vec<_> = outcomes.iter().filter(|o| !o.ok).collect();
    assert!(bad.is_empty(), "misbehaving cases: {bad:#?}");
    assert_clean(ctx);
}

/// `stress --max-error`: over the whole catalogue, a plan that claims `E` keeps it as
/// measured (a refusal is allowed: the smallest reachable error is above `E` where values
/// are beyond what f32 resolves). Through the command line, which exits 1 on a broken claim.
#[test]
fn no_plan_breaks_its_claim_on_the_catalogue() {
    let _one = one_at_a_time();
    let cache = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("stress-cost-model");
    let run = cli()
        .args(["stress", "--json", "--max-error", "1/256,8bit,1e-7"])
        .env("DEFERRED_PHONG_CACHE", &cache)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{stderr}");
    let rows: Vec<serde_json::Value> = String::from_utf8_lossy(&run.stdout)
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let rendered = catalogue()
        .iter()
        .filter(|c| matches!(c.expect, deferred_phong::tools::stress::Expect::Renders(_)))
        .count();
    assert_eq!(rows.len(), 3 * rendered);
    let kept = rows.iter().filter(|r| r["kept"] == true).count();
    // Most cases keep 8 bits: the audit is not vacuous.
    assert!(kept > rendered, "{kept} kept of {} plans", rows.len());
    for r in &rows {
        if r["kept"] == true {
            let m = r["measured_share"].as_f64().unwrap();
            assert!(m <= 1.0, "{r}");
        }
    }
}

#[test]
fn the_stress_command_prints_every_case_and_exits_0() {
    let _one = one_at_a_time();
    let run = cli()
        .args(["stress", "--json", "--validate"])
        .output()
        .unwrap();
    assert_eq!(
        run.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let rows: Vec<serde_json::Value> = String::from_utf8_lossy(&run.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), catalogue().len());
    assert!(rows.iter().all(|r| r["ok"] == serde_json::json!(true)));
}

#[test]
fn a_case_that_misbehaves_is_reported() {
    let _one = one_at_a_time();
    use deferred_phong::tools::stress::{Case, Expect, Property};
    let scene = |body: &str| {
        format!(
            "[render]\nwidth = 32\nheight = 24\n[[light]]\ntype = \"point\"\nposition = [1, 2, 3]\n{body}\n[[object]]\nprimitive = \"sphere\"\n"
        )
    };
    let cases = vec![
        // Valid, but expected to be refused.
        Case::from_toml(
            "valid",
            "t",
            scene(""),
            Expect::Refused {
                field: "light[0]",
                reason: "",
            },
        ),
        // Refused, but expected to render.
        Case::from_toml(
            "invalid",
            "t",
            scene("[[material]]\nname = \"m\"\nkd = -1\n"),
            Expect::Renders(Property::CheckPasses),
        ),
        // Renders, but its stated property is false: the sphere is lit.
        Case::from_toml(
            "lit",
            "t",
            scene(""),
            Expect::Renders(Property::AtMostLit {
                pixels: 0,
                above: 0.05,
            }),
        ),
    ];
    let ctx = ctx();
    let outcomes = deferred_phong::tools::stress::run(&ctx, &cases, |_| {}).unwrap();
    assert!(outcomes.iter().all(|o| !o.ok), "{outcomes:#?}");
    assert_clean(ctx);
}
