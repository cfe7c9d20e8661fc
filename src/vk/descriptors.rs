//! A pass's descriptor set, its layout and pool, and its pipeline layout: created once when
//! the pass is built, rewritten each frame to point at that frame's buffers and images.

use ash::vk;

use super::Context;
use crate::error::{Error, Result, VkContext};

/// One binding of a set: its number, its type, and the name the GLSL gives it (an image's
/// variable, a block's block name). A pass's table of these is the one place its set is
/// declared: the set layout is made from it, the descriptor writes are checked against it, and
/// `tests/bindings.rs` reflects every shader variant's SPIR-V and fails on any binding whose
/// number, type or name differs from the table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Binding {
    pub number: u32,
    pub kind: vk::DescriptorType,
    pub name: &'static str,
}

impl Binding {
    pub const fn new(number: u32, kind: vk::DescriptorType, name: &'static str) -> Binding {
        Binding { number, kind, name }
    }

    /// A storage image.
    pub const fn image(number: u32, name: &'static str) -> Binding {
        Binding::new(number, vk::DescriptorType::STORAGE_IMAGE, name)
    }

    /// A storage buffer.
    pub const fn storage(number: u32, name: &'static str) -> Binding {
        Binding::new(number, vk::DescriptorType::STORAGE_BUFFER, name)
    }

    /// A uniform buffer.
    pub const fn uniform(number: u32, name: &'static str) -> Binding {
        Binding::new(number, vk::DescriptorType::UNIFORM_BUFFER, name)
    }

    /// A uniform buffer bound at a dynamic offset.
    pub const fn uniform_dynamic(number: u32, name: &'static str) -> Binding {
        Binding::new(number, vk::DescriptorType::UNIFORM_BUFFER_DYNAMIC, name)
    }
}

/// A descriptor set with its own pool and layout, and a pipeline layout using it.
pub struct PassLayout {
    pub set_layout: vk::DescriptorSetLayout,
    pub pipeline_layout: vk::PipelineLayout,
    pool: vk::DescriptorPool,
    pub set: vk::DescriptorSet,
    pub bindings: Vec<Binding>,
    /// The pass's name, for errors.
    name: String,
}

impl PassLayout {
    pub fn new(
        ctx: &Context,
        name: &str,
        bindings: &[Binding],
        stages: vk::ShaderStageFlags,
        push_constants: (vk::ShaderStageFlags, u32),
    ) -> Result<PassLayout> {
        let mut me = PassLayout {
            set_layout: vk::DescriptorSetLayout::null(),
            pipeline_layout: vk::PipelineLayout::null(),
            pool: vk::DescriptorPool::null(),
            set: vk::DescriptorSet::null(),
            bindings: bindings.to_vec(),
            name: name.to_string(),
        };
        if let Err(e) = me.build(ctx, name, stages, push_constants) {
            me.destroy(ctx);
            return Err(e);
        }
        Ok(me)
    }

