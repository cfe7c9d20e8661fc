//! What a device cannot render: the limits a frame is held to before anything is recorded
//! (image size, precision features, batch alignment, lavapipe's loop limit for vertex
//! lighting, buffer ranges), shared by the renderer and `plan`.

use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::vk::Context;

use super::LightBatches;

/// The most lights with flat or Gouraud objects (see [`check`]).
pub const MAX_VERTEX_LIGHTS: usize = 65_535;

/// Refuse a frame this device cannot render, in the line the user sees: the renderer calls
/// this before recording anything, and `plan` before printing a plan, so a plan is never
/// printed for a frame `render` refuses.
pub fn check(ctx: &Context, frame: &Frame, batches: &LightBatches) -> Result<()> {
    let limits = &ctx.properties.limits;
    if let Some(e) = frame.unplanned_max_error {
        return Err(Error::Invalid(format!(
            "the scene asks max_error = {}, and only the planner chooses knobs that keep it: \
             run `deferred-phong plan SCENE` and set the knobs it chooses in [render] (or, with \
             the `lab` feature, apply `tools::max_error::choose`), or remove max_error",
            e.name()
        )));
    }
    if frame.width == 0 || frame.height == 0 {
        return Err(Error::Limit("the image has no pixels".into()));
    }
    use crate::settings::Precision;
    let needs = match frame.knobs.precision {
        Precision::F64 if !ctx.float64 => Some(("f64", "shaderFloat64")),
        Precision::F16 if !ctx.float16 => Some(("f16", "shaderFloat16")),
        _ => None,
    };
    if let Some((value, feature)) = needs {
        return Err(Error::Limit(format!(
            "precision = \"{value}\" needs {feature}, which device {} does not offer (or, for \
             a host's device, its ExternalDevice does not declare enabled)",
            ctx.device_name
        )));
    }
    if frame.width > limits.max_image_dimension2_d || frame.height > limits.max_image_dimension2_d {
        return Err(Error::Limit(format!(
            "{}x{} exceeds this device's maxImageDimension2D {}",
            frame.width, frame.height, limits.max_image_dimension2_d
        )));
    }
    if batches.stride != batches.per_batch as u64 * batches.record.bytes() {
        return Err(Error::Limit(
            "minUniformBufferOffsetAlignment does not divide the light batch size".into(),
        ));
    }
    // llvmpipe ends any shader loop after 65,535 iterations (measured: lights past that were
    // skipped), and the vertex stage loops over every light for flat and Gouraud objects.
    let vertex_lit = frame
        .objects
        .iter()
        .any(|o| o.shading != crate::scene::ShadingModel::Phong);
    if frame.lights.len() > MAX_VERTEX_LIGHTS && vertex_lit {
        return Err(Error::Limit(format!(
            "{} lights: at most {MAX_VERTEX_LIGHTS} with flat or Gouraud objects (the vertex \
             stage loops over every light, and lavapipe ends loops after {MAX_VERTEX_LIGHTS} \
             iterations); Phong objects take up to 2^20",
            frame.lights.len()
        )));
    }
    // The culling pass binds the light hierarchy as one storage buffer.
    if crate::plan::culling::light_tree(frame) {
        let bytes = crate::gpu::tree::node_count(frame.lights.len())
            * std::mem::size_of::<crate::gpu::layout::GpuNode>() as u64;
        if bytes > limits.max_storage_buffer_range as u64 {
            return Err(Error::Limit(format!(
                "light_tree: {} lights make a {bytes}-byte hierarchy, beyond this device's \
                 maxStorageBufferRange {}",
                frame.lights.len(),
                limits.max_storage_buffer_range
            )));
        }
    }
    // The per-pixel cut keeps each pixel's walk between dispatches in one storage buffer.
    if let Some(c) = crate::plan::culling::cull_plan(frame).filter(|c| c.pixel_cut) {
        let pixels = c.tiles() as u64 * c.tile_px.1 as u64 * c.tile_px.1 as u64;
        let bytes = pixels * std::mem::size_of::<crate::gpu::layout::GpuPixelWalk>() as u64;
        if bytes > limits.max_storage_buffer_range as u64 {
            return Err(Error::Limit(format!(
                "pixel_cut: a {}x{} image keeps {bytes} bytes of walks, beyond this device's \
                 maxStorageBufferRange {}; render it smaller, or without pixel_cut",
                frame.width, frame.height, limits.max_storage_buffer_range
            )));
        }
    }
    // The vertex stage binds the whole light list as one storage buffer.
    if batches.buffer_bytes() > limits.max_storage_buffer_range as u64 {
        return Err(Error::Limit(format!(
            "{} lights ({} bytes) exceed this device's maxStorageBufferRange {}",
            frame.lights.len(),
            batches.buffer_bytes(),
            limits.max_storage_buffer_range
        )));
    }
    Ok(())
}
