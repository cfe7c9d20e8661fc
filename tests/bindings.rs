//! Each pass's binding table (`BINDINGS` in src/passes/) against the SPIR-V of every shader
//! variant that pass runs: every descriptor a variant declares must be in its pass's table
//! with the same number, type and name, and every table entry must be declared by some
//! variant. The set layout is made from the table and the descriptor writes are checked
//! against it, so a binding renumbered, retyped or renamed in GLSL alone fails here.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;

use ash::vk;
use deferred_phong::frame::Frame;
use deferred_phong::gpu::layout::LightRecord;
use deferred_phong::plan::{variants, LightBatches, Plan, Shader};
use deferred_phong::scene::builtin_scene;
use deferred_phong::settings::{apply, Precision};
use deferred_phong::vk::descriptors::Binding;
use deferred_phong::vk::shader::compile;
use spirq::prelude::*;

/// (binding number) -> (descriptor type, name) of every descriptor `spirv` declares in set 0:
/// an image's variable name, a block's block name.
fn reflect(spirv: Vec<u32>) -> BTreeMap<u32, (vk::DescriptorType, String)> {
    let entry_points = ReflectConfig::new()
        .spv(spirv)
        .ref_all_rscs(true)
        .reflect()
        .unwrap();
    let mut out = BTreeMap::new();
    for ep in &entry_points {
        for var in &ep.vars {
            if let Variable::Descriptor {
                name,
                desc_bind,
                desc_ty,
                ty,
                ..
            } = var
            {
                assert_eq!(desc_bind.set(), 0, "{name:?}: every pass has one set");
                let kind = match desc_ty {
                    DescriptorType::StorageImage(_) => vk::DescriptorType::STORAGE_IMAGE,
                    DescriptorType::StorageBuffer(_) => vk::DescriptorType::STORAGE_BUFFER,
                    // SPIR-V does not say "dynamic": the table may.
                    DescriptorType::UniformBuffer() => vk::DescriptorType::UNIFORM_BUFFER,
                    other => panic!("{name:?}: unexpected descriptor type {other:?}"),
                };
                let var_name = name.clone().filter(|n| !n.is_empty());
                let block = match ty {
                    Type::Struct(s) => s.name().map(str::to_string),
                    _ => None,
                };
                let shown = match kind {
                    vk::DescriptorType::STORAGE_IMAGE => var_name,
                    _ => block.or(var_name),
                };
                out.insert(desc_bind.bind(), (kind, shown.unwrap_or_default()));
            }
        }
    }
    out
}

/// Every shader the plan compiles for the built-in scene under each of `settings`, with its
/// defines (brute force and culled, f32, f16 and f64, far field, light tree, per-pixel cut).
fn all_variants() -> Vec<(Shader, Vec<u32>)> {
    let settings: [&[&str]; 8] = [
        &[],
        &["precision=f64"],
        &["precision=f16"],
        &["culling=tiled", "light_error=0.001", "light_tree=true"],
        &[
            "culling=tiled",
            "light_error=0.001",
            "light_tree=true",
            "pixel_cut=true",
        ],
        &["culling=clustered", "precision=f64"],
        &["culling=tiled", "far_field=false", "light_cutoff=0.01"],
        &["light_buffer=storage"],
    ];
    let mut out = Vec::new();
    for set in settings {
        let mut s = builtin_scene();
        for a in set {
            apply(&mut s.render, a).unwrap();
        }
        let frame = Frame::new(&s);
        let plan = Plan::for_frame(&frame);
        let batches = LightBatches {
            lights: frame.lights.len() as u32,
            record: LightRecord::Full,
            per_batch: 682,
            stride: 682 * 96,
            count: 1,
            storage: set.contains(&"light_buffer=storage"),
        };
        let cull = plan.culling(&frame);
        let device = deferred_phong::plan::DeviceLimits {
            shared_memory: 32768,
            loop_limit: 65_534,
        };
        for v in variants(&frame, &plan, &batches, cull.as_ref(), device) {
            let spirv = compile(v.file, &v.defines).unwrap_or_else(|e| panic!("{e}"));
            out.push((v.shader, spirv));
        }
        if frame.knobs.precision == Precision::F64 {
            assert!(
                out.iter()
                    .any(|(s, _)| matches!(s, Shader::LightingF64 | Shader::LightingCulled)),
                "{set:?}: an f64 lighting variant"
            );
        }
    }
    out
}

/// The pass a shader belongs to, and that pass's table.
fn table_of(shader: Shader) -> (&'static str, &'static [Binding]) {
    use deferred_phong::passes::{culling, gbuffer, lighting, lighting_culled, lighting_f64};
    match shader {
        Shader::GBufferVert | Shader::GBufferFrag => ("gbuffer", &gbuffer::BINDINGS),
        Shader::CullLevel1 | Shader::CullLevel2 => ("culling", &culling::BINDINGS),
        Shader::Lighting => ("lighting", &lighting::BINDINGS),
        Shader::LightingF64 => ("lighting f64", &lighting_f64::BINDINGS),
        Shader::LightingCulled => ("lighting culled", &lighting_culled::BINDINGS),
    }
}

#[test]
fn every_variant_declares_exactly_its_pass_table() {
    let mut used: BTreeMap<(&str, u32), bool> = BTreeMap::new();
    let variants = all_variants();
    let shaders: std::collections::BTreeSet<String> =
        variants.iter().map(|(s, _)| format!("{s:?}")).collect();
    assert_eq!(shaders.len(), 7, "every shader is among them: {shaders:?}");
    for (shader, spirv) in variants {
        let (pass, table) = table_of(shader);
        // Numbers are unique within a table.
        for (i, b) in table.iter().enumerate() {
            assert!(
                table[..i].iter().all(|o| o.number != b.number),
                "{shader:?}: binding {} twice",
                b.number
            );
        }
        for (number, (kind, name)) in reflect(spirv) {
            let entry = table
                .iter()
                .find(|b| b.number == number)
                .unwrap_or_else(|| panic!("{shader:?} declares binding {number} ({name}), which its pass's table does not"));
            let table_kind = match entry.kind {
                vk::DescriptorType::UNIFORM_BUFFER_DYNAMIC => vk::DescriptorType::UNIFORM_BUFFER,
                k => k,
            };
            assert_eq!(
                table_kind, kind,
                "{shader:?} binding {number} ({name}): the table says {:?}",
                entry.kind
            );
            assert_eq!(
                entry.name, name,
                "{shader:?} binding {number}: GLSL names it {name}, the table {}",
                entry.name
            );
            used.insert((pass, number), true);
        }
    }
    for shader in [
        Shader::GBufferVert,
        Shader::CullLevel1,
        Shader::Lighting,
        Shader::LightingF64,
        Shader::LightingCulled,
    ] {
        let (pass, table) = table_of(shader);
        for b in table {
            assert!(
                used.contains_key(&(pass, b.number)),
                "{pass} binding {} ({}) is in the table but no shader variant declares it",
                b.number,
                b.name
            );
        }
    }
}
