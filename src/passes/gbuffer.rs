//! Raster pass: draws every object into the G-buffer (glsl/gbuffer.vert, glsl/gbuffer.frag).
//!
//! | attachment | format | contents | bytes/pixel |
//! |---|---|---|---|
//! | position | R32G32B32A32_SFLOAT | view-space position (camera at origin), w = 1 | 16 |
//! | normal | R32G32B32A32_SFLOAT | view-space unit normal | 16 |
//! | ids | R32G32B32A32_UINT | object id + 1, primitive id, material, shading model | 16 |
//! | color | R32G32B32A32_SFLOAT | colour lit in the vertex stage (flat, Gouraud) | 16 |
//! | depth | D32_SFLOAT | depth, cleared to 1, test LESS | 4 |
//!
//! No back-face culling: mirroring transforms flip the screen-space winding, and open meshes
//! are seen from both sides; lighting uses the transformed normal, never the winding.

use ash::vk;

use crate::error::{Result, VkContext};
use crate::frame::Frame;
use crate::gpu_types::{glsl_defines, GpuVertex};
use crate::scene::{Interpolation, SpecularModel};
use crate::vk::resources::ImageRef;
use crate::vk::{shader, Context, Resources};

pub const POSITION_FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;
pub const NORMAL_FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;
pub const IDS_FORMAT: vk::Format = vk::Format::R32G32B32A32_UINT;
pub const COLOR_FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;
pub const DEPTH_FORMAT: vk::Format = vk::Format::D32_SFLOAT;

/// The G-buffer images.
pub struct GBufferTargets {
    pub extent: vk::Extent2D,
    pub position: ImageRef,
    pub normal: ImageRef,
    pub ids: ImageRef,
    pub color: ImageRef,
    pub depth: ImageRef,
}

impl GBufferTargets {
    pub fn new(ctx: &Context, res: &mut Resources, extent: vk::Extent2D) -> Result<Self> {
        let color_usage = vk::ImageUsageFlags::COLOR_ATTACHMENT
            | vk::ImageUsageFlags::STORAGE
            | vk::ImageUsageFlags::TRANSFER_SRC;
        let mut make = |name: &str, format| res.image(ctx, name, format, extent, color_usage);
        let position = make("gbuffer position", POSITION_FORMAT)?;
        let normal = make("gbuffer normal", NORMAL_FORMAT)?;
        let ids = make("gbuffer ids", IDS_FORMAT)?;
        let color = make("gbuffer color", COLOR_FORMAT)?;
        let depth = res.image(
            ctx,
            "gbuffer depth",
            DEPTH_FORMAT,
            extent,
            vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
        )?;
        Ok(GBufferTargets {
            extent,
            position,
            normal,
            ids,
            color,
            depth,
        })
    }

    pub fn colors(&self) -> [ImageRef; 4] {
        [self.position, self.normal, self.ids, self.color]
    }
}

/// The buffers the raster pass reads.
pub struct GBufferInputs {
    pub frame_ubo: vk::Buffer,
    pub objects: vk::Buffer,
    pub materials: vk::Buffer,
    pub lights: vk::Buffer,
    pub vertices: vk::Buffer,
    pub indices: vk::Buffer,
}

/// One draw: push constants and the slice of the shared vertex and index buffers.
#[derive(Clone, Copy, Debug)]
pub struct Draw {
    pub push: [u32; 4],
    pub first_index: u32,
    pub index_count: u32,
    pub vertex_offset: i32,
}

/// The `#define`s that specialise the raster shaders to this frame.
pub fn defines(frame: &Frame) -> Vec<(String, String)> {
    let mut d = glsl_defines();
    let linear = (frame.interpolation == Interpolation::Linear) as u32;
    d.push(("LINEAR_INTERPOLATION".into(), linear.to_string()));
    let blinn = (frame.specular == SpecularModel::Blinn) as u32;
    d.push(("SPECULAR_BLINN".into(), blinn.to_string()));
    d
}

