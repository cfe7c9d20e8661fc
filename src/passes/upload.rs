//! Upload: the scene's data in device-local buffers, sent only when it changed.
//!
//! Each stream (frame constants, objects, materials, lights, vertices, indices; culling's
//! runs and light tree in upload_culling.rs, the f64 scene in upload_f64.rs) has a
//! host-visible staging buffer and a device-local buffer ([`Staged`]). Per frame the host builds the bytes,
//! compares them with what it sent last time, and writes the staging buffer only where they
//! differ; vertices and indices are not even rebuilt when every object's vertex data is the
//! same `Arc` as last frame's (a [`Frame::update`] that kept it); the [`UploadPass`] then copies just those streams. A buffer is replaced only when
//! the data outgrows it (by at least half again, so a slowly growing scene reallocates
//! rarely). On a discrete GPU the passes thus read VRAM; on lavapipe both are host memory.

use std::sync::Arc;

use ash::vk;

pub use super::staged::Staged;
use super::upload_culling::{spatial_permutation, CullStreams};
use super::upload_f64::F64Streams;
use super::{FrameIo, Pass, Recorder};
use crate::error::{Error, Result};
use crate::frame::{Frame, Vertex};
use crate::gpu::layout::*;
use crate::passes::gbuffer::Draw;
use crate::plan::LightBatches;
use crate::vk::commands::copy_buffer;
use crate::vk::pipelines::PipelineCache;
use crate::vk::{Access, Context, Use};

/// The scene on the GPU, and the draws that use it.
pub struct SceneBuffers {
    pub frame_ubo: Staged,
    pub objects: Staged,
    pub materials: Staged,
    pub lights: Staged,
    pub vertices: Staged,
    pub indices: Staged,
    /// Culling's streams (the many-lights part): empty in frames that do not cull.
    pub culling: CullStreams,
    /// `precision = "f64"`'s streams: empty in frames of other precisions.
    pub f64: F64Streams,
    pub draws: Vec<Draw>,
    /// Bytes copied to the GPU by the last frame.
    pub bytes_uploaded: u64,
    /// The per-object vertex data the vertex and index buffers hold, by identity. Holding the
    /// `Arc`s keeps their addresses from being reused, so pointer equality means "unchanged".
    geometry: Vec<Geometry>,
}

type Geometry = (Arc<Vec<Vertex>>, Arc<Vec<[u32; 3]>>);

impl Default for SceneBuffers {
    fn default() -> Self {
        let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
        SceneBuffers {
            frame_ubo: Staged::new("frame uniforms", vk::BufferUsageFlags::UNIFORM_BUFFER),
            objects: Staged::new("objects", storage),
            materials: Staged::new("materials", storage),
            lights: Staged::new("lights", storage | vk::BufferUsageFlags::UNIFORM_BUFFER),
            vertices: Staged::new("vertices", vk::BufferUsageFlags::VERTEX_BUFFER),
            // Also read as a storage buffer by the f64 lighting (its triangles' vertices).
            indices: Staged::new("indices", vk::BufferUsageFlags::INDEX_BUFFER | storage),
            culling: CullStreams::default(),
            f64: F64Streams::default(),
            draws: Vec::new(),
            bytes_uploaded: 0,
            geometry: Vec::new(),
        }
    }
}

impl SceneBuffers {
    /// Every stream, the core's first.
    fn all(&self) -> Vec<&Staged> {
        let core = [
            &self.frame_ubo,
            &self.objects,
            &self.materials,
            &self.lights,
            &self.vertices,
            &self.indices,
        ];
        let (culling, f64) = (self.culling.all(), self.f64.all());
        core.into_iter().chain(culling).chain(f64).collect()
    }

    fn all_mut(&mut self) -> Vec<&mut Staged> {
        let core = [
            &mut self.frame_ubo,
            &mut self.objects,
            &mut self.materials,
            &mut self.lights,
            &mut self.vertices,
            &mut self.indices,
        ];
        let (culling, f64) = (self.culling.all_mut(), self.f64.all_mut());
        core.into_iter().chain(culling).chain(f64).collect()
    }

