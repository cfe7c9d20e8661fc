//! Raster pass: draws every object into the G-buffer (glsl/gbuffer.vert, glsl/gbuffer.frag).
//!
//! The attachments, their formats for each knob and their sizes are one table in
//! [`crate::gpu::formats`] (docs/architecture.md prints it).
//!
//! No back-face culling: mirroring transforms flip the screen-space winding, and open meshes
//! are seen from both sides; lighting uses the transformed normal, never the winding.

use ash::vk;

use super::{FrameIo, Pass, Recorder};
use crate::error::{Result, VkContext};
use crate::gpu::formats::*;
use crate::gpu::layout::GpuVertex;
use crate::vk::descriptors::{Binding, Descriptor, PassLayout};
use crate::vk::pipelines::PipelineCache;
use crate::vk::resources::{destroy_reverse, make_all};
use crate::vk::{Access, Context, Image, ImageRef, Use};

/// The G-buffer images and the renderer's own HDR output, `capacity` pixels on each side; a
/// frame renders into the top-left `extent` of them, so a smaller frame reuses them.
pub struct GBufferTargets {
    pub capacity: vk::Extent2D,
    /// Position, normal and output formats ([`formats`]).
    pub formats: [vk::Format; 3],
    /// Whether the vertex-lit colour is an attachment (the plan's `vertex_lighting`); without
    /// it `color` is a 1x1 image that only keeps the lighting pass's binding 3 valid.
    pub has_color: bool,
    pub position: Image,
    pub normal: Image,
    pub ids: Image,
    pub color: Image,
    pub depth: Image,
    pub hdr: Image,
}

impl GBufferTargets {
    pub fn new(
        ctx: &Context,
        capacity: vk::Extent2D,
        formats: [vk::Format; 3],
        has_color: bool,
    ) -> Result<Self> {
        let color_usage = vk::ImageUsageFlags::COLOR_ATTACHMENT
            | vk::ImageUsageFlags::STORAGE
            | vk::ImageUsageFlags::TRANSFER_SRC;
        let one = vk::Extent2D {
            width: 1,
            height: 1,
        };
        let color_extent = if has_color { capacity } else { one };
        let specs = [
            ("gbuffer position", formats[0], color_usage, capacity),
            ("gbuffer normal", formats[1], color_usage, capacity),
            ("gbuffer ids", IDS_FORMAT, color_usage, capacity),
            ("gbuffer color", COLOR_FORMAT, color_usage, color_extent),
            (
                "gbuffer depth",
                DEPTH_FORMAT,
                vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
                capacity,
            ),
            // A colour attachment too: where nothing is lit per fragment the raster pass
            // writes it (the plan's DIRECT_OUTPUT).
            ("hdr output", formats[2], color_usage, capacity),
        ];
        // One at a time, destroying what exists if a later one fails.
        let made = make_all(ctx, specs, |(name, format, usage, extent)| {
            Image::new(ctx, name, format, extent, usage)
        })?;
        let mut it = made.into_iter();
        let mut next = || {
            it.next()
                .ok_or_else(|| crate::Error::Internal("the G-buffer targets were not made".into()))
        };
        Ok(GBufferTargets {
            capacity,
            formats,
            has_color,
            position: next()?,
            normal: next()?,
            ids: next()?,
            color: next()?,
            depth: next()?,
            hdr: next()?,
        })
    }

    /// The colour attachments, in attachment order (the vertex-lit colour only where the
    /// plan has vertex lighting).
    pub fn colors(&self) -> Vec<ImageRef> {
        let mut c = vec![self.position.r(), self.normal.r(), self.ids.r()];
        if self.has_color {
            c.push(self.color.r());
        }
        c
    }

    /// Destroy in reverse creation order.
    pub fn destroy(&mut self, ctx: &Context) {
        let made = [
            &mut self.position,
            &mut self.normal,
            &mut self.ids,
            &mut self.color,
            &mut self.depth,
            &mut self.hdr,
        ];
        destroy_reverse(ctx, made.into_iter());
    }
}

/// The raster pass's colour attachments, in attachment order: the G-buffer's, then the
/// output image where the plan runs no lighting pass (it gets the finished colours).
fn attachments(io: &FrameIo<'_>) -> Vec<ImageRef> {
    let mut a = io.gbuffer.colors();
    if !io.plan.lighting_pass {
        a.push(io.output);
    }
    a
}

