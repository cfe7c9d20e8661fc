//! A whole frame on the GPU: upload, raster pass, lighting pass, readback.
//!
//! [`render`] is the entry point; it takes the device as a parameter so tests and host
//! renderers can pass their own. Everything it creates lives in one [`Resources`] list that is
//! destroyed, in reverse creation order, on success and on every error path alike.

use ash::vk;
use gpu_allocator::MemoryLocation;

use crate::error::{Error, Result};
use crate::frame::Frame;
use crate::gpu_types::*;
use crate::passes::gbuffer::{self, Draw, GBufferInputs, GBufferTargets};
use crate::passes::lighting::{LightBatches, LightingIo, LightingPass};
use crate::scene::{Scene, ShadingModel};
use crate::vk::commands::{self, barriers, ImageBarrier};
use crate::vk::{Context, Resources};

/// What to do besides producing the image.
#[derive(Clone, Copy, Debug)]
pub struct RenderOptions {
    /// Also read the G-buffer back (needed by `check`).
    pub read_gbuffer: bool,
    /// Run the lighting pass this many times (benchmarks); the image is the same each time.
    pub lighting_repeats: u32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            read_gbuffer: false,
            lighting_repeats: 1,
        }
    }
}

/// The G-buffer as read back, row-major, top row first.
#[derive(Clone, Debug)]
pub struct GBuffer {
    pub position: Vec<[f32; 4]>,
    pub normal: Vec<[f32; 4]>,
    /// Object id + 1 (0: background), primitive id, material, shading model.
    pub ids: Vec<[u32; 4]>,
    pub color: Vec<[f32; 4]>,
}

/// GPU times from timestamp queries, in milliseconds.
#[derive(Clone, Debug, Default)]
pub struct Timings {
    pub gbuffer_ms: f64,
    /// One entry per lighting repeat.
    pub lighting_ms: Vec<f64>,
}

impl Timings {
    /// The fastest lighting repeat (the least disturbed by other work on a shared machine).
    pub fn lighting_min_ms(&self) -> f64 {
        self.lighting_ms
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    }
}

/// The rendered frame.
#[derive(Clone, Debug)]
pub struct RenderOutput {
    pub width: u32,
    pub height: u32,
    /// Linear HDR RGBA, row-major, top row first.
    pub hdr: Vec<[f32; 4]>,
    pub gbuffer: Option<GBuffer>,
    /// `None` where the queue cannot write timestamps.
    pub timings: Option<Timings>,
    pub batches: LightBatches,
}

/// Render a scene (validated first: a library caller may have built it by hand).
pub fn render(ctx: &Context, scene: &Scene, options: &RenderOptions) -> Result<RenderOutput> {
    scene.validate("scene")?;
    render_frame(ctx, &Frame::new(scene), options)
}

/// Render a prepared frame (lets callers reuse a [`Frame`] for the reference too).
pub fn render_frame(ctx: &Context, frame: &Frame, options: &RenderOptions) -> Result<RenderOutput> {
    let mut res = Resources::default();
    let out = render_inner(ctx, frame, options, &mut res);
    res.destroy(ctx);
    out
}

/// The scene's data in GPU buffers, and the draws that use it.
struct Uploaded {
    inputs: GBufferInputs,
    draws: Vec<Draw>,
    /// Staging buffer -> device-local buffer copies to record before the passes.
    copies: Vec<(vk::Buffer, vk::Buffer, u64)>,
}