    /// Convert the frame to its GPU form (f64 -> f32) and stage whatever changed; `tree`: build
    /// the light hierarchy too (the frame's culling walks it).
    pub fn update(
        &mut self,
        ctx: &Context,
        frame: &Frame,
        batches: &LightBatches,
        tree: bool,
    ) -> Result<()> {
        let mut objects: Vec<GpuObject> = Vec::new();
        let f64_mode = frame.knobs.precision == crate::settings::Precision::F64;
        self.f64.clear_pending();
        self.draws.clear();
        let (mut vertex_count, mut index_count) = (0usize, 0usize);
        for (k, o) in frame.objects.iter().enumerate() {
            // A hand-edited Frame must not make the GPU read out of bounds.
            if o.material >= frame.materials.len() {
                return Err(Error::Invalid(format!(
                    "frame object {k}: material {} of {}",
                    o.material,
                    frame.materials.len()
                )));
            }
            let shading = shading_code(o.shading);
            let info = [o.material as u32, shading, k as u32 + 1, 0];
            objects.push(GpuObject::new(&o.model_view, &o.normal_matrix, info));
            self.draws.push(Draw {
                push: [k as u32, k as u32 + 1, o.material as u32, shading],
                first_index: index_count as u32,
                index_count: 3 * o.triangles.len() as u32,
                vertex_offset: vertex_count as i32,
            });
            vertex_count += o.vertices.len();
            index_count += 3 * o.triangles.len();
            if vertex_count > i32::MAX as usize || index_count > u32::MAX as usize {
                return Err(Error::Limit("scene has more than 2^31 vertices".into()));
            }
        }
        self.update_geometry(ctx, frame)?;
        let materials: Vec<GpuMaterial> = frame.materials.iter().map(GpuMaterial::from).collect();
        let lights: Vec<GpuLight> = frame.lights.iter().map(GpuLight::from_view).collect();
        // In the order culling wants (upload_culling.rs): every pass sums over the buffer, so
        // its order is otherwise free.
        let order = spatial_permutation(&lights);
        let lights: Vec<GpuLight> = order.iter().map(|&i| lights[i]).collect();
        let frame_data = GpuFrame {
            projection: frame
                .projection
                .to_cols_array_2d()
                .map(|c| c.map(|x| x as f32)),
            background: [
                frame.background.x as f32,
                frame.background.y as f32,
                frame.background.z as f32,
                1.0,
            ],
            counts: [frame.lights.len() as u32, frame.width, frame.height, 0],
            ambient: {
                let a = frame
                    .lights
                    .iter()
                    .filter_map(|l| match l {
                        crate::scene::Light::Ambient { intensity } => Some(*intensity),
                        crate::scene::Light::Point { .. }
                        | crate::scene::Light::Spot { .. }
                        | crate::scene::Light::Directional { .. } => None,
                    })
                    .sum::<glam::DVec3>();
                [a.x as f32, a.y as f32, a.z as f32, 0.0]
            },
            unproject: crate::geometry::pixel_rays(&frame.projection, frame.width, frame.height)
                .map(|x| x as f32),
        };
        check_fits_f32(&objects, &lights, &frame_data)?;
        self.frame_ubo
            .update(ctx, bytemuck::bytes_of(&frame_data))?;
        self.objects.update(ctx, bytemuck::cast_slice(&objects))?;
        self.materials
            .update(ctx, bytemuck::cast_slice(&materials))?;
        // The buffer holds whole batches, so every uniform range bound at a batch offset is in
        // bounds; the shader reads only the first `count` lights of the last one, so the tail
        // is never uploaded. The records are in the plan's layout (`batches.record`).
        self.lights.update_in(
            ctx,
            &batches.record.encode(&lights)?,
            batches.buffer_bytes(),
        )?;
        let lights_unchanged = self.lights.pending == 0;
        let world_axes = glam::DMat3::from_mat4(frame.view);
        self.culling
            .update(ctx, &lights, lights_unchanged, tree, world_axes)?;
        if f64_mode {
            self.f64.update(ctx, frame, &order)?;
        }
        self.bytes_uploaded = self.all().iter().map(|s| s.pending).sum();
        Ok(())
    }

