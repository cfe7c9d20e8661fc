//! Lighting-pass benchmark: `cargo bench --bench lighting`.
//!
//! Light-fragment evaluations per second of the deferred lighting pass (timestamp queries,
//! raster pass excluded) for 1, 16, 256 and 4096 point lights at 1280x720 (fewer pixels where a
//! pass would exceed 250 M evaluations), against a plain f32 CPU loop of the same formula on
//! all cores, measured in the same run. `DP_BENCH_LIGHTS=1,64` picks other counts;
//! `DP_BENCH_REPEATS` sets the timed repeats (fastest reported, after one warm-up).

use deferred_phong::tools::bench::{case_size, run_case};
use deferred_phong::vk::{Context, ContextOptions};

fn main() {
    let lights: Vec<u32> = std::env::var("DP_BENCH_LIGHTS")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![1, 16, 256, 4096]);
    let repeats = std::env::var("DP_BENCH_REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let ctx = match Context::new(&ContextOptions::default()) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("lighting bench: {e}");
            std::process::exit(1);
        }
    };
    println!(
        "lighting pass on {} vs CPU loop ({} threads), fastest of {repeats}",
        ctx.device_name(),
        rayon::current_num_threads()
    );
    println!("| lights | L_a, L_s | image | batches | GPU ms | CPU ms | GPU evals/s | CPU evals/s | GPU/CPU | max rel diff |");
    println!("|---:|---|---|---:|---:|---:|---:|---:|---:|---:|");
    // Shared intensities (the plan folds them) and each light's own (it cannot).
    for (n, varied) in lights.into_iter().flat_map(|n| [(n, false), (n, true)]) {
        let (w, h) = case_size(n, 250_000_000);
        match run_case(&ctx, n, w, h, repeats, varied) {
            Ok(c) => println!(
                "| {} | {} | {}x{} | {} | {:.2} | {:.2} | {:.1} M | {:.1} M | {:.2} | {:.1e} |",
                c.lights,
                if varied { "per light" } else { "shared" },
                c.width,
                c.height,
                c.light_batches,
                c.gpu_ms,
                c.cpu_ms,
                c.gpu_evals_per_s / 1e6,
                c.cpu_evals_per_s / 1e6,
                c.gpu_over_cpu,
                c.max_rel_diff
            ),
            Err(e) => {
                eprintln!("lighting bench, {n} lights: {e}");
                std::process::exit(1);
            }
        }
    }
}
