//! Frame-sequence benchmark: `cargo bench --bench frames`.
//!
//! Renders the built-in scene's animation (camera orbit, moving point and spot lights) through
//! one `Renderer` and prints the same JSON object as `deferred-phong bench --frames N --json`:
//! first and steady frame times, steady GPU and host time, and compiles, allocations and
//! device memory after the first frame. `DP_BENCH_FRAMES` (default 200) and
//! `DP_BENCH_SIZE=WxH` (default 960x540) change the run.

use deferred_phong::scene::builtin_scene;
use deferred_phong::tools::sequence::render_sequence;
use deferred_phong::vk::{Context, ContextOptions};

fn main() {
    let frames = std::env::var("DP_BENCH_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    let mut scene = builtin_scene();
    if let Some((w, h)) = std::env::var("DP_BENCH_SIZE")
        .ok()
        .and_then(|s| s.split_once('x').map(|(w, h)| (w.parse(), h.parse())))
        .and_then(|(w, h)| Some((w.ok()?, h.ok()?)))
    {
        scene.render.width = w;
        scene.render.height = h;
    }
    let result = Context::new(&ContextOptions::default())
        .and_then(|ctx| render_sequence(&ctx, &scene, frames, |_, _| Ok(())));
    match result {
        Ok(report) => println!("{}", serde_json::to_string(&report).unwrap_or_default()),
        Err(e) => {
            eprintln!("frames bench: {e}");
            std::process::exit(1);
        }
    }
}