fn upload(
    ctx: &Context,
    res: &mut Resources,
    frame: &Frame,
    batches: &LightBatches,
) -> Result<Uploaded> {
    let mut vertices: Vec<GpuVertex> = Vec::new();
    let mut indices: Vec<u32> = Vec::new();
    let mut objects: Vec<GpuObject> = Vec::new();
    let mut draws = Vec::new();
    let f = |v: glam::DVec3| v.to_array().map(|x| x as f32);
    for (k, o) in frame.objects.iter().enumerate() {
        let shading = match o.shading {
            ShadingModel::Flat => SHADING_FLAT,
            ShadingModel::Gouraud => SHADING_GOURAUD,
            ShadingModel::Phong => SHADING_PHONG,
        };
        let info = [o.material as u32, shading, k as u32 + 1, 0];
        objects.push(GpuObject::new(&o.model_view, &o.normal_matrix, info));
        draws.push(Draw {
            push: [k as u32, k as u32 + 1, o.material as u32, shading],
            first_index: indices.len() as u32,
            index_count: 3 * o.triangles.len() as u32,
            vertex_offset: vertices.len() as i32,
        });
        vertices.extend(o.vertices.iter().map(|v| GpuVertex {
            position: f(v.position),
            normal: f(v.normal),
            shade_point: f(v.shade_point),
        }));
        indices.extend(o.triangles.iter().flatten());
    }
    if vertices.len() > i32::MAX as usize || indices.len() > u32::MAX as usize {
        return Err(Error::Limit("scene has more than 2^31 vertices".into()));
    }
    let materials: Vec<GpuMaterial> = frame.materials.iter().map(GpuMaterial::from).collect();
    let mut lights =
        vec![<GpuLight as bytemuck::Zeroable>::zeroed(); (batches.buffer_bytes() / 96) as usize];
    for (slot, l) in lights.iter_mut().zip(&frame.lights) {
        *slot = GpuLight::from_view(l);
    }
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
    };

    // Scene data goes to device-local memory through host-visible staging buffers: on a
    // discrete GPU the passes then read VRAM, not system memory across the bus. (On lavapipe
    // both are host memory and the copy is cheap.) The tiny frame block stays host-visible.
    let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
    let mut copies = Vec::new();
    let mut buf = |name: &str, bytes: &[u8], usage: vk::BufferUsageFlags| -> Result<vk::Buffer> {
        let size = bytes.len() as u64;
        let staging = res.buffer(
            ctx,
            &format!("{name} staging"),
            size,
            vk::BufferUsageFlags::TRANSFER_SRC,
            MemoryLocation::CpuToGpu,
            Some(bytes),
        )?;
        let dst = res.buffer(
            ctx,
            name,
            size,
            usage | vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuOnly,
            None,
        )?;
        if size > 0 {
            copies.push((staging, dst, size));
        }
        Ok(dst)
    };
    let inputs = GBufferInputs {
        objects: buf("objects", bytemuck::cast_slice(&objects), storage)?,
        materials: buf("materials", bytemuck::cast_slice(&materials), storage)?,
        lights: buf(
            "lights",
            bytemuck::cast_slice(&lights),
            storage | vk::BufferUsageFlags::UNIFORM_BUFFER,
        )?,
        vertices: buf(
            "vertices",
            bytemuck::cast_slice(&vertices),
            vk::BufferUsageFlags::VERTEX_BUFFER,
        )?,
        indices: buf(
            "indices",
            bytemuck::cast_slice(&indices),
            vk::BufferUsageFlags::INDEX_BUFFER,
        )?,
        frame_ubo: res.buffer(
            ctx,
            "frame uniforms",
            std::mem::size_of::<GpuFrame>() as u64,
            vk::BufferUsageFlags::UNIFORM_BUFFER,
            MemoryLocation::CpuToGpu,
            Some(bytemuck::bytes_of(&frame_data)),
        )?,
    };
    Ok(Uploaded {
        inputs,
        draws,
        copies,
    })
}

