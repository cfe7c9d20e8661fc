//! A minimal reproducer of the driver fault behind the viewer's heap corruption (issue 29,
//! item 1), kept beside the suite and **ignored**: on an affected driver it corrupts the
//! process's heap by design, so it is run by hand, not by `cargo test`:
//!
//! ```sh
//! cargo test --test lavapipe_stale_descriptor -- --ignored --exact an_unused_descriptor_of_a_destroyed_image_is_left_alone
//! cargo test --test lavapipe_stale_descriptor -- --ignored --exact an_unused_descriptor_rewritten_to_a_stand_in
//! ```
//!
//! On Debian 12's lavapipe (Mesa 22.3.6) the first aborts (`corrupted double-linked list`,
//! `malloc(): unaligned tcache chunk detected`, or SIGSEGV) in most runs (6 of 8 measured);
//! the control, identical but for binding 1 rewritten to a live stand-in, never does
//! (docs/PLATFORM.md, "Stale descriptors").
//!
//! What it does, and what the spec allows: a compute pipeline whose shader uses binding 0 of
//! its set; binding 1 (also a storage image) is never used by the shader. Binding 1 is
//! written once, then its image and view are destroyed, and the set is bound and dispatched
//! again and again while other images are made and destroyed. Vulkan allows this: a
//! descriptor must be valid only where the bound pipeline statically uses it
//! (VUID-vkCmdDispatch-None-08114). lavapipe's `handle_set_stage` (lvp_execute.c) walks every
//! binding of every bound set at execution time, reads the destroyed view's image and its
//! `pipe_resource`, and llvmpipe takes a reference on that resource when it binds it: a
//! write into freed memory (the reference count is the resource's first field, where a freed
//! chunk keeps its allocator links). The renderer's lighting pass did exactly this with its
//! culled-variant bindings after a frame turned culling off (the targets replaced, their
//! cluster and bound images destroyed). The workaround, in the renderer: every binding is
//! written every frame, the unused ones with stand-ins (`PassLayout::write` refuses a
//! descriptor list that leaves one out).

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use ash::vk;
use common::{compute_pipeline, record_dispatch};
use deferred_phong::vk::commands::FrameCommands;
use deferred_phong::vk::descriptors::Binding;
use deferred_phong::vk::descriptors::{Descriptor, PassLayout};
use deferred_phong::vk::{Context, ContextOptions, Image};

const SHADER: &str = r#"#version 450
layout(local_size_x = 1) in;
layout(binding = 0, rgba32f) uniform writeonly image2D used;
layout(binding = 1, rgba32f) uniform writeonly image2D unused;
void main() { imageStore(used, ivec2(0), vec4(1.0)); }
"#;

fn image(ctx: &Context, name: &str) -> Image {
    let extent = vk::Extent2D {
        width: 4,
        height: 4,
    };
    Image::new(
        ctx,
        name,
        vk::Format::R32G32B32A32_SFLOAT,
        extent,
        vk::ImageUsageFlags::STORAGE,
    )
    .unwrap()
}

#[test]
#[ignore = "corrupts the heap on an affected driver (lavapipe, Mesa 22.3): run by hand"]
fn an_unused_descriptor_of_a_destroyed_image_is_left_alone() {
    dispatch_with_binding_1(true);
}

/// The control: the same, with binding 1 rewritten to a live stand-in once its image is
/// gone (the renderer's workaround). Never aborts.
#[test]
#[ignore = "the control of the reproducer above: run by hand beside it"]
fn an_unused_descriptor_rewritten_to_a_stand_in() {
    dispatch_with_binding_1(false);
}

fn dispatch_with_binding_1(stale_left: bool) {
    let ctx = Context::new(&ContextOptions::default()).unwrap();
    let bindings = [Binding::image(0, "used"), Binding::image(1, "unused")];
    let compute = vk::ShaderStageFlags::COMPUTE;
    let mut layout =
        PassLayout::new(&ctx, "repro", &bindings, compute, (compute, 0)).expect("layout");
    let pipeline = compute_pipeline(&ctx, &layout, "repro.comp", SHADER);
    let mut used = image(&ctx, "used");
    let mut stale = image(&ctx, "stale");
    layout
        .write(
            &ctx,
            &[
                ("used", Descriptor::StorageImage(used.view)),
                ("unused", Descriptor::StorageImage(stale.view)),
            ],
        )
        .unwrap();
    // The descriptor at binding 1 now names a destroyed view: legal while no pipeline that
    // uses binding 1 is bound.
    stale.destroy(&ctx);
    let mut stand_in = image(&ctx, "stand-in");
    if !stale_left {
        layout
            .write(
                &ctx,
                &[
                    ("used", Descriptor::StorageImage(used.view)),
                    ("unused", Descriptor::StorageImage(stand_in.view)),
                ],
            )
            .unwrap();
    }
    let mut commands = FrameCommands::new(&ctx, "repro").unwrap();
    let mut kept: Vec<Vec<u8>> = Vec::new();
    for round in 0..2000usize {
        let cmd = commands.begin(&ctx).unwrap();
        // (binding 0 is a live image; its layout is never transitioned: the shader's write
        // is discarded content)
        record_dispatch(&ctx, cmd, pipeline, &layout);
        commands.submit(&ctx, &[], &[]).unwrap();
        // While the driver's queue thread runs the dispatch (and takes, then drops, its
        // reference on the destroyed image), this thread allocates and frees as a frame's
        // host work does.
        for k in 0..64usize {
            let size = 16 + (round * 64 + k) * 40 % 4096;
            kept.push(vec![k as u8; size]);
            if kept.len() > 48 {
                kept.swap_remove((round + k) % 48);
            }
        }
        commands.wait(&ctx).unwrap();
    }
    commands.destroy(&ctx);
    // SAFETY: the last submission completed (`submit_and_wait`).
    unsafe { ctx.device().destroy_pipeline(pipeline, None) };
    layout.destroy(&ctx);
    used.destroy(&ctx);
    stand_in.destroy(&ctx);
    let _ = ctx.finish();
}