    /// Vertex and index streams: skipped outright when every object's vertex data is the very
    /// same as last frame's (a [`Frame::update`] that kept it), else converted and compared.
    fn update_geometry(&mut self, ctx: &Context, frame: &Frame) -> Result<()> {
        let same = self.geometry.len() == frame.objects.len()
            && self
                .geometry
                .iter()
                .zip(&frame.objects)
                .all(|((v, t), o)| Arc::ptr_eq(v, &o.vertices) && Arc::ptr_eq(t, &o.triangles))
            && !self.vertices.last.is_empty()
            && (frame.knobs.precision != crate::settings::Precision::F64
                || self.f64.has_vertices());
        if same {
            self.vertices.pending = 0;
            self.indices.pending = 0;
            return Ok(());
        }
        for (k, o) in frame.objects.iter().enumerate() {
            let n = o.vertices.len() as u32;
            if o.triangles.iter().flatten().any(|&i| i >= n) {
                return Err(Error::Invalid(format!(
                    "frame object {k}: a triangle index is out of range for {n} vertices"
                )));
            }
        }
        let f = |v: glam::DVec3| v.to_array().map(|x| x as f32);
        let vertices: Vec<GpuVertex> = frame
            .objects
            .iter()
            .flat_map(|o| o.vertices.iter())
            .map(|v| GpuVertex {
                position: f(v.position),
                normal: f(v.normal),
                shade_point: f(v.shade_point),
            })
            .collect();
        let indices: Vec<u32> = frame
            .objects
            .iter()
            .flat_map(|o| o.triangles.iter().flatten().copied())
            .collect();
        self.geometry.clear();
        self.vertices.update(ctx, bytemuck::cast_slice(&vertices))?;
        self.indices.update(ctx, bytemuck::cast_slice(&indices))?;
        self.f64.update_vertices(ctx, frame)?;
        self.geometry = frame
            .objects
            .iter()
            .map(|o| (o.vertices.clone(), o.triangles.clone()))
            .collect();
        Ok(())
    }

    /// Forget what was sent, so the next frame uploads every stream: called when a frame fails
    /// after staging data it never copied.
    pub fn invalidate(&mut self) {
        self.geometry.clear();
        for s in self.all_mut() {
            s.forget();
        }
    }

    pub fn destroy(&mut self, ctx: &Context) {
        self.geometry.clear();
        for s in self.all_mut() {
            s.destroy(ctx);
        }
    }
}

/// Values that fit f32 one by one can still leave it once combined on the host (a camera far
/// from an object makes a model-view translation beyond f32): refuse them before the GPU sees
/// an Inf, naming what overflowed.
fn check_fits_f32(objects: &[GpuObject], lights: &[GpuLight], frame: &GpuFrame) -> Result<()> {
    let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
    for (k, o) in objects.iter().enumerate() {
        let m: &[f32] = bytemuck::cast_slice(&o.model_view);
        let n: &[f32] = bytemuck::cast_slice(&o.normal_matrix);
        if !finite(m) || !finite(n) {
            return Err(Error::Limit(format!(
                "object[{k}]: its model-view matrix does not fit f32 (the object is too far \
                 from the camera or too large)"
            )));
        }
    }
    for (k, l) in lights.iter().enumerate() {
        if !finite(bytemuck::cast_slice(std::slice::from_ref(l))) {
            return Err(Error::Limit(format!(
                "light[{k}]: its view-space values do not fit f32 (too far from the camera)"
            )));
        }
    }
    if !finite(bytemuck::cast_slice(&frame.projection)) {
        return Err(Error::Limit(
            "camera: the projection does not fit f32 (near/far out of range)".into(),
        ));
    }
    Ok(())
}

/// Copies the changed streams from staging to device-local memory.
#[derive(Default)]
pub struct UploadPass;

impl Pass for UploadPass {
    fn id(&self) -> crate::plan::passes::PassId {
        crate::plan::passes::PassId::Upload
    }

    fn prepare(&mut self, _: &Context, _: &mut PipelineCache, _: &FrameIo<'_>) -> Result<()> {
        Ok(())
    }

    fn uses(&self, io: &FrameIo<'_>) -> Vec<Use> {
        io.scene
            .all()
            .iter()
            .filter(|s| s.pending > 0)
            .map(|s| Use::buffer(s.handle(), Access::TransferWrite))
            .collect()
    }

    fn record(&self, rec: &mut Recorder<'_>, io: &FrameIo<'_>) -> Result<()> {
        for s in io.scene.all().iter().filter(|s| s.pending > 0) {
            if let (Some(src), Some(dst)) = (&s.staging, &s.device) {
                copy_buffer(rec.ctx, rec.cmd, src.handle, dst.handle, s.pending);
            }
        }
        Ok(())
    }

    fn destroy(&mut self, _: &Context) {}
}
