//! The Rust `#[repr(C)]` twins in src/gpu/layout.rs against the layout glslang actually gave the
//! GLSL structs: member offsets and array strides reflected from the compiled SPIR-V (spirq).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashMap;
use std::mem::{offset_of, size_of};

use deferred_phong::gpu::layout::*;
use deferred_phong::plan::defines::{cull_defines, shader_defines};
use deferred_phong::vk::shader::compile;
use spirq::prelude::*;
use spirq::ty::StructType;

/// Member offsets per struct name, and the array stride of arrays of each struct.
#[derive(Default)]
struct Layout {
    offsets: HashMap<String, Vec<usize>>,
    strides: HashMap<String, usize>,
}

impl Layout {
    fn walk(&mut self, ty: &Type) {
        match ty {
            Type::Struct(s) => self.add(s),
            Type::Array(a) => {
                if let (Type::Struct(s), Some(stride)) = (&*a.element_ty, a.stride) {
                    if let Some(n) = s.name() {
                        self.strides.insert(n.to_string(), stride);
                    }
                }
                self.walk(&a.element_ty);
            }
            _ => {}
        }
    }

    fn add(&mut self, s: &StructType) {
        if let Some(n) = s.name() {
            let offsets = s.members.iter().map(|m| m.offset.unwrap()).collect();
            self.offsets.insert(n.to_string(), offsets);
        }
        for m in &s.members {
            self.walk(&m.ty);
        }
    }
}

/// Reflect every descriptor's type in `file`, compiled with the defines the renderer uses.
fn shader(file: &str) -> Layout {
    shader_with(file, None)
}

/// [`shader`] with the culled lighting variant (`slices` depth slices per tile).
fn shader_with(file: &str, slices: Option<u32>) -> Layout {
    shader_planned(file, slices, &deferred_phong::plan::Plan::general())
}

/// [`shader_with`] under `plan`'s defines (the general plan has every feature in).
fn shader_planned(file: &str, slices: Option<u32>, plan: &deferred_phong::plan::Plan) -> Layout {
    let scene = deferred_phong::scene::builtin_scene();
    let frame = deferred_phong::frame::Frame::new(&scene);
    let mut defines = shader_defines(&frame, plan, 8, slices);
    if file == "cull.comp" {
        defines = cull_defines(
            &defines,
            2,
            slices.unwrap_or(1),
            deferred_phong::plan::DeviceLimits {
                shared_memory: 32768,
                loop_limit: 65_535,
            },
        );
    }
    // The lighting pass's variants are three files (plan::Shader::lighting).
    let file = match (file, slices) {
        ("lighting.comp", Some(_)) => "lighting_culled.comp",
        _ => file,
    };
    let spirv = compile(file, &defines).unwrap_or_else(|e| panic!("{e}"));
    let entry_points = ReflectConfig::new()
        .spv(spirv)
        .ref_all_rscs(true)
        .reflect()
        .unwrap();
    let mut layout = Layout::default();
    for ep in &entry_points {
        for var in &ep.vars {
            if let Variable::Descriptor { ty, .. } = var {
                layout.walk(ty);
            }
        }
    }
    layout
}

fn offsets(l: &Layout, name: &str) -> Vec<usize> {
    l.offsets
        .get(name)
        .unwrap_or_else(|| panic!("no struct {name} in SPIR-V: {:?}", l.offsets.keys()))
        .clone()
}

#[test]
fn light_and_material_match_lighting_comp() {
    let l = shader("lighting.comp");
    assert_eq!(
        offsets(&l, "Light"),
        vec![
            offset_of!(GpuLight, position_type),
            offset_of!(GpuLight, direction_cos),
            offset_of!(GpuLight, ambient_exponent),
            offset_of!(GpuLight, diffuse_a),
            offset_of!(GpuLight, specular_b),
            offset_of!(GpuLight, c_pad),
        ]
    );
    assert_eq!(l.strides["Light"], size_of::<GpuLight>());
    assert_eq!(
        offsets(&l, "Material"),
        vec![
            offset_of!(GpuMaterial, ka),
            offset_of!(GpuMaterial, kd),
            offset_of!(GpuMaterial, ks_shininess)
        ]
    );
    assert_eq!(l.strides["Material"], size_of::<GpuMaterial>());
    assert_eq!(offsets(&l, "Frame"), frame_offsets());
    // The objects the ids texel names (material and shading model per pixel).
    assert_eq!(offsets(&l, "Object"), object_offsets());
    assert_eq!(l.strides["Object"], size_of::<GpuObject>());
}

fn object_offsets() -> Vec<usize> {
    vec![
        offset_of!(GpuObject, model_view),
        offset_of!(GpuObject, normal_matrix),
        offset_of!(GpuObject, info),
    ]
}

/// The compact record (plans without spot lights) in every shader that reads lights.
#[test]
fn compact_light_matches_every_shader_that_reads_lights() {
    let mut plan = deferred_phong::plan::Plan::general();
    plan.lights.spot = false;
    plan.compact_lights = true;
    for (file, slices) in [
        ("lighting.comp", None),
        ("lighting.comp", Some(4)),
        ("gbuffer.vert", None),
        ("cull.comp", Some(1)),
    ] {
        let l = shader_planned(file, slices, &plan);
        assert_eq!(l.strides["Light"], size_of::<GpuLightCompact>(), "{file}");
        if l.offsets.contains_key("Light") {
            assert_eq!(
                offsets(&l, "Light"),
                vec![
                    offset_of!(GpuLightCompact, position_type),
                    offset_of!(GpuLightCompact, ambient_c),
                    offset_of!(GpuLightCompact, diffuse_a),
                    offset_of!(GpuLightCompact, specular_b),
                ],
                "{file}"
            );
        }
    }
}

