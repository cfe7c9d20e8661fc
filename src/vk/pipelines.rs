//! Compiled SPIR-V and pipelines, cached by (shader, defines) for the life of a renderer
//! (after kajiya's `pipeline_cache.rs`). A frame that needs a variant it has seen before
//! compiles and builds nothing; the counters let tests and `bench` prove it.

use std::collections::HashMap;

use ash::vk;

use super::{shader, Context};
use crate::error::{Result, VkContext};

/// `#define NAME VALUE` pairs, in a fixed order (they are part of the cache key).
pub type Defines = Vec<(String, String)>;

/// Every pipeline a renderer has built, and the SPIR-V they came from.
#[derive(Default)]
pub struct PipelineCache {
    spirv: HashMap<(&'static str, Defines), std::sync::Arc<Vec<u32>>>,
    /// Keyed by (shader or pipeline name, defines, pipeline layout): a pass that made a new
    /// layout gets a new pipeline, never one built against a destroyed layout.
    pipelines: HashMap<(&'static str, Defines, vk::PipelineLayout), vk::Pipeline>,
    /// Shader variants this cache has needed so far (compiled by glslang, or taken from the
    /// process's SPIR-V cache, [`shader::compiled`]): a steady state needs none.
    pub compiles: u64,
    /// Pipelines created so far.
    pub pipelines_built: u64,
}

impl PipelineCache {
    /// SPIR-V for `file` with `defines`, compiled on first use.
    pub fn spirv(&mut self, file: &'static str, defines: &Defines) -> Result<&[u32]> {
        let key = (file, defines.clone());
        if !self.spirv.contains_key(&key) {
            log::debug!("compiling {file} with {defines:?}");
            let t0 = std::time::Instant::now();
            let (code, compiled) = shader::compiled(file, defines)?;
            self.compiles += 1;
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            log::info!(
                "shader {file} ({} defines, {} bytes of SPIR-V): {}",
                defines.len(),
                4 * code.len(),
                match compiled {
                    true => format!("compiled in {ms:.0} ms"),
                    false => format!("from the SPIR-V cache in {ms:.0} ms"),
                }
            );
            self.spirv.insert(key.clone(), code);
        }
        Ok(self.spirv.get(&key).map_or(&[][..], |v| v.as_slice()))
    }

    /// A shader module for `file`; the caller destroys it once the pipeline exists.
    fn module(
        &mut self,
        ctx: &Context,
        file: &'static str,
        defines: &Defines,
    ) -> Result<vk::ShaderModule> {
        let code = self.spirv(file, defines)?;
        let info = vk::ShaderModuleCreateInfo::default().code(code);
        // SAFETY: `code` is SPIR-V produced by glslang for this file.
        let m =
            unsafe { ctx.device.create_shader_module(&info, None) }.vk("vkCreateShaderModule")?;
        ctx.name(m, file);
        Ok(m)
    }

    /// The compute pipeline of `file` with `defines` on `layout`.
    pub fn compute(
        &mut self,
        ctx: &Context,
        file: &'static str,
        defines: &Defines,
        layout: vk::PipelineLayout,
    ) -> Result<vk::Pipeline> {
        if let Some(&p) = self.pipelines.get(&(file, defines.clone(), layout)) {
            return Ok(p);
        }
        let module = self.module(ctx, file, defines)?;
        let stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(module)
            .name(c"main");
        let info = vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(layout);
        // SAFETY: the module and layout are live; the module may go once the pipeline exists.
        let made = unsafe {
            let p = ctx
                .device
                .create_compute_pipelines(vk::PipelineCache::null(), &[info], None);
            ctx.device.destroy_shader_module(module, None);
            p
        };
        let p = made.map_err(|(_, e)| e).vk("vkCreateComputePipelines")?[0];
        self.insert(ctx, file, defines, layout, p);
        Ok(p)
    }

    /// A graphics pipeline from a vertex and a fragment shader on `layout`; `build` fills in
    /// the fixed function state and creates it from the two modules.
    pub fn graphics(
        &mut self,
        ctx: &Context,
        key: &'static str,
        (vert, frag): (&'static str, &'static str),
        defines: &Defines,
        layout: vk::PipelineLayout,
        build: impl FnOnce(vk::ShaderModule, vk::ShaderModule) -> Result<vk::Pipeline>,
    ) -> Result<vk::Pipeline> {
        if let Some(&p) = self.pipelines.get(&(key, defines.clone(), layout)) {
            return Ok(p);
        }
        let v = self.module(ctx, vert, defines)?;
        let f = match self.module(ctx, frag, defines) {
            Ok(f) => f,
            Err(e) => {
                // SAFETY: `v` was created above and is used by nothing.
                unsafe { ctx.device.destroy_shader_module(v, None) };
                return Err(e);
            }
        };
        let made = build(v, f);
        // SAFETY: pipeline creation has returned; the modules are no longer needed.
        unsafe {
            ctx.device.destroy_shader_module(v, None);
            ctx.device.destroy_shader_module(f, None);
        }
        let p = made?;
        self.insert(ctx, key, defines, layout, p);
        Ok(p)
    }

    fn insert(
        &mut self,
        ctx: &Context,
        key: &'static str,
        defines: &Defines,
        layout: vk::PipelineLayout,
        p: vk::Pipeline,
    ) {
        log::info!("built the {key} pipeline (the driver compiles it at its first use)");
        ctx.name(p, &format!("{key} pipeline"));
        self.pipelines_built += 1;
        self.pipelines.insert((key, defines.clone(), layout), p);
    }

    /// Destroy every pipeline (the GPU must be idle).
    pub fn destroy(&mut self, ctx: &Context) {
        for (_, p) in self.pipelines.drain() {
            // SAFETY: the owner waited for the device; each pipeline is destroyed once.
            unsafe { ctx.device.destroy_pipeline(p, None) };
        }
    }
}
