//! Named accesses and the barriers derived from them, in one place.
//!
//! A pass never writes a barrier. It declares what it does to each image and buffer as a
//! [`Use`] with a named [`Access`] ("compute shader read", "colour attachment write", "transfer
//! read"), in the spirit of kajiya's vk-sync accesses; before the pass is recorded the frame's
//! [`Tracker`] compares each declaration with what last happened to that resource and records
//! one `vkCmdPipelineBarrier2` holding exactly the dependencies and layout transitions needed:
//!
//! - read after read in the same layout: nothing;
//! - anything after a write (read-after-write, write-after-write): a memory dependency from the
//!   writer's stage and access to the new stage and access;
//! - a write after reads (write-after-read): an execution dependency from the readers' stages;
//! - an image whose layout must change: a layout transition (itself a write), from `UNDEFINED`
//!   when the old contents do not matter.

use std::collections::HashMap;

use ash::vk;

use super::resources::{aspect_of, subresource, ImageRef};
use super::Context;

/// What a pass does to a resource. Each maps to a pipeline stage, an access mask and, for images,
/// the layout the image must be in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    /// Nothing yet this frame: an image's contents are undefined and may be discarded.
    Nothing,
    /// Written by a copy command.
    TransferWrite,
    /// Read by a copy command.
    TransferRead,
    /// Read by the host after the submission completes (readback buffers).
    HostRead,
    /// Vertex and index buffers read by the input assembler.
    VertexInput,
    /// Uniform or storage buffer read in the vertex shader.
    VertexShaderRead,
    /// Rendered to as a colour attachment.
    ColorAttachmentWrite,
    /// Depth-tested and depth-written attachment.
    DepthAttachmentReadWrite,
    /// Uniform/storage buffer or storage image read in a compute shader.
    ComputeShaderRead,
    /// Storage buffer or storage image written (not read) in a compute shader.
    ComputeShaderWrite,
    /// Storage buffer or image read and written in a compute shader (accumulation).
    ComputeShaderReadWrite,
    /// Sampled in a fragment shader (a host's final state for a texture it draws with).
    FragmentShaderSampledRead,
    /// Sampled in a compute shader.
    ComputeShaderSampledRead,
    /// Indirect dispatch arguments, and the same buffer read by the dispatched shader.
    IndirectAndComputeRead,
    /// Indirect dispatch arguments that the dispatched shader also reads and writes (the
    /// arguments of the dispatches after it: the per-pixel cut's walk).
    IndirectAndComputeReadWrite,
    /// Anything else a host needs, spelled out.
    Other(ImageState),
}

/// The raw triple an [`Access`] stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ImageState {
    pub stage: vk::PipelineStageFlags2,
    pub access: vk::AccessFlags2,
    pub layout: vk::ImageLayout,
}