/// One draw: push constants and the slice of the shared vertex and index buffers.
#[derive(Clone, Copy, Debug)]
pub struct Draw {
    pub push: [u32; 4],
    pub first_index: u32,
    pub index_count: u32,
    pub vertex_offset: i32,
}

/// The raster pass: its descriptor layout, and this frame's pipeline variant.
pub struct GBufferPass {
    layout: PassLayout,
    pipeline: vk::Pipeline,
}

const PUSH_STAGES: vk::ShaderStageFlags = vk::ShaderStageFlags::from_raw(
    vk::ShaderStageFlags::VERTEX.as_raw() | vk::ShaderStageFlags::FRAGMENT.as_raw(),
);

/// The raster pass's set, as gbuffer.vert declares it.
pub const BINDINGS: [Binding; 4] = [
    Binding::uniform(0, "FrameBlock"), // frame: projection, light count
    Binding::storage(1, "Objects"),    // objects: matrices, ids
    Binding::storage(2, "Materials"),  // materials
    Binding::storage(3, "Lights"),     // lights (vertex lighting)
];

impl GBufferPass {
    pub fn new(ctx: &Context) -> Result<GBufferPass> {
        let layout = PassLayout::new(
            ctx,
            "gbuffer",
            &BINDINGS,
            vk::ShaderStageFlags::VERTEX,
            (PUSH_STAGES, 16),
        )?;
        Ok(GBufferPass {
            layout,
            pipeline: vk::Pipeline::null(),
        })
    }

    /// The pipeline: positions+normals+shade points in, four colour targets and depth out.
    fn build(
        &self,
        ctx: &Context,
        vert: vk::ShaderModule,
        frag: vk::ShaderModule,
        color_formats: &[vk::Format],
        shade_points: bool,
    ) -> Result<vk::Pipeline> {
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
        // Shade points only where the vertex stage reads them (the plan's shade_points).
        let all_attrs = [
            attr(0, std::mem::offset_of!(GpuVertex, position)),
            attr(1, std::mem::offset_of!(GpuVertex, normal)),
            attr(2, std::mem::offset_of!(GpuVertex, shade_point)),
        ];
        let vattrs = &all_attrs[..if shade_points { 3 } else { 2 }];
        let vertex_input = vk::PipelineVertexInputStateCreateInfo::default()
            .vertex_binding_descriptions(&vbind)
            .vertex_attribute_descriptions(vattrs);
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
            // Reversed-Z (geometry::projection_matrix): nearer surfaces have larger depth.
            .depth_compare_op(vk::CompareOp::GREATER);
        let blend_attachments = vec![
            vk::PipelineColorBlendAttachmentState::default()
                .color_write_mask(vk::ColorComponentFlags::RGBA);
            color_formats.len()
        ];
        let blend =
            vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend_attachments);
        let dynamic = vk::PipelineDynamicStateCreateInfo::default()
            .dynamic_states(&[vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR]);
        let mut rendering = vk::PipelineRenderingCreateInfo::default()
            .color_attachment_formats(color_formats)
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
            .layout(self.layout.pipeline_layout)
            .push_next(&mut rendering);
        // SAFETY: every state struct and the modules are live for the call.
        unsafe {
            ctx.device
                .create_graphics_pipelines(vk::PipelineCache::null(), &[info], None)
        }
        .map_err(|(_, e)| e)
        .vk("vkCreateGraphicsPipelines")
        .map(|p| p[0])
    }
}

impl Pass for GBufferPass {
    fn id(&self) -> crate::plan::passes::PassId {
        crate::plan::passes::PassId::GBuffer
    }

    fn prepare(
        &mut self,
        ctx: &Context,
        cache: &mut PipelineCache,
        io: &FrameIo<'_>,
    ) -> Result<()> {
        let shaders = ("gbuffer.vert", "gbuffer.frag");
        // The formats follow the knobs, and so do the defines that key the cache.
        let formats: Vec<vk::Format> = attachments(io).iter().map(|c| c.format).collect();
        let shade_points = io.plan.shade_points;
        let layout = self.layout.pipeline_layout;
        self.pipeline = cache.graphics(ctx, "gbuffer", shaders, io.defines, layout, |v, f| {
            self.build(ctx, v, f, &formats, shade_points)
        })?;
        let s = io.scene;
        let whole = |b: vk::Buffer| Descriptor::Buffer(b, vk::WHOLE_SIZE);
        self.layout.write(
            ctx,
            &[
                ("FrameBlock", whole(s.frame_ubo.handle())),
                ("Objects", whole(s.objects.handle())),
                ("Materials", whole(s.materials.handle())),
                ("Lights", whole(s.lights.handle())),
            ],
        )
    }