#[test]
fn object_light_and_frame_match_gbuffer_vert() {
    let l = shader("gbuffer.vert");
    assert_eq!(
        offsets(&l, "Object"),
        vec![
            offset_of!(GpuObject, model_view),
            offset_of!(GpuObject, normal_matrix),
            offset_of!(GpuObject, info)
        ]
    );
    assert_eq!(l.strides["Object"], size_of::<GpuObject>());
    assert_eq!(l.strides["Light"], size_of::<GpuLight>());
    assert_eq!(offsets(&l, "Frame"), frame_offsets());
}

fn frame_offsets() -> Vec<usize> {
    vec![
        offset_of!(GpuFrame, projection),
        offset_of!(GpuFrame, background),
        offset_of!(GpuFrame, counts),
        offset_of!(GpuFrame, ambient),
        offset_of!(GpuFrame, unproject),
    ]
}

fn tile_offsets() -> Vec<usize> {
    vec![
        offset_of!(GpuTile, list),
        offset_of!(GpuTile, box_min),
        offset_of!(GpuTile, box_max),
        offset_of!(GpuTile, dropped_a),
        offset_of!(GpuTile, dropped_d),
        offset_of!(GpuTile, dropped_s),
    ]
}

#[test]
fn tile_light_and_frame_match_cull_comp_and_culled_lighting() {
    for l in [
        shader_with("cull.comp", Some(4)),
        shader_with("lighting.comp", Some(4)),
    ] {
        assert_eq!(offsets(&l, "Tile"), tile_offsets());
        assert_eq!(l.strides["Tile"], size_of::<GpuTile>());
        assert_eq!(l.strides["Light"], size_of::<GpuLight>());
        assert_eq!(offsets(&l, "Frame"), frame_offsets());
    }
}

#[test]
fn run_matches_cull_comp() {
    let l = shader_with("cull.comp", Some(1));
    assert_eq!(
        offsets(&l, "Run"),
        vec![
            offset_of!(GpuRun, box_min),
            offset_of!(GpuRun, box_max_la),
            offset_of!(GpuRun, att_ld),
            offset_of!(GpuRun, sum_a_ls),
            offset_of!(GpuRun, sum_d_cos),
            offset_of!(GpuRun, sum_s),
            offset_of!(GpuRun, spot_axis_spread),
            offset_of!(GpuRun, range_pad),
        ]
    );
    assert_eq!(l.strides["Run"], size_of::<GpuRun>());
}

/// The light hierarchy's nodes and the per-pixel cut's walks against the variant that reads
/// both: the culled lighting with `pixel_cut` (its `Node` is cull_records.glsl's, which the
/// culling pass shares).
#[test]
fn node_and_pixel_walk_match_the_per_pixel_cut() {
    use deferred_phong::gpu::layout::LightRecord;
    use deferred_phong::plan::{variants, LightBatches, Plan, Shader};
    let mut s = deferred_phong::scene::builtin_scene();
    for a in [
        "culling=tiled",
        "light_error=0.001",
        "light_tree=true",
        "pixel_cut=true",
    ] {
        deferred_phong::settings::apply(&mut s.render, a).unwrap();
    }
    let frame = deferred_phong::frame::Frame::new(&s);
    let plan = Plan::for_frame(&frame);
    let batches = LightBatches {
        lights: frame.lights.len() as u32,
        record: LightRecord::Full,
        per_batch: 682,
        stride: 682 * 96,
        count: 1,
        storage: false,
    };
    let cull = plan.culling(&frame);
    assert!(
        cull.is_some_and(|c| c.pixel_cut),
        "the frame takes the per-pixel cut"
    );
    let device = deferred_phong::plan::DeviceLimits {
        shared_memory: 32768,
        loop_limit: 65_534,
    };
    let v = variants(&frame, &plan, &batches, cull.as_ref(), device)
        .into_iter()
        .find(|v| v.shader == Shader::LightingCulled)
        .expect("a culled lighting variant");
    let spirv = compile(v.file, &v.defines).unwrap_or_else(|e| panic!("{e}"));
    let mut l = Layout::default();
    for ep in &ReflectConfig::new()
        .spv(spirv)
        .ref_all_rscs(true)
        .reflect()
        .unwrap()
    {
        for var in &ep.vars {
            if let Variable::Descriptor { ty, .. } = var {
                l.walk(ty);
            }
        }
    }
    assert_eq!(
        offsets(&l, "Node"),
        vec![
            offset_of!(GpuNode, run),
            offset_of!(GpuNode, centre_flags),
            offset_of!(GpuNode, att),
            offset_of!(GpuNode, links),
            offset_of!(GpuNode, s1),
            offset_of!(GpuNode, m2),
            offset_of!(GpuNode, abs),
            offset_of!(GpuNode, m3),
            offset_of!(GpuNode, obb),
            offset_of!(GpuNode, walk),
        ]
    );
    assert_eq!(l.strides["Node"], size_of::<GpuNode>());
    assert_eq!(
        offsets(&l, "PixelWalk"),
        vec![
            offset_of!(GpuPixelWalk, sum_spent),
            offset_of!(GpuPixelWalk, bound_pending),
            offset_of!(GpuPixelWalk, state),
        ]
    );
    assert_eq!(l.strides["PixelWalk"], size_of::<GpuPixelWalk>());
}
