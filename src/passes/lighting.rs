//! Deferred lighting pass: one compute dispatch per light batch (glsl/lighting.comp).
//!
//! Lights reach the inner loop through a uniform buffer, LIGHTS_PER_BATCH at a time at a
//! dynamic offset: on lavapipe that is ~8x faster than a storage buffer (shared/PLATFORM.md).
//! The first batch writes the HDR image, later ones add to it, with a barrier between them.

use ash::vk;

use crate::error::{Result, VkContext};
use crate::frame::Frame;
use crate::gpu_types::{GpuLight, LightingPush};
use crate::passes::gbuffer::{defines, GBufferTargets};
use crate::vk::resources::ImageRef;
use crate::vk::{shader, Context, Resources};

/// Workgroup size of lighting.comp (8x8 = 64 invocations).
pub const TILE: u32 = 8;

/// How the light list is cut into uniform-buffer batches on this device.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LightBatches {
    pub lights: u32,
    pub per_batch: u32,
    /// Bytes between batch starts (a multiple of minUniformBufferOffsetAlignment).
    pub stride: u64,
    /// Number of dispatches (at least 1, so background and vertex-lit pixels are written).
    pub count: u32,
}

impl LightBatches {
    pub fn new(ctx: &Context, lights: u32) -> LightBatches {
        let limits = &ctx.properties.limits;
        let size = std::mem::size_of::<GpuLight>() as u64;
        let range = (limits.max_uniform_buffer_range as u64).min(65536);
        let align = limits.min_uniform_buffer_offset_alignment.max(1);
        let mut per = (range / size).max(1);
        while per > 1 && !(per * size).is_multiple_of(align) {
            per -= 1;
        }
        let stride = (per * size).div_ceil(align) * align;
        let count = (lights as u64).div_ceil(per).max(1) as u32;
        LightBatches {
            lights,
            per_batch: per as u32,
            stride,
            count,
        }
    }

    /// Size of the light buffer: whole batches, so every bound range is in bounds.
    pub fn buffer_bytes(&self) -> u64 {
        self.stride * self.count as u64
    }
}

/// What the lighting pass reads and writes.
pub struct LightingIo<'a> {
    pub gbuffer: &'a GBufferTargets,
    pub hdr: ImageRef,
    pub materials: vk::Buffer,
    pub lights: vk::Buffer,
    pub frame_ubo: vk::Buffer,
}

/// A built lighting pipeline, recorded once per repeat.
pub struct LightingPass {
    pipeline: vk::Pipeline,
    layout: vk::PipelineLayout,
    set: vk::DescriptorSet,
    batches: LightBatches,
    extent: vk::Extent2D,
}

impl LightingPass {
    pub fn new(
        ctx: &Context,
        res: &mut Resources,
        frame: &Frame,
        io: &LightingIo<'_>,
        batches: LightBatches,
    ) -> Result<LightingPass> {
        // 1. The shader, with the batch size baked in.
        let mut defs = defines(frame);
        defs.push(("LIGHTS_PER_BATCH".into(), batches.per_batch.to_string()));
        let spirv = shader::compile("lighting.comp", &defs)?;
        let module = res.shader_module(ctx, "lighting.comp", &spirv)?;

        // 2. Descriptors: G-buffer images, output image, materials, light batch, frame.
        let binding = |b: u32, ty| {
            vk::DescriptorSetLayoutBinding::default()
                .binding(b)
                .descriptor_type(ty)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::COMPUTE)
        };
        let image = vk::DescriptorType::STORAGE_IMAGE;
        let bindings = [
            binding(0, image),
            binding(1, image),
            binding(2, image),
            binding(3, image),
            binding(4, image),
            binding(5, vk::DescriptorType::STORAGE_BUFFER),
            binding(6, vk::DescriptorType::UNIFORM_BUFFER_DYNAMIC),
            binding(7, vk::DescriptorType::UNIFORM_BUFFER),
        ];
        let set_layout = res.set_layout(ctx, "lighting set layout", &bindings)?;
        let layout = res.pipeline_layout(
            ctx,
            "lighting pipeline layout",
            set_layout,
            std::mem::size_of::<LightingPush>() as u32,
            vk::ShaderStageFlags::COMPUTE,
        )?;
        let set = res.descriptor_set(ctx, "lighting set", set_layout, &bindings)?;
        let g = io.gbuffer;
        let images = [g.position, g.normal, g.ids, g.color, io.hdr].map(|i| {
            [vk::DescriptorImageInfo::default()
                .image_view(i.view)
                .image_layout(vk::ImageLayout::GENERAL)]
        });
        let buffer = |b: vk::Buffer, range: u64| {
            [vk::DescriptorBufferInfo::default().buffer(b).range(range)]
        };
        let materials = buffer(io.materials, vk::WHOLE_SIZE);
        let lights = buffer(
            io.lights,
            batches.per_batch as u64 * std::mem::size_of::<GpuLight>() as u64,
        );
        let frame_info = buffer(io.frame_ubo, vk::WHOLE_SIZE);
        let mut writes: Vec<vk::WriteDescriptorSet> = images
            .iter()
            .enumerate()
            .map(|(k, info)| {
                vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(k as u32)
                    .descriptor_type(image)
                    .image_info(info)
            })
            .collect();
        for (b, info) in [(5usize, &materials), (6, &lights), (7, &frame_info)] {
            writes.push(
                vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(b as u32)
                    .descriptor_type(bindings[b].descriptor_type)
                    .buffer_info(info),
            );
        }
        unsafe { ctx.device.update_descriptor_sets(&writes, &[]) };

        // 3. The compute pipeline.
        let stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(module)
            .name(c"main");
        let info = vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(layout);
        let pipeline = unsafe {
            ctx.device
                .create_compute_pipelines(vk::PipelineCache::null(), &[info], None)
        }
        .map_err(|(_, e)| e)
        .vk("vkCreateComputePipelines")?[0];
        let pipeline = res.pipeline(ctx, "lighting pipeline", pipeline);
        Ok(LightingPass {
            pipeline,
            layout,
            set,
            batches,
            extent: g.extent,
        })
    }

    /// Record every batch. Images must be in GENERAL layout.
    pub fn record(&self, ctx: &Context, cmd: vk::CommandBuffer) {
        let d = &ctx.device;
        let b = self.batches;
        let groups = (
            self.extent.width.div_ceil(TILE),
            self.extent.height.div_ceil(TILE),
        );
        unsafe { d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.pipeline) };
        for k in 0..b.count {
            if k > 0 {
                // The previous batch's writes must land before this one reads them back.
                let rw =
                    vk::AccessFlags2::SHADER_STORAGE_READ | vk::AccessFlags2::SHADER_STORAGE_WRITE;
                crate::vk::commands::memory_barrier(
                    ctx,
                    cmd,
                    (vk::PipelineStageFlags2::COMPUTE_SHADER, rw),
                    (vk::PipelineStageFlags2::COMPUTE_SHADER, rw),
                );
            }
            let first = k * b.per_batch;
            let push = LightingPush {
                count: b.per_batch.min(b.lights.saturating_sub(first)),
                first: (k == 0) as u32,
            };
            let offset = (k as u64 * b.stride) as u32;
            unsafe {
                d.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::COMPUTE,
                    self.layout,
                    0,
                    &[self.set],
                    &[offset],
                );
                d.cmd_push_constants(
                    cmd,
                    self.layout,
                    vk::ShaderStageFlags::COMPUTE,
                    0,
                    bytemuck::bytes_of(&push),
                );
                d.cmd_dispatch(cmd, groups.0, groups.1, 1);
            }
        }
    }
}