fn check_limits(ctx: &Context, frame: &Frame, batches: &LightBatches) -> Result<()> {
    let limits = &ctx.properties.limits;
    if frame.width > limits.max_image_dimension2_d || frame.height > limits.max_image_dimension2_d {
        return Err(Error::Limit(format!(
            "{}x{} exceeds this device's maxImageDimension2D {}",
            frame.width, frame.height, limits.max_image_dimension2_d
        )));
    }
    if batches.stride != batches.per_batch as u64 * std::mem::size_of::<GpuLight>() as u64 {
        return Err(Error::Limit(
            "minUniformBufferOffsetAlignment does not divide the light batch size".into(),
        ));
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

fn render_inner(
    ctx: &Context,
    frame: &Frame,
    options: &RenderOptions,
    res: &mut Resources,
) -> Result<RenderOutput> {
    let batches = LightBatches::new(ctx, frame.lights.len() as u32);
    check_limits(ctx, frame, &batches)?;
    let repeats = options.lighting_repeats.max(1);
    let extent = vk::Extent2D {
        width: frame.width,
        height: frame.height,
    };
    let pixels = frame.width as u64 * frame.height as u64;

    // 1. Upload the scene and make the targets.
    let up = upload(ctx, res, frame, &batches)?;
    let g = GBufferTargets::new(ctx, res, extent)?;
    let hdr = res.image(
        ctx,
        "hdr output",
        vk::Format::R32G32B32A32_SFLOAT,
        extent,
        vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::TRANSFER_SRC,
    )?;
    let readback = |res: &mut Resources, name: &str| {
        res.buffer(
            ctx,
            name,
            pixels * 16,
            vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuToCpu,
            None,
        )
    };
    let hdr_readback = readback(res, "hdr readback")?;
    let g_readback = if options.read_gbuffer {
        Some([
            readback(res, "position readback")?,
            readback(res, "normal readback")?,
            readback(res, "ids readback")?,
            readback(res, "color readback")?,
        ])
    } else {
        None
    };
    let io = LightingIo {
        gbuffer: &g,
        hdr,
        materials: up.inputs.materials,
        lights: up.inputs.lights,
        frame_ubo: up.inputs.frame_ubo,
    };
    let lighting = LightingPass::new(ctx, res, frame, &io, batches)?;
    let queries = 2 + 2 * repeats;
    let query_pool = if ctx.timestamps {
        Some(res.query_pool(ctx, "pass timestamps", queries)?)
    } else {
        None
    };

    // 2. Record: G-buffer pass, lighting pass (repeated), copies to host memory.
    let cmd = commands::begin(ctx, res, "frame commands")?;
    let d = &ctx.device;
    let stamp = |q: u32, stage| {
        if let Some(pool) = query_pool {
            unsafe { d.cmd_write_timestamp2(cmd, stage, pool, q) };
        }
    };
    if let Some(pool) = query_pool {
        unsafe { d.cmd_reset_query_pool(cmd, pool, 0, queries) };
    }
    for (src, dst, size) in &up.copies {
        let region = [vk::BufferCopy::default().size(*size)];
        unsafe { d.cmd_copy_buffer(cmd, *src, *dst, &region) };
    }
    commands::memory_barrier(
        ctx,
        cmd,
        (
            vk::PipelineStageFlags2::COPY,
            vk::AccessFlags2::TRANSFER_WRITE,
        ),
        (
            vk::PipelineStageFlags2::VERTEX_INPUT
                | vk::PipelineStageFlags2::VERTEX_SHADER
                | vk::PipelineStageFlags2::COMPUTE_SHADER,
            vk::AccessFlags2::VERTEX_ATTRIBUTE_READ
                | vk::AccessFlags2::INDEX_READ
                | vk::AccessFlags2::UNIFORM_READ
                | vk::AccessFlags2::SHADER_STORAGE_READ,
        ),
    );
    stamp(0, vk::PipelineStageFlags2::TOP_OF_PIPE);
    gbuffer::record(ctx, res, cmd, frame, &up.inputs, &g, &up.draws)?;
    stamp(1, vk::PipelineStageFlags2::ALL_COMMANDS);

    let color_out = (
        vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
        vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
        vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
    );
    let compute_rw = (
        vk::PipelineStageFlags2::COMPUTE_SHADER,
        vk::AccessFlags2::SHADER_STORAGE_READ | vk::AccessFlags2::SHADER_STORAGE_WRITE,
        vk::ImageLayout::GENERAL,
    );
    let color = |image, from, to| ImageBarrier {
        image,
        aspect: vk::ImageAspectFlags::COLOR,
        from,
        to,
    };
    let mut to_general: Vec<ImageBarrier> = g
        .colors()
        .iter()
        .map(|t| color(t.image, color_out, compute_rw))
        .collect();
    to_general.push(color(
        hdr.image,
        (
            vk::PipelineStageFlags2::TOP_OF_PIPE,
            vk::AccessFlags2::NONE,
            vk::ImageLayout::UNDEFINED,
        ),
        compute_rw,
    ));
    barriers(ctx, cmd, &to_general);

    for r in 0..repeats {
        if r > 0 {
            commands::memory_barrier(
                ctx,
                cmd,
                (compute_rw.0, compute_rw.1),
                (compute_rw.0, compute_rw.1),
            );
        }
        stamp(2 + 2 * r, vk::PipelineStageFlags2::TOP_OF_PIPE);
        lighting.record(ctx, cmd);
        stamp(3 + 2 * r, vk::PipelineStageFlags2::ALL_COMMANDS);
    }

    let transfer_src = (
        vk::PipelineStageFlags2::COPY,
        vk::AccessFlags2::TRANSFER_READ,
        vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
    );
    let mut copies = vec![(hdr.image, hdr_readback)];
    if let Some(rb) = g_readback {
        copies.extend(g.colors().iter().zip(rb).map(|(t, b)| (t.image, b)));
    }
    let to_src: Vec<ImageBarrier> = copies
        .iter()
        .map(|(i, _)| color(*i, compute_rw, transfer_src))
        .collect();
    barriers(ctx, cmd, &to_src);
    for (image, buffer) in &copies {
        commands::copy_image_to_buffer(ctx, cmd, *image, extent, *buffer);
    }
    commands::memory_barrier(
        ctx,
        cmd,
        (
            vk::PipelineStageFlags2::COPY,
            vk::AccessFlags2::TRANSFER_WRITE,
        ),
        (vk::PipelineStageFlags2::HOST, vk::AccessFlags2::HOST_READ),
    );

    // 3. Run it and read everything back.
    commands::submit_and_wait(ctx, res, cmd)?;

    let read_f32 = |b: vk::Buffer| -> Vec<[f32; 4]> {
        res.mapped(b)
            .map(|bytes| bytemuck::pod_collect_to_vec(&bytes[..(pixels * 16) as usize]))
            .unwrap_or_default()
    };
    let hdr_pixels = read_f32(hdr_readback);
    if hdr_pixels.len() != pixels as usize {
        return Err(Error::Invalid(
            "hdr readback buffer is not host-visible".into(),
        ));
    }
    let gbuffer = g_readback.map(|[p, n, i, c]| GBuffer {
        position: read_f32(p),
        normal: read_f32(n),
        ids: res
            .mapped(i)
            .map(|bytes| bytemuck::pod_collect_to_vec(&bytes[..(pixels * 16) as usize]))
            .unwrap_or_default(),
        color: read_f32(c),
    });
    let timings = match query_pool {
        Some(pool) => {
            let mut ticks = vec![0u64; queries as usize];
            unsafe {
                d.get_query_pool_results(
                    pool,
                    0,
                    &mut ticks,
                    vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
                )
            }
            .map_err(|result| Error::Vulkan {
                call: "vkGetQueryPoolResults",
                result,
            })?;
            let ms = |a: usize, b: usize| {
                ticks[b].saturating_sub(ticks[a]) as f64
                    * ctx.properties.limits.timestamp_period as f64
                    * 1e-6
            };
            Some(Timings {
                gbuffer_ms: ms(0, 1),
                lighting_ms: (0..repeats as usize)
                    .map(|r| ms(2 + 2 * r, 3 + 2 * r))
                    .collect(),
            })
        }
        None => None,
    };
    Ok(RenderOutput {
        width: frame.width,
        height: frame.height,
        hdr: hdr_pixels,
        gbuffer,
        timings,
        batches,
    })
}