    fn uses(&self, io: &FrameIo<'_>) -> Vec<Use> {
        let s = io.scene;
        let mut u = vec![
            Use::buffer(s.vertices.handle(), Access::VertexInput),
            Use::buffer(s.indices.handle(), Access::VertexInput),
            Use::buffer(s.frame_ubo.handle(), Access::VertexShaderRead),
            Use::buffer(s.objects.handle(), Access::VertexShaderRead),
            Use::buffer(s.materials.handle(), Access::VertexShaderRead),
            Use::buffer(s.lights.handle(), Access::VertexShaderRead),
            Use::image(&io.gbuffer.depth.r(), Access::DepthAttachmentReadWrite),
        ];
        u.extend(super::uses_of(
            &attachments(io),
            Access::ColorAttachmentWrite,
        ));
        u
    }

    /// Clear, draw every object, end.
    fn record(&self, rec: &mut Recorder<'_>, io: &FrameIo<'_>) -> Result<()> {
        let clear_f = vk::ClearValue {
            color: vk::ClearColorValue { float32: [0.0; 4] },
        };
        let clear_u = vk::ClearValue {
            color: vk::ClearColorValue { uint32: [0; 4] },
        };
        // The output image, where it is an attachment, starts as the background (clamped as
        // output_value clamps: an f16 output saturates at 65504, not Inf).
        let mut b = io.frame.background.as_vec3();
        if io.output.format == vk::Format::R16G16B16A16_SFLOAT {
            b = b.min(glam::Vec3::splat(65504.0));
        }
        let clear_background = vk::ClearValue {
            color: vk::ClearColorValue {
                float32: [b.x, b.y, b.z, 1.0],
            },
        };
        let color_attachments: Vec<vk::RenderingAttachmentInfo> = attachments(io)
            .iter()
            .map(|t| {
                let clear = match (t.image == io.output.image, is_uint(t.format)) {
                    (true, _) => clear_background,
                    (false, true) => clear_u,
                    (false, false) => clear_f,
                };
                vk::RenderingAttachmentInfo::default()
                    .image_view(t.view)
                    .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
                    .load_op(vk::AttachmentLoadOp::CLEAR)
                    .store_op(vk::AttachmentStoreOp::STORE)
                    .clear_value(clear)
            })
            .collect();
        let depth_attachment = vk::RenderingAttachmentInfo::default()
            .image_view(io.gbuffer.depth.view)
            .image_layout(vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::DONT_CARE)
            .clear_value(vk::ClearValue {
                depth_stencil: vk::ClearDepthStencilValue {
                    depth: 0.0,
                    stencil: 0,
                },
            });
        let area = vk::Rect2D {
            offset: vk::Offset2D { x: 0, y: 0 },
            extent: io.extent,
        };
        let rendering = vk::RenderingInfo::default()
            .render_area(area)
            .layer_count(1)
            .color_attachments(&color_attachments)
            .depth_attachment(&depth_attachment);
        let (d, cmd) = (&rec.ctx.device, rec.cmd);
        let layout = self.layout.pipeline_layout;
        // SAFETY: `cmd` is recording; the attachments are in the layouts the pass declared;
        // pipeline, set and buffers are live and were prepared for this frame.
        unsafe {
            d.cmd_begin_rendering(cmd, &rendering);
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, self.pipeline);
            d.cmd_set_viewport(
                cmd,
                0,
                &[vk::Viewport {
                    x: 0.0,
                    y: 0.0,
                    width: io.extent.width as f32,
                    height: io.extent.height as f32,
                    min_depth: 0.0,
                    max_depth: 1.0,
                }],
            );
            d.cmd_set_scissor(cmd, 0, &[area]);
            d.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::GRAPHICS,
                layout,
                0,
                &[self.layout.set],
                &[],
            );
            d.cmd_bind_vertex_buffers(cmd, 0, &[io.scene.vertices.handle()], &[0]);
            d.cmd_bind_index_buffer(cmd, io.scene.indices.handle(), 0, vk::IndexType::UINT32);
            for draw in io.scene.draws.iter().filter(|d| d.index_count > 0) {
                d.cmd_push_constants(cmd, layout, PUSH_STAGES, 0, bytemuck::bytes_of(&draw.push));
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

    fn destroy(&mut self, ctx: &Context) {
        // The pipeline belongs to the cache.
        self.layout.destroy(ctx);
    }
}
