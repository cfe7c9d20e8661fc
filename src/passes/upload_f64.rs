//! The streams only `precision = "f64"` reads (lighting_f64.rs, surface64.glsl): objects,
//! vertices, lights and materials in f64, for the lighting pass to rebuild and light each
//! surface as the reference does. Staged beside the core's streams (upload.rs), empty in
//! frames of other precisions.

use ash::vk;

use super::staged::Staged;
use crate::error::Result;
use crate::frame::Frame;
use crate::gpu::layout::{GpuLight64, GpuMaterial64, GpuObject64, GpuVertex64};
use crate::vk::Context;

/// The f64 scene's streams (the index buffer is the core's, shared).
pub struct F64Streams {
    pub objects64: Staged,
    pub vertices64: Staged,
    pub lights64: Staged,
    pub materials64: Staged,
}

impl Default for F64Streams {
    fn default() -> Self {
        let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
        F64Streams {
            objects64: Staged::new("objects f64", storage),
            vertices64: Staged::new("vertices f64", storage),
            lights64: Staged::new("lights f64", storage),
            materials64: Staged::new("materials f64", storage),
        }
    }
}

impl F64Streams {
    pub(super) fn all(&self) -> [&Staged; 4] {
        [
            &self.objects64,
            &self.vertices64,
            &self.lights64,
            &self.materials64,
        ]
    }

    pub(super) fn all_mut(&mut self) -> [&mut Staged; 4] {
        [
            &mut self.objects64,
            &mut self.vertices64,
            &mut self.lights64,
            &mut self.materials64,
        ]
    }

    /// Nothing to copy yet this frame (a frame of another precision copies none).
    pub(super) fn clear_pending(&mut self) {
        for s in self.all_mut() {
            s.pending = 0;
        }
    }

    /// Stage the objects (each with where its triangles start in the shared index and vertex
    /// buffers), the lights in the light buffer's `order`, and the materials.
    pub(super) fn update(&mut self, ctx: &Context, frame: &Frame, order: &[usize]) -> Result<()> {
        let (mut first_index, mut first_vertex) = (0u32, 0u32);
        let objects64: Vec<GpuObject64> = frame
            .objects
            .iter()
            .map(|o| {
                let at = [first_index, first_vertex, 0, 0];
                first_index += 3 * o.triangles.len() as u32;
                first_vertex += o.vertices.len() as u32;
                GpuObject64::new(&o.model_view, &frame.projection, &o.normal_matrix, at)
            })
            .collect();
        let lights64: Vec<GpuLight64> = order
            .iter()
            .map(|&i| GpuLight64::from_view(&frame.lights[i]))
            .collect();
        let materials64: Vec<GpuMaterial64> =
            frame.materials.iter().map(GpuMaterial64::from).collect();
        self.objects64
            .update(ctx, bytemuck::cast_slice(&objects64))?;
        self.lights64.update(ctx, bytemuck::cast_slice(&lights64))?;
        self.materials64
            .update(ctx, bytemuck::cast_slice(&materials64))
    }

    /// Stage the vertices in f64 (called where the geometry changed), or, in a frame of
    /// another precision, forget them: a later f64 frame with this geometry must rebuild them.
    pub(super) fn update_vertices(&mut self, ctx: &Context, frame: &Frame) -> Result<()> {
        if frame.knobs.precision != crate::settings::Precision::F64 {
            self.vertices64.last.clear();
            return Ok(());
        }
        let d = |v: glam::DVec3| [v.x, v.y, v.z, 0.0];
        let vertices64: Vec<GpuVertex64> = frame
            .objects
            .iter()
            .flat_map(|o| o.vertices.iter())
            .map(|v| GpuVertex64 {
                position: d(v.position),
                normal: d(v.normal),
                shade_point: d(v.shade_point),
            })
            .collect();
        self.vertices64
            .update(ctx, bytemuck::cast_slice(&vertices64))
    }

    /// Whether the f64 vertices are staged (a frame that keeps its geometry may skip them).
    pub(super) fn has_vertices(&self) -> bool {
        !self.vertices64.last.is_empty()
    }
}
