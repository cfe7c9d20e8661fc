//! The device context: the leak checks other tests rely on can see a leak, and a host
//! renderer can lend its own device.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use ash::vk;
use deferred_phong::vk::{Buffer, Context, ContextOptions};
use gpu_allocator::MemoryLocation;

#[test]
fn a_leaked_buffer_is_reported_by_allocator_and_layer() {
    let ctx = Context::new(&ContextOptions {
        validate: true,
        device: None,
        ..Default::default()
    })
    .unwrap();
    let leaked = Buffer::new(
        &ctx,
        "deliberately leaked",
        256,
        vk::BufferUsageFlags::STORAGE_BUFFER,
        MemoryLocation::CpuToGpu,
    )
    .unwrap();
    // Forget the owner instead of destroying: the buffer and its memory stay alive.
    std::mem::forget(leaked);
    assert_eq!(
        ctx.live_allocations(),
        vec!["deliberately leaked".to_string()]
    );
    let msgs = ctx.finish();
    assert!(
        msgs.iter()
            .any(|m| m.contains("VkBuffer") || m.contains("deliberately leaked")),
        "the layer did not report the leaked buffer: {msgs:?}"
    );
}

#[test]
fn destroyed_resources_leave_nothing() {
    let ctx = Context::new(&ContextOptions {
        validate: true,
        device: None,
        ..Default::default()
    })
    .unwrap();
    let mut buffers: Vec<Buffer> = (0..3)
        .map(|k| {
            let mut b = Buffer::new(
                &ctx,
                &format!("buffer {k}"),
                1024,
                vk::BufferUsageFlags::UNIFORM_BUFFER,
                MemoryLocation::CpuToGpu,
            )
            .unwrap();
            b.write(&[7u8; 64]).unwrap();
            b
        })
        .collect();
    assert_eq!(ctx.live_allocations().len(), 3);
    assert!(ctx.device_bytes() >= 3 * 1024);
    for b in buffers.iter_mut().rev() {
        b.destroy(&ctx);
        b.destroy(&ctx); // idempotent
    }
    assert_eq!(ctx.device_bytes(), 0);
    assert!(ctx.live_allocations().is_empty());
    assert!(ctx.finish().is_empty());
}

#[test]
fn a_host_renderers_device_is_used_and_left_alive() {
    let host = Context::new(&ContextOptions {
        validate: true,
        device: None,
        ..Default::default()
    })
    .unwrap();
    let mut s = deferred_phong::scene::builtin_scene();
    s.render.width = 32;
    s.render.height = 18;
    let options = deferred_phong::renderer::RenderOptions::default();
    let borrowed = Context::from_external(&host.external()).unwrap();
    let a = deferred_phong::renderer::render(&borrowed, &s, &options).unwrap();
    assert!(borrowed.live_allocations().is_empty());
    drop(borrowed); // frees only its allocator
                    // The host's device still works, and renders the same image.
    let b = deferred_phong::renderer::render(&host, &s, &options).unwrap();
    assert_eq!(a.hdr, b.hdr);
    assert!(host.finish().is_empty());
}

#[test]
fn a_hand_built_invalid_scene_is_an_error_not_a_crash() {
    let ctx = Context::new(&ContextOptions::default()).unwrap();
    let mut s = deferred_phong::scene::builtin_scene();
    s.objects[0].material = 99;
    let e = deferred_phong::renderer::render(&ctx, &s, &Default::default()).unwrap_err();
    assert!(e.to_string().contains("object[0]"), "{e}");
    s.objects[0].material = 0;
    s.materials[0].shininess = f64::NAN;
    let e = deferred_phong::check::check(&ctx, &s).unwrap_err();
    assert!(e.to_string().contains("shininess"), "{e}");
}

/// A pass's descriptor set is written whole every time: a list that leaves a binding out, a
/// null handle or a descriptor of the wrong kind is refused, so no binding can keep naming an
/// object destroyed since (lavapipe takes a reference on every binding of a bound set, the
/// unused ones too: docs/PLATFORM.md, "Stale descriptors").
#[test]
fn a_descriptor_list_that_leaves_a_binding_out_is_refused() {
    use deferred_phong::vk::descriptors::{Binding, Descriptor, PassLayout};
    let ctx = Context::new(&ContextOptions {
        validate: true,
        device: None,
        ..Default::default()
    })
    .unwrap();
    let compute = vk::ShaderStageFlags::COMPUTE;
    let mut layout = PassLayout::new(
        &ctx,
        "test",
        &[Binding::storage(0, "b"), Binding::image(1, "i")],
        compute,
        (compute, 0),
    )
    .unwrap();
    let mut b = Buffer::new(
        &ctx,
        "test buffer",
        64,
        vk::BufferUsageFlags::STORAGE_BUFFER,
        MemoryLocation::GpuOnly,
    )
    .unwrap();
    let whole = Descriptor::Buffer(b.handle, vk::WHOLE_SIZE);
    let e = layout.write(&ctx, &[("b", whole)]).unwrap_err().to_string();
    assert!(
        e.contains("1 descriptors for the 2 bindings of test"),
        "{e}"
    );
    let null = Descriptor::StorageImage(vk::ImageView::null());
    assert!(layout.write(&ctx, &[("b", whole), ("i", null)]).is_err());
    assert!(
        layout.write(&ctx, &[("b", whole), ("i", whole)]).is_err(),
        "a buffer at an image binding"
    );
    let e = layout
        .write(&ctx, &[("i", whole), ("b", whole)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("a descriptor for i at binding 0 (b)"), "{e}");
    layout.destroy(&ctx);
    b.destroy(&ctx);
    assert!(ctx.finish().is_empty());
}
