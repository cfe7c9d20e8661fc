//! Upload: the scene's data in device-local buffers, sent only when it changed.
//!
//! Each stream (frame constants, objects, materials, lights, vertices, indices) has a
//! host-visible staging buffer and a device-local buffer. Per frame the host builds the bytes,
//! compares them with what it sent last time, and writes the staging buffer only where they
//! differ; vertices and indices are not even rebuilt when every object's vertex data is the
//! same `Arc` as last frame's (a [`Frame::update`] that kept it); the [`UploadPass`] then copies just those streams. A buffer is replaced only when
//! the data outgrows it (by at least half again, so a slowly growing scene reallocates
//! rarely). On a discrete GPU the passes thus read VRAM; on lavapipe both are host memory.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::{FrameIo, Pass, Recorder};
use crate::error::{Error, Result};
use crate::frame::{Frame, Vertex};
use crate::gpu_types::*;
use crate::passes::gbuffer::Draw;
use crate::passes::lighting::LightBatches;
use crate::scene::ShadingModel;
use crate::vk::commands::copy_buffer;
use crate::vk::pipelines::PipelineCache;
use crate::vk::{Access, Buffer, Context, Use};

/// One stream: staging and device buffers, and a copy of the bytes last sent.
pub struct Staged {
    name: &'static str,
    usage: vk::BufferUsageFlags,
    staging: Option<Buffer>,
    device: Option<Buffer>,
    last: Vec<u8>,
    /// Bytes to copy this frame (0: unchanged).
    pending: u64,
}

impl Staged {
    fn new(name: &'static str, usage: vk::BufferUsageFlags) -> Staged {
        Staged {
            name,
            usage,
            staging: None,
            device: None,
            last: Vec::new(),
            pending: 0,
        }
    }

    /// The device-local buffer (null before the first frame).
    pub fn handle(&self) -> vk::Buffer {
        self.device
            .as_ref()
            .map_or(vk::Buffer::null(), |b| b.handle)
    }

    fn capacity(&self) -> u64 {
        self.device.as_ref().map_or(0, |b| b.size)
    }

    fn update(&mut self, ctx: &Context, bytes: &[u8]) -> Result<()> {
        self.update_in(ctx, bytes, 0)
    }

    /// Stage `bytes`, in a buffer of at least `min_size` bytes (the rest is never read).
    fn update_in(&mut self, ctx: &Context, bytes: &[u8], min_size: u64) -> Result<()> {
        let len = bytes.len() as u64;
        let need = len.max(min_size);
        if self.device.is_some()
            && need <= self.capacity()
            && !self.last.is_empty()
            && bytes == self.last.as_slice()
        {
            self.pending = 0;
            return Ok(());
        }
        if self.device.is_none() || need > self.capacity() {
            let size = need.max(self.capacity() + self.capacity() / 2).max(256);
            self.destroy(ctx);
            log::debug!("{}: {} byte buffers", self.name, size);
            self.staging = Some(Buffer::new(
                ctx,
                &format!("{} staging", self.name),
                size,
                vk::BufferUsageFlags::TRANSFER_SRC,
                MemoryLocation::CpuToGpu,
            )?);
            self.device = Some(Buffer::new(
                ctx,
                self.name,
                size,
                self.usage | vk::BufferUsageFlags::TRANSFER_DST,
                MemoryLocation::GpuOnly,
            )?);
        }
        let staging = self
            .staging
            .as_mut()
            .ok_or_else(|| Error::Invalid(format!("{}: no staging buffer", self.name)))?;
        staging.write(bytes)?;
        self.last.clear();
        self.last.extend_from_slice(bytes);
        self.pending = len;
        Ok(())
    }

    fn destroy(&mut self, ctx: &Context) {
        for mut b in [self.device.take(), self.staging.take()]
            .into_iter()
            .flatten()
        {
            b.destroy(ctx);
        }
        self.last.clear();
    }
}

/// The scene on the GPU, and the draws that use it.
pub struct SceneBuffers {
    pub frame_ubo: Staged,
    pub objects: Staged,
    pub materials: Staged,
    pub lights: Staged,
    pub vertices: Staged,
    pub indices: Staged,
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
            indices: Staged::new("indices", vk::BufferUsageFlags::INDEX_BUFFER),
            draws: Vec::new(),
            bytes_uploaded: 0,
            geometry: Vec::new(),
        }
    }
}

impl SceneBuffers {
    fn all_mut(&mut self) -> [&mut Staged; 6] {
        [
            &mut self.frame_ubo,
            &mut self.objects,
            &mut self.materials,
            &mut self.lights,
            &mut self.vertices,
            &mut self.indices,
        ]
    }

    fn all(&self) -> [&Staged; 6] {
        [
            &self.frame_ubo,
            &self.objects,
            &self.materials,
            &self.lights,
            &self.vertices,
            &self.indices,
        ]
    }

    /// Convert the frame to its GPU form (f64 -> f32) and stage whatever changed.
    pub fn update(&mut self, ctx: &Context, frame: &Frame, batches: &LightBatches) -> Result<()> {
        let mut objects: Vec<GpuObject> = Vec::new();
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
            let shading = match o.shading {
                ShadingModel::Flat => SHADING_FLAT,
                ShadingModel::Gouraud => SHADING_GOURAUD,
                ShadingModel::Phong => SHADING_PHONG,
            };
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
                        _ => None,
                    })
                    .sum::<glam::DVec3>();
                [a.x as f32, a.y as f32, a.z as f32, 0.0]
            },
        };
        check_fits_f32(&objects, &lights, &frame_data)?;
        self.frame_ubo
            .update(ctx, bytemuck::bytes_of(&frame_data))?;
        self.objects.update(ctx, bytemuck::cast_slice(&objects))?;
        self.materials
            .update(ctx, bytemuck::cast_slice(&materials))?;
        // The buffer holds whole batches, so every uniform range bound at a batch offset is in
        // bounds; the shader reads only the first `count` lights of the last one, so the tail
        // is never uploaded.
        self.lights
            .update_in(ctx, bytemuck::cast_slice(&lights), batches.buffer_bytes())?;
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
            && !self.vertices.last.is_empty();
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
            s.last.clear();
            s.pending = 0;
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
    fn name(&self) -> &'static str {
        "upload"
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

    fn record(&self, rec: &mut Recorder<'_>, io: &FrameIo<'_>) {
        for s in io.scene.all().iter().filter(|s| s.pending > 0) {
            if let (Some(src), Some(dst)) = (&s.staging, &s.device) {
                copy_buffer(rec.ctx, rec.cmd, src.handle, dst.handle, s.pending);
            }
        }
    }

    fn destroy(&mut self, _: &Context) {}
}
