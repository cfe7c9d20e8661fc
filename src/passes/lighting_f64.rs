//! The lighting pass's f64 variants (glsl/lighting_f64.comp, and lighting_culled.comp in
//! f64): the scene in f64 at bindings 25-29 (surface64.glsl), and their uses.

use ash::vk;

use super::{FrameIo, SceneBuffers};
use crate::settings::Precision;
use crate::vk::descriptors::Descriptor;
use crate::vk::{Access, Buffer, Use};

/// The f64 scene streams bound at 25-29, in binding order.
fn buffers(s: &SceneBuffers) -> [vk::Buffer; 5] {
    [
        s.objects64.handle(),
        s.vertices64.handle(),
        s.indices.handle(),
        s.lights64.handle(),
        s.materials64.handle(),
    ]
}

/// Bindings 25-29: the f64 scene, or the stand-in in a frame of another precision.
pub(super) fn descriptors(io: &FrameIo<'_>, stand_in: &Buffer) -> Vec<Descriptor> {
    let f64_mode = io.frame.knobs.precision == Precision::F64;
    buffers(io.scene)
        .into_iter()
        .map(|b| Descriptor::Buffer(if f64_mode { b } else { stand_in.handle }, vk::WHOLE_SIZE))
        .collect()
}

/// The f64 scene's reads, in an f64 frame.
pub(super) fn uses(io: &FrameIo<'_>) -> Vec<Use> {
    match io.frame.knobs.precision {
        Precision::F64 => buffers(io.scene)
            .into_iter()
            .map(|b| Use::buffer(b, Access::ComputeShaderRead))
            .collect(),
        _ => Vec::new(),
    }
}
