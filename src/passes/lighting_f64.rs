//! The lighting pass's f64 variants (glsl/lighting_f64.comp, and lighting_culled.comp in
//! f64): the scene in f64 at bindings 25-29 (surface64.glsl), and their uses.

use ash::vk;

use super::{FrameIo, SceneBuffers};
use crate::settings::Precision;
use crate::vk::descriptors::Descriptor;
use crate::vk::{Access, Buffer, Use};

/// The f64 scene streams bound at 25-29, in binding order, with their blocks' names.
fn buffers(s: &SceneBuffers) -> [(&'static str, vk::Buffer); 5] {
    [
        ("Objects64", s.objects64.handle()),
        ("Vertices64", s.vertices64.handle()),
        ("Indices", s.indices.handle()),
        ("Lights64", s.lights64.handle()),
        ("Materials64", s.materials64.handle()),
    ]
}

/// Bindings 25-29: the f64 scene, or the stand-in in a frame of another precision.
pub(super) fn descriptors(io: &FrameIo<'_>, stand_in: &Buffer) -> Vec<(&'static str, Descriptor)> {
    let f64_mode = io.frame.knobs.precision == Precision::F64;
    buffers(io.scene)
        .into_iter()
        .map(|(name, b)| {
            let b = if f64_mode { b } else { stand_in.handle };
            (name, Descriptor::Buffer(b, vk::WHOLE_SIZE))
        })
        .collect()
}

/// The f64 scene's reads, in an f64 frame.
pub(super) fn uses(io: &FrameIo<'_>) -> Vec<Use> {
    match io.frame.knobs.precision {
        Precision::F64 => buffers(io.scene)
            .into_iter()
            .map(|(_, b)| Use::buffer(b, Access::ComputeShaderRead))
            .collect(),
        _ => Vec::new(),
    }
}
