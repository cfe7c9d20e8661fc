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
use super::upload_culling::CullStreams;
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

/// The lights in Morton (Z-curve) order of their view-space positions, lights without a
/// position (directional, ambient) last. The light buffer's order is free (every pass sums over
/// it), and this one makes a tile's light list a few runs of nearby indices instead of indices
/// scattered over the whole buffer: the culled lighting then skips, per tile, every dispatch of
/// uniform-buffer windows holding none of its lights, and both passes read lights that share
/// cache lines. One scale for all axes, so that a flat cloud of lights is ordered in its plane.
#[cfg(feature = "lab")]
pub fn spatial_order(lights: Vec<GpuLight>) -> Vec<GpuLight> {
    spatial_permutation(&lights)
        .into_iter()
        .map(|i| lights[i])
        .collect()
}

/// The order [`spatial_order`] puts `lights` in, as indices into `lights` (the f64 light
/// records of `precision = "f64"` follow the same order as the f32 ones).
pub fn spatial_permutation(lights: &[GpuLight]) -> Vec<usize> {
    const BITS: u32 = 21; // 3 x 21 bits in a u64
    let positioned = |l: &GpuLight| {
        let t = l.position_type[3] as u32;
        let p = l.position_type;
        (t == LIGHT_POINT || t == LIGHT_SPOT) && p[..3].iter().all(|x| x.is_finite())
    };
    let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
    for l in lights.iter().filter(|l| positioned(l)) {
        for a in 0..3 {
            lo[a] = lo[a].min(l.position_type[a] as f64);
            hi[a] = hi[a].max(l.position_type[a] as f64);
        }
    }
    let extent = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max);
    if lights.len() < 2 || !(extent > 0.0 && extent.is_finite()) {
        return (0..lights.len()).collect();
    }
    let cells = ((1u64 << BITS) - 1) as f64;
    // Spread the low 21 bits of x to every third bit.
    let spread = |x: u64| {
        let mut x = x & 0x1f_ffff;
        x = (x | x << 32) & 0x1f00000000ffff;
        x = (x | x << 16) & 0x1f0000ff0000ff;
        x = (x | x << 8) & 0x100f00f00f00f00f;
        x = (x | x << 4) & 0x10c30c30c30c30c3;
        (x | x << 2) & 0x1249249249249249
    };
    let key = |l: &GpuLight| {
        if !positioned(l) {
            return u64::MAX;
        }
        (0..3).fold(0u64, |k, a| {
            let q = ((l.position_type[a] as f64 - lo[a]) / extent * cells).clamp(0.0, cells);
            k | spread(q as u64) << a
        })
    };
    let mut keyed: Vec<(u64, usize)> = lights
        .iter()
        .enumerate()
        .map(|(i, l)| (key(l), i))
        .collect();
    keyed.sort_by_key(|&(k, i)| (k, i));
    keyed.into_iter().map(|(_, i)| i).collect()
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
        self.culling.update(ctx, &lights, lights_unchanged, tree)?;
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn light(kind: u32, p: [f32; 3], d: f32) -> GpuLight {
        GpuLight {
            position_type: [p[0], p[1], p[2], kind as f32],
            direction_cos: [0.0, -1.0, 0.0, 0.5],
            ambient_exponent: [0.0, 0.0, 0.0, 1.0],
            diffuse_a: [d, d * 0.5, d * 0.25, 1.0 + d],
            specular_b: [0.1, 0.2, 0.3, 0.5 * d],
            c_pad: [1.0 + d, 0.0, 0.0, 0.0],
        }
    }

    /// A seeded cloud over a plane, a directional light among them.
    fn cloud(n: usize) -> Vec<GpuLight> {
        let mut x = 12345u64;
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut v: Vec<GpuLight> = (0..n)
            .map(|_| light(LIGHT_POINT, [next() * 50.0, next(), next() * 50.0], next()))
            .collect();
        v.insert(n / 2, light(LIGHT_DIRECTIONAL, [0.0; 3], 0.5));
        v
    }

    #[test]
    fn spatial_order_is_a_permutation_that_keeps_neighbours_together() {
        let before = cloud(4000);
        let after = spatial_order(before.clone());
        let key = |l: &GpuLight| bytemuck::bytes_of(l).to_vec();
        let mut a: Vec<_> = before.iter().map(key).collect();
        let mut b: Vec<_> = after.iter().map(key).collect();
        a.sort();
        b.sort();
        assert_eq!(a, b);
        // lights without a position go last
        assert_eq!(
            after.last().unwrap().position_type[3] as u32,
            LIGHT_DIRECTIONAL
        );
        // consecutive lights lie far closer together than in the input order
        let step = |v: &[GpuLight]| {
            v.windows(2)
                .filter(|w| w.iter().all(|l| l.position_type[3] as u32 == LIGHT_POINT))
                .map(|w| {
                    let (p, q) = (w[0].position_type, w[1].position_type);
                    ((p[0] - q[0]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
                })
                .sum::<f32>()
        };
        assert!(
            step(&after) * 10.0 < step(&before),
            "{} {}",
            step(&after),
            step(&before)
        );
    }

    #[test]
    fn a_run_of_spots_has_a_cone_holding_every_axis() {
        let lights: Vec<GpuLight> = (0..40)
            .map(|k| {
                let mut l = light(LIGHT_SPOT, [k as f32, 0.0, 0.0], 0.5);
                let a = 0.01 * k as f32;
                l.direction_cos = [a.sin(), -a.cos(), 0.0, 0.9 + 0.001 * k as f32];
                l
            })
            .collect();
        let runs = GpuRun::of(&lights);
        for (r, members) in runs.iter().zip(lights.chunks(RUN)) {
            let axis = glam::Vec3::from_slice(&r.spot_axis_spread[..3]);
            assert!((axis.length() - 1.0).abs() < 1e-5);
            for l in members {
                let d = glam::Vec3::from_slice(&l.direction_cos[..3]);
                let angle = d.dot(axis).clamp(-1.0, 1.0).acos();
                assert!(
                    angle <= r.spot_axis_spread[3],
                    "{angle} {:?}",
                    r.spot_axis_spread
                );
                assert!(r.sum_d_cos[3] <= l.direction_cos[3]);
            }
        }
        // a point light among them: no cone
        let mut mixed = lights.clone();
        mixed[3].position_type[3] = LIGHT_POINT as f32;
        assert_eq!(GpuRun::of(&mixed)[0].sum_d_cos[3], -1.0);
    }

    #[test]
    fn runs_bound_every_member() {
        let lights = spatial_order(cloud(1000));
        let runs = GpuRun::of(&lights);
        assert_eq!(runs.len(), lights.len().div_ceil(RUN));
        for (r, members) in runs.iter().zip(lights.chunks(RUN)) {
            let positioned = members
                .iter()
                .all(|l| l.position_type[3] as u32 == LIGHT_POINT);
            assert_eq!(r.box_min[3] != 0.0, !positioned);
            // no spots among these: no axis cone
            assert_eq!(
                r.spot_axis_spread[3] as f64,
                std::f64::consts::PI as f32 as f64
            );
            assert_eq!(r.sum_d_cos[3], -1.0);
            let mut sums = [[0.0f64; 3]; 3];
            for l in members {
                let parts = [l.ambient_exponent, l.diffuse_a, l.specular_b];
                for a in 0..3 {
                    assert!(r.box_min[a] <= l.position_type[a]);
                    assert!(r.box_max_la[a] >= l.position_type[a]);
                    for k in 0..3 {
                        sums[k][a] += parts[k][a] as f64;
                    }
                }
                assert!(
                    r.box_max_la[3] >= l.ambient_exponent[..3].iter().cloned().fold(0.0, f32::max)
                );
                assert!(r.att_ld[3] >= l.diffuse_a[..3].iter().cloned().fold(0.0, f32::max));
                assert!(r.sum_a_ls[3] >= l.specular_b[..3].iter().cloned().fold(0.0, f32::max));
                assert!(r.att_ld[0] <= l.diffuse_a[3]);
                assert!(r.att_ld[1] <= l.specular_b[3]);
                assert!(r.att_ld[2] <= l.c_pad[0]);
            }
            for (a, ((&sa, &sd), &ss)) in r
                .sum_a_ls
                .iter()
                .zip(&r.sum_d_cos)
                .zip(&r.sum_s)
                .take(3)
                .enumerate()
            {
                assert!(sa as f64 >= sums[0][a]);
                assert!(sd as f64 >= sums[1][a]);
                assert!(ss as f64 >= sums[2][a]);
            }
        }
    }
}