impl Access {
    pub fn state(self) -> ImageState {
        use vk::AccessFlags2 as A;
        use vk::ImageLayout as L;
        use vk::PipelineStageFlags2 as S;
        let s = |stage, access, layout| ImageState {
            stage,
            access,
            layout,
        };
        match self {
            Access::Nothing => s(S::NONE, A::NONE, L::UNDEFINED),
            Access::TransferWrite => s(S::COPY, A::TRANSFER_WRITE, L::TRANSFER_DST_OPTIMAL),
            Access::TransferRead => s(S::COPY, A::TRANSFER_READ, L::TRANSFER_SRC_OPTIMAL),
            Access::HostRead => s(S::HOST, A::HOST_READ, L::GENERAL),
            Access::VertexInput => s(
                S::VERTEX_INPUT,
                A::VERTEX_ATTRIBUTE_READ | A::INDEX_READ,
                L::UNDEFINED,
            ),
            Access::VertexShaderRead => s(
                S::VERTEX_SHADER,
                A::UNIFORM_READ | A::SHADER_STORAGE_READ,
                L::UNDEFINED,
            ),
            Access::ColorAttachmentWrite => s(
                S::COLOR_ATTACHMENT_OUTPUT,
                A::COLOR_ATTACHMENT_WRITE,
                L::COLOR_ATTACHMENT_OPTIMAL,
            ),
            Access::DepthAttachmentReadWrite => s(
                S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS,
                A::DEPTH_STENCIL_ATTACHMENT_READ | A::DEPTH_STENCIL_ATTACHMENT_WRITE,
                L::DEPTH_ATTACHMENT_OPTIMAL,
            ),
            Access::ComputeShaderRead => s(
                S::COMPUTE_SHADER,
                A::UNIFORM_READ | A::SHADER_STORAGE_READ,
                L::GENERAL,
            ),
            Access::ComputeShaderWrite => s(S::COMPUTE_SHADER, A::SHADER_STORAGE_WRITE, L::GENERAL),
            Access::ComputeShaderReadWrite => s(
                S::COMPUTE_SHADER,
                A::SHADER_STORAGE_READ | A::SHADER_STORAGE_WRITE,
                L::GENERAL,
            ),
            Access::FragmentShaderSampledRead => s(
                S::FRAGMENT_SHADER,
                A::SHADER_SAMPLED_READ,
                L::SHADER_READ_ONLY_OPTIMAL,
            ),
            Access::ComputeShaderSampledRead => s(
                S::COMPUTE_SHADER,
                A::SHADER_SAMPLED_READ,
                L::SHADER_READ_ONLY_OPTIMAL,
            ),
            Access::IndirectAndComputeRead => s(
                S::DRAW_INDIRECT | S::COMPUTE_SHADER,
                A::INDIRECT_COMMAND_READ | A::SHADER_STORAGE_READ,
                L::UNDEFINED,
            ),
            Access::IndirectAndComputeReadWrite => s(
                S::DRAW_INDIRECT | S::COMPUTE_SHADER,
                A::INDIRECT_COMMAND_READ | A::SHADER_STORAGE_READ | A::SHADER_STORAGE_WRITE,
                L::UNDEFINED,
            ),
            Access::Other(state) => state,
        }
    }

    pub fn is_write(self) -> bool {
        self.state().access.intersects(write_mask())
    }
}

/// A resource a pass uses: an image (whole, single mip) or a buffer (whole).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Resource {
    Image {
        image: vk::Image,
        aspect: vk::ImageAspectFlags,
    },
    Buffer(vk::Buffer),
}

impl Resource {
    pub fn image(i: &ImageRef) -> Resource {
        Resource::Image {
            image: i.image,
            aspect: aspect_of(i.format),
        }
    }
}

/// One declared use: this resource, this way.
#[derive(Clone, Copy, Debug)]
pub struct Use {
    pub resource: Resource,
    pub access: Access,
}

impl Use {
    pub fn image(i: &ImageRef, access: Access) -> Use {
        Use {
            resource: Resource::image(i),
            access,
        }
    }
    pub fn buffer(b: vk::Buffer, access: Access) -> Use {
        Use {
            resource: Resource::Buffer(b),
            access,
        }
    }
}

/// What happened to a resource since its last write: that write (or nothing), the reads after
/// it, and the image's current layout.
#[derive(Clone, Debug)]
struct State {
    layout: vk::ImageLayout,
    last_write: Option<ImageState>,
    /// Stages that read since the last write, and the stages that write was made visible to.
    read_stages: vk::PipelineStageFlags2,
    visible_to: vk::PipelineStageFlags2,
}

impl Default for State {
    fn default() -> Self {
        State {
            layout: vk::ImageLayout::UNDEFINED,
            last_write: None,
            read_stages: vk::PipelineStageFlags2::NONE,
            visible_to: vk::PipelineStageFlags2::NONE,
        }
    }
}

/// The state of every resource used in one command buffer, and the barriers between passes.
#[derive(Default)]
pub struct Tracker {
    states: HashMap<Resource, State>,
    /// Barriers recorded so far (for tests and the curious).
    pub barriers_recorded: u32,
}

impl Tracker {
    pub fn new() -> Tracker {
        Tracker::default()
    }

    /// Declare what was last done to a resource before this command buffer (a host's image).
    pub fn assume(&mut self, resource: Resource, access: Access) {
        let st = access.state();
        let write = access.is_write() || access == Access::Nothing;
        self.states.insert(
            resource,
            State {
                layout: st.layout,
                last_write: write.then_some(st),
                read_stages: if write {
                    vk::PipelineStageFlags2::NONE
                } else {
                    st.stage
                },
                visible_to: vk::PipelineStageFlags2::NONE,
            },
        );
    }