    fn build(
        &mut self,
        ctx: &Context,
        name: &str,
        stages: vk::ShaderStageFlags,
        (push_stages, push_bytes): (vk::ShaderStageFlags, u32),
    ) -> Result<()> {
        let layout_bindings: Vec<vk::DescriptorSetLayoutBinding> = self
            .bindings
            .iter()
            .map(|b| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b.number)
                    .descriptor_type(b.kind)
                    .descriptor_count(1)
                    .stage_flags(stages)
            })
            .collect();
        let d = &ctx.device;
        let info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&layout_bindings);
        // SAFETY: valid create infos; each handle is stored at once so `destroy` frees it.
        unsafe {
            self.set_layout = d
                .create_descriptor_set_layout(&info, None)
                .vk("vkCreateDescriptorSetLayout")?;
            ctx.name(self.set_layout, &format!("{name} set layout"));
            let sets = [self.set_layout];
            let ranges = [vk::PushConstantRange::default()
                .stage_flags(push_stages)
                .size(push_bytes)];
            let mut info = vk::PipelineLayoutCreateInfo::default().set_layouts(&sets);
            if push_bytes > 0 {
                info = info.push_constant_ranges(&ranges);
            }
            self.pipeline_layout = d
                .create_pipeline_layout(&info, None)
                .vk("vkCreatePipelineLayout")?;
            ctx.name(self.pipeline_layout, &format!("{name} pipeline layout"));
            let sizes: Vec<vk::DescriptorPoolSize> = self
                .bindings
                .iter()
                .map(|b| vk::DescriptorPoolSize {
                    ty: b.kind,
                    descriptor_count: 1,
                })
                .collect();
            let info = vk::DescriptorPoolCreateInfo::default()
                .max_sets(1)
                .pool_sizes(&sizes);
            self.pool = d
                .create_descriptor_pool(&info, None)
                .vk("vkCreateDescriptorPool")?;
            ctx.name(self.pool, &format!("{name} descriptor pool"));
            let alloc = vk::DescriptorSetAllocateInfo::default()
                .descriptor_pool(self.pool)
                .set_layouts(&sets);
            self.set = d
                .allocate_descriptor_sets(&alloc)
                .vk("vkAllocateDescriptorSets")?[0];
            ctx.name(self.set, &format!("{name} set"));
        }
        Ok(())
    }

    /// Point every binding at this frame's resources: `resources[k]` for binding `k` in
    /// declaration order, one for each binding, each a live object.
    ///
    /// Every binding is written every time, the ones this frame's shader variant does not
    /// use included (with a stand-in): the spec lets a set hold descriptors of destroyed
    /// objects where the pipeline does not use them, but lavapipe (Mesa 22.3) takes a
    /// reference on every descriptor of a set when it is bound, so a stale one writes into
    /// freed memory (docs/PLATFORM.md, "Stale descriptors"). The set must not be in use by
    /// a pending submission.
    ///
    /// Each descriptor comes with the name of the binding it is for: one out of the table's
    /// order is an error here, not a buffer silently bound where another was meant.
    pub fn write(&self, ctx: &Context, named: &[(&str, Descriptor)]) -> Result<()> {
        for ((name, _), b) in named.iter().zip(&self.bindings) {
            if *name != b.name {
                return Err(Error::Internal(format!(
                    "{}: a descriptor for {name} at binding {} ({})",
                    self.name, b.number, b.name
                )));
            }
        }
        let resources: Vec<Descriptor> = named.iter().map(|(_, d)| *d).collect();
        let resources = &resources[..];
        if resources.len() != self.bindings.len() {
            return Err(Error::Invalid(format!(
                "{} descriptors for the {} bindings of {}",
                resources.len(),
                self.bindings.len(),
                self.name
            )));
        }
        let infos: Vec<(vk::DescriptorBufferInfo, vk::DescriptorImageInfo)> = resources
            .iter()
            .map(|r| match *r {
                Descriptor::Buffer(buffer, range) => (
                    vk::DescriptorBufferInfo::default()
                        .buffer(buffer)
                        .range(range),
                    vk::DescriptorImageInfo::default(),
                ),
                Descriptor::StorageImage(view) => (
                    vk::DescriptorBufferInfo::default(),
                    vk::DescriptorImageInfo::default()
                        .image_view(view)
                        .image_layout(vk::ImageLayout::GENERAL),
                ),
            })
            .collect();
        let mut writes: Vec<vk::WriteDescriptorSet> = Vec::with_capacity(resources.len());
        for ((binding, (bi, ii)), r) in self.bindings.iter().zip(&infos).zip(resources) {
            let (b, ty) = (binding.number, binding.kind);
            let image = ty == vk::DescriptorType::STORAGE_IMAGE;
            let null = match r {
                Descriptor::Buffer(h, _) => *h == vk::Buffer::null(),
                Descriptor::StorageImage(v) => *v == vk::ImageView::null(),
            };
            if null || image != matches!(r, Descriptor::StorageImage(_)) {
                return Err(Error::Invalid(format!(
                    "{} binding {b} ({}, {ty:?}): {r:?} does not fit it",
                    self.name, binding.name
                )));
            }
            let w = vk::WriteDescriptorSet::default()
                .dst_set(self.set)
                .dst_binding(b)
                .descriptor_type(ty);
            writes.push(match r {
                Descriptor::Buffer(..) => w.buffer_info(std::slice::from_ref(bi)),
                Descriptor::StorageImage(_) => w.image_info(std::slice::from_ref(ii)),
            });
        }
        // SAFETY: every write names a live, non-null buffer or view of the binding's kind
        // (checked above); the set is not in use (caller).
        unsafe { ctx.device.update_descriptor_sets(&writes, &[]) };
        Ok(())
    }

    /// Destroy pool (and with it the set), pipeline layout, set layout. The GPU must be idle.
    pub fn destroy(&mut self, ctx: &Context) {
        let d = &ctx.device;
        // SAFETY: no pending work uses these; each is destroyed once and nulled.
        unsafe {
            if self.pool != vk::DescriptorPool::null() {
                d.destroy_descriptor_pool(self.pool, None);
                self.pool = vk::DescriptorPool::null();
            }
            if self.pipeline_layout != vk::PipelineLayout::null() {
                d.destroy_pipeline_layout(self.pipeline_layout, None);
                self.pipeline_layout = vk::PipelineLayout::null();
            }
            if self.set_layout != vk::DescriptorSetLayout::null() {
                d.destroy_descriptor_set_layout(self.set_layout, None);
                self.set_layout = vk::DescriptorSetLayout::null();
            }
        }
    }
}

/// What one binding points at this frame.
#[derive(Clone, Copy, Debug)]
pub enum Descriptor {
    /// A buffer and the bytes of it the binding sees (`vk::WHOLE_SIZE` for all).
    Buffer(vk::Buffer, u64),
    /// A storage image view, in GENERAL layout when used.
    StorageImage(vk::ImageView),
}