/// Build the pipeline and record the pass. Images are expected in UNDEFINED layout and are
/// left in COLOR_ATTACHMENT_OPTIMAL (depth: DEPTH_ATTACHMENT_OPTIMAL).
pub fn record(
    ctx: &Context,
    res: &mut Resources,
    cmd: vk::CommandBuffer,
    frame: &Frame,
    inputs: &GBufferInputs,
    targets: &GBufferTargets,
    draws: &[Draw],
) -> Result<()> {
    // 1. Shaders, specialised to this frame.
    let defs = defines(frame);
    let vert = shader::compile("gbuffer.vert", &defs)?;
    let frag = shader::compile("gbuffer.frag", &defs)?;
    let vert = res.shader_module(ctx, "gbuffer.vert", &vert)?;
    let frag = res.shader_module(ctx, "gbuffer.frag", &frag)?;

    // 2. Descriptors: frame constants, objects, materials, lights.
    let stage = vk::ShaderStageFlags::VERTEX;
    let binding = |b: u32, ty| {
        vk::DescriptorSetLayoutBinding::default()
            .binding(b)
            .descriptor_type(ty)
            .descriptor_count(1)
            .stage_flags(stage)
    };
    let bindings = [
        binding(0, vk::DescriptorType::UNIFORM_BUFFER),
        binding(1, vk::DescriptorType::STORAGE_BUFFER),
        binding(2, vk::DescriptorType::STORAGE_BUFFER),
        binding(3, vk::DescriptorType::STORAGE_BUFFER),
    ];
    let set_layout = res.set_layout(ctx, "gbuffer set layout", &bindings)?;
    let push_stages = vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT;
    let layout =
        res.pipeline_layout(ctx, "gbuffer pipeline layout", set_layout, 16, push_stages)?;
    let set = res.descriptor_set(ctx, "gbuffer set", set_layout, &bindings)?;
    let infos = [
        inputs.frame_ubo,
        inputs.objects,
        inputs.materials,
        inputs.lights,
    ]
    .map(|b| {
        [vk::DescriptorBufferInfo::default()
            .buffer(b)
            .range(vk::WHOLE_SIZE)]
    });
    let writes: Vec<vk::WriteDescriptorSet> = bindings
        .iter()
        .zip(&infos)
        .map(|(b, info)| {
            vk::WriteDescriptorSet::default()
                .dst_set(set)
                .dst_binding(b.binding)
                .descriptor_type(b.descriptor_type)
                .buffer_info(info)
        })
        .collect();
    unsafe { ctx.device.update_descriptor_sets(&writes, &[]) };

    // 3. Pipeline: positions+normals+shade points in, four colour targets and depth out.
    let stages = [
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::VERTEX)
            .module(vert)
            .name(c"main"),
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::FRAGMENT)
            .module(frag)
            .name(c"main"),
    ];
    let vbind = [vk::VertexInputBindingDescription::default()
        .binding(0)
        .stride(std::mem::size_of::<GpuVertex>() as u32)
        .input_rate(vk::VertexInputRate::VERTEX)];
    let attr = |location: u32, offset: usize| {
        vk::VertexInputAttributeDescription::default()
            .location(location)
            .binding(0)
            .format(vk::Format::R32G32B32_SFLOAT)
            .offset(offset as u32)
    };
    let vattrs = [
        attr(0, std::mem::offset_of!(GpuVertex, position)),
        attr(1, std::mem::offset_of!(GpuVertex, normal)),
        attr(2, std::mem::offset_of!(GpuVertex, shade_point)),
    ];
    let vertex_input = vk::PipelineVertexInputStateCreateInfo::default()
        .vertex_binding_descriptions(&vbind)
        .vertex_attribute_descriptions(&vattrs);
    let assembly = vk::PipelineInputAssemblyStateCreateInfo::default()
        .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
    let viewport_state = vk::PipelineViewportStateCreateInfo::default()
        .viewport_count(1)
        .scissor_count(1);
    let raster = vk::PipelineRasterizationStateCreateInfo::default()
        .polygon_mode(vk::PolygonMode::FILL)
        .cull_mode(vk::CullModeFlags::NONE)
        .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
        .line_width(1.0);
    let multisample = vk::PipelineMultisampleStateCreateInfo::default()
        .rasterization_samples(vk::SampleCountFlags::TYPE_1);
    let depth = vk::PipelineDepthStencilStateCreateInfo::default()
        .depth_test_enable(true)
        .depth_write_enable(true)
        .depth_compare_op(vk::CompareOp::LESS);
    let blend_attachments = [vk::PipelineColorBlendAttachmentState::default()
        .color_write_mask(vk::ColorComponentFlags::RGBA); 4];
    let blend = vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend_attachments);
    let dynamic = vk::PipelineDynamicStateCreateInfo::default()
        .dynamic_states(&[vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR]);
    let color_formats = targets.colors().map(|t| t.format);
    let mut rendering = vk::PipelineRenderingCreateInfo::default()
        .color_attachment_formats(&color_formats)
        .depth_attachment_format(DEPTH_FORMAT);
    let info = vk::GraphicsPipelineCreateInfo::default()
        .stages(&stages)
        .vertex_input_state(&vertex_input)
        .input_assembly_state(&assembly)
        .viewport_state(&viewport_state)
        .rasterization_state(&raster)
        .multisample_state(&multisample)
        .depth_stencil_state(&depth)
        .color_blend_state(&blend)
        .dynamic_state(&dynamic)
        .layout(layout)
        .push_next(&mut rendering);
    let pipeline = unsafe {
        ctx.device
            .create_graphics_pipelines(vk::PipelineCache::null(), &[info], None)
    }
    .map_err(|(_, e)| e)
    .vk("vkCreateGraphicsPipelines")?[0];
    let pipeline = res.pipeline(ctx, "gbuffer pipeline", pipeline);

    // 4. Commands: transition, clear, draw every object, end.
    use crate::vk::commands::{barriers, ImageBarrier};
    let undefined = (
        vk::PipelineStageFlags2::TOP_OF_PIPE,
        vk::AccessFlags2::NONE,
        vk::ImageLayout::UNDEFINED,
    );
    let mut to_attachment: Vec<ImageBarrier> = targets
        .colors()
        .iter()
        .map(|t| ImageBarrier {
            image: t.image,
            aspect: vk::ImageAspectFlags::COLOR,
            from: undefined,
            to: (
                vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
                vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            ),
        })
        .collect();
    to_attachment.push(ImageBarrier {
        image: targets.depth.image,
        aspect: vk::ImageAspectFlags::DEPTH,
        from: undefined,
        to: (
            vk::PipelineStageFlags2::EARLY_FRAGMENT_TESTS
                | vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS,
            vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_READ
                | vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE,
            vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL,
        ),
    });
    barriers(ctx, cmd, &to_attachment);

    let clear_f = vk::ClearValue {
        color: vk::ClearColorValue { float32: [0.0; 4] },
    };
    let clear_u = vk::ClearValue {
        color: vk::ClearColorValue { uint32: [0; 4] },
    };
    let color_attachments: Vec<vk::RenderingAttachmentInfo> = targets
        .colors()
        .iter()
        .map(|t| {
            vk::RenderingAttachmentInfo::default()
                .image_view(t.view)
                .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
                .load_op(vk::AttachmentLoadOp::CLEAR)
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(if t.format == IDS_FORMAT {
                    clear_u
                } else {
                    clear_f
                })
        })
        .collect();
    let depth_attachment = vk::RenderingAttachmentInfo::default()
        .image_view(targets.depth.view)
        .image_layout(vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL)
        .load_op(vk::AttachmentLoadOp::CLEAR)
        .store_op(vk::AttachmentStoreOp::DONT_CARE)
        .clear_value(vk::ClearValue {
            depth_stencil: vk::ClearDepthStencilValue {
                depth: 1.0,
                stencil: 0,
            },
        });
    let area = vk::Rect2D {
        offset: vk::Offset2D { x: 0, y: 0 },
        extent: targets.extent,
    };
    let rendering = vk::RenderingInfo::default()
        .render_area(area)
        .layer_count(1)
        .color_attachments(&color_attachments)
        .depth_attachment(&depth_attachment);
    let d = &ctx.device;
    unsafe {
        d.cmd_begin_rendering(cmd, &rendering);
        d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, pipeline);
        d.cmd_set_viewport(
            cmd,
            0,
            &[vk::Viewport {
                x: 0.0,
                y: 0.0,
                width: targets.extent.width as f32,
                height: targets.extent.height as f32,
                min_depth: 0.0,
                max_depth: 1.0,
            }],
        );
        d.cmd_set_scissor(cmd, 0, &[area]);
        d.cmd_bind_descriptor_sets(cmd, vk::PipelineBindPoint::GRAPHICS, layout, 0, &[set], &[]);
        d.cmd_bind_vertex_buffers(cmd, 0, &[inputs.vertices], &[0]);
        d.cmd_bind_index_buffer(cmd, inputs.indices, 0, vk::IndexType::UINT32);
        for draw in draws.iter().filter(|d| d.index_count > 0) {
            d.cmd_push_constants(cmd, layout, push_stages, 0, bytemuck::bytes_of(&draw.push));
            d.cmd_draw_indexed(
                cmd,
                draw.index_count,
                1,
                draw.first_index,
                draw.vertex_offset,
                0,
            );
        }
        d.cmd_end_rendering(cmd);
    }
    Ok(())
}