    /// Record the barrier that makes `uses` safe after everything tracked so far, and update the
    /// tracked state. Records nothing when no dependency is needed.
    pub fn transition(&mut self, ctx: &Context, cmd: vk::CommandBuffer, uses: &[Use]) {
        let mut images = Vec::new();
        let mut buffers = Vec::new();
        for u in uses {
            let want = u.access.state();
            let is_image = matches!(u.resource, Resource::Image { .. });
            let s = self.states.entry(u.resource).or_default();
            let layout_change = is_image && s.layout != want.layout;
            let write = u.access.is_write();
            let (src_stage, src_access) = match (&s.last_write, write || layout_change) {
                // A write (or layout transition) must wait for the last write and every read since.
                (w, true) => (
                    w.map_or(vk::PipelineStageFlags2::NONE, |w| w.stage) | s.read_stages,
                    w.map_or(vk::AccessFlags2::NONE, |w| w.access & write_mask()),
                ),
                // A read waits for the last write unless it was already made visible to its stage.
                (Some(w), false) if !s.visible_to.contains(want.stage) => {
                    (w.stage, w.access & write_mask())
                }
                _ => (vk::PipelineStageFlags2::NONE, vk::AccessFlags2::NONE),
            };
            let needed = layout_change || src_stage != vk::PipelineStageFlags2::NONE;
            if needed {
                match u.resource {
                    Resource::Image { image, aspect } => images.push(
                        vk::ImageMemoryBarrier2::default()
                            .src_stage_mask(src_stage)
                            .src_access_mask(src_access)
                            .dst_stage_mask(want.stage)
                            .dst_access_mask(want.access)
                            .old_layout(s.layout)
                            .new_layout(want.layout)
                            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                            .image(image)
                            .subresource_range(subresource(aspect)),
                    ),
                    Resource::Buffer(buffer) => buffers.push(
                        vk::BufferMemoryBarrier2::default()
                            .src_stage_mask(src_stage)
                            .src_access_mask(src_access)
                            .dst_stage_mask(want.stage)
                            .dst_access_mask(want.access)
                            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                            .buffer(buffer)
                            .size(vk::WHOLE_SIZE),
                    ),
                }
            }
            if write || layout_change {
                // A layout transition is a write: later readers in `want.stage` see it.
                s.last_write = Some(want);
                s.read_stages = if write {
                    vk::PipelineStageFlags2::NONE
                } else {
                    want.stage
                };
                s.visible_to = want.stage;
            } else {
                s.read_stages |= want.stage;
                s.visible_to |= want.stage;
            }
            if is_image {
                s.layout = want.layout;
            }
        }
        if images.is_empty() && buffers.is_empty() {
            return;
        }
        let dep = vk::DependencyInfo::default()
            .image_memory_barriers(&images)
            .buffer_memory_barriers(&buffers);
        // SAFETY: `cmd` is recording; every barrier names a live resource of this device.
        unsafe { ctx.device.cmd_pipeline_barrier2(cmd, &dep) };
        self.barriers_recorded += 1;
    }
}

/// The access-mask bits that make an access a write.
fn write_mask() -> vk::AccessFlags2 {
    use vk::AccessFlags2 as A;
    A::TRANSFER_WRITE
        | A::HOST_WRITE
        | A::COLOR_ATTACHMENT_WRITE
        | A::DEPTH_STENCIL_ATTACHMENT_WRITE
        | A::SHADER_STORAGE_WRITE
        | A::SHADER_WRITE
        | A::MEMORY_WRITE
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_are_not_writes_and_writes_are() {
        assert!(!Access::ComputeShaderRead.is_write());
        assert!(!Access::TransferRead.is_write());
        assert!(Access::ComputeShaderReadWrite.is_write());
        assert!(Access::ColorAttachmentWrite.is_write());
        assert_eq!(
            Access::ComputeShaderWrite.state().layout,
            vk::ImageLayout::GENERAL
        );
    }
}
