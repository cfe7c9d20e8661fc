//! The driver fact behind `plan::defines::CPU_LOOP_LIMIT` and the culling pass's loop account
//! (docs/many-lights.md, "The driver's loop limit"): llvmpipe gives a shader one loop limiter,
//! set to 65,535 at its entry and decremented at every back edge of every loop, never reset
//! (Mesa's gallivm, `lp_exec_mask_function_init` and `lp_exec_endloop`). Two loops of 40,000
//! iterations one after the other: the second stops after 25,534 on lavapipe (65,534 passes in
//! all), silently. The
//! culling pass once wrote lists it never filled that way (a million lights through the light
//! tree). This test pins the fact: if a driver runs both loops whole, `LOOP_LIMIT` is not
//! needed there, and if the count is other than 65,534 the constant is wrong.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use ash::vk;
use common::{compute_pipeline, record_dispatch};
use deferred_phong::vk::commands::FrameCommands;
use deferred_phong::vk::descriptors::Binding;
use deferred_phong::vk::descriptors::{Descriptor, PassLayout};
use deferred_phong::vk::resources::Buffer;
use deferred_phong::vk::{Context, ContextOptions};
use gpu_allocator::MemoryLocation;

/// Two loops whose trip counts come from the buffer (so nothing is unrolled or folded):
/// words 0 and 1 in, the iterations each loop ran out in words 2 and 3.
const SHADER: &str = r#"#version 450
layout(local_size_x = 1) in;
layout(set = 0, binding = 0, std430) buffer Io { uint n_first; uint n_second; uint ran_first; uint ran_second; };
void main() {
    uint a = 0u;
    for (uint i = 0u; i < n_first; ++i) a += 1u;
    uint b = 0u;
    for (uint i = 0u; i < n_second; ++i) b += 1u;
    ran_first = a;
    ran_second = b;
}
"#;

fn run(first: u32, second: u32) -> (u32, u32, String) {
    let ctx = Context::new(&ContextOptions::default()).unwrap();
    let bindings = [Binding::storage(0, "Io")];
    let compute = vk::ShaderStageFlags::COMPUTE;
    let mut layout =
        PassLayout::new(&ctx, "loop limit", &bindings, compute, (compute, 0)).expect("layout");
    let pipeline = compute_pipeline(&ctx, &layout, "loop_limit.comp", SHADER);
    let mut io = Buffer::new(
        &ctx,
        "loop limit io",
        16,
        vk::BufferUsageFlags::STORAGE_BUFFER,
        MemoryLocation::GpuToCpu,
    )
    .unwrap();
    io.write(bytemuck::cast_slice(&[first, second, 0u32, 0u32]))
        .unwrap();
    layout
        .write(
            &ctx,
            &[("Io", Descriptor::Buffer(io.handle, vk::WHOLE_SIZE))],
        )
        .unwrap();
    let mut commands = FrameCommands::new(&ctx, "loop limit").unwrap();
    let cmd = commands.begin(&ctx).unwrap();
    record_dispatch(&ctx, cmd, pipeline, &layout);
    commands.submit(&ctx, &[], &[]).unwrap();
    commands.wait(&ctx).unwrap();
    let words: Vec<u32> = bytemuck::cast_slice(io.mapped().unwrap()).to_vec();
    let name = ctx.device_name().to_string();
    commands.destroy(&ctx);
    // SAFETY: the submission completed (`wait`).
    unsafe { ctx.device().destroy_pipeline(pipeline, None) };
    layout.destroy(&ctx);
    io.destroy(&ctx);
    let _ = ctx.finish();
    (words[2], words[3], name)
}

#[test]
fn llvmpipe_stops_every_loop_after_65534_passes_in_all() {
    let (a, b, name) = run(40_000, 40_000);
    println!("{name}: first loop ran {a}, second {b}");
    assert_eq!(a, 40_000, "{name}");
    if name.contains("llvmpipe") {
        // The limiter starts at 65,535 and every pass through a loop's end takes one, the
        // pass that leaves the loop included: the first loop takes 40,001, and the second
        // stops where the count reaches 0, after 25,534 iterations.
        let limit = deferred_phong::plan::defines::CPU_LOOP_LIMIT;
        assert_eq!(
            a + b,
            limit,
            "{name}: the loop limiter is no longer {limit} per shader (first {a}, second {b})"
        );
    } else {
        assert_eq!(b, 40_000, "{name}");
    }
}
