//! The Rust `#[repr(C)]` twins in src/gpu_types.rs against the layout glslang actually gave the
//! GLSL structs: member offsets and array strides read back from the compiled SPIR-V.

use std::collections::HashMap;
use std::mem::{offset_of, size_of};

use deferred_phong::gpu_types::*;
use deferred_phong::vk::shader::compile;

/// Member offsets per struct name, and array strides per element struct name.
struct Layout {
    offsets: HashMap<String, Vec<(u32, u32)>>,
    strides: HashMap<String, u32>,
}

fn reflect(spirv: &[u32]) -> Layout {
    let mut names: HashMap<u32, String> = HashMap::new();
    let mut member_offsets: HashMap<u32, Vec<(u32, u32)>> = HashMap::new();
    let mut array_stride: HashMap<u32, u32> = HashMap::new();
    let mut array_elem: HashMap<u32, u32> = HashMap::new();
    let mut i = 5; // skip the header
    while i < spirv.len() {
        let (count, op) = ((spirv[i] >> 16) as usize, spirv[i] & 0xffff);
        let w = &spirv[i..i + count];
        match op {
            5 => {
                // OpName: target, literal string
                let bytes: Vec<u8> = w[2..].iter().flat_map(|x| x.to_le_bytes()).collect();
                let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
                names.insert(w[1], String::from_utf8_lossy(&bytes[..end]).into_owned());
            }
            72 if w[3] == 35 => member_offsets.entry(w[1]).or_default().push((w[2], w[4])), // Offset
            71 if w[2] == 6 => {
                array_stride.insert(w[1], w[3]); // ArrayStride
            }
            28 | 29 => {
                array_elem.insert(w[1], w[2]); // OpTypeArray / OpTypeRuntimeArray: result, element
            }
            _ => {}
        }
        i += count.max(1);
    }
    let mut offsets = HashMap::new();
    for (id, mut members) in member_offsets {
        members.sort();
        if let Some(n) = names.get(&id) {
            offsets.insert(n.clone(), members);
        }
    }
    let mut strides = HashMap::new();
    for (arr, stride) in array_stride {
        if let Some(n) = array_elem.get(&arr).and_then(|e| names.get(e)) {
            strides.insert(n.clone(), stride);
        }
    }
    Layout { offsets, strides }
}

fn shader(file: &str) -> Layout {
    let mut defs = glsl_defines();
    defs.push(("LINEAR_INTERPOLATION".into(), "0".into()));
    defs.push(("SPECULAR_BLINN".into(), "1".into()));
    defs.push(("LIGHTS_PER_BATCH".into(), "8".into()));
    // No optimization would strip names; debug info keeps them (set in shader.rs).
    reflect(&compile(file, &defs).unwrap_or_else(|e| panic!("{e}")))
}

fn offsets(l: &Layout, name: &str) -> Vec<u32> {
    l.offsets
        .get(name)
        .unwrap_or_else(|| panic!("no struct {name} in SPIR-V"))
        .iter()
        .map(|m| m.1)
        .collect()
}

#[test]
fn light_and_material_match_lighting_comp() {
    let l = shader("lighting.comp");
    assert_eq!(
        offsets(&l, "Light"),
        vec![
            offset_of!(GpuLight, position_type) as u32,
            offset_of!(GpuLight, direction_cos) as u32,
            offset_of!(GpuLight, ambient_exponent) as u32,
            offset_of!(GpuLight, diffuse_a) as u32,
            offset_of!(GpuLight, specular_b) as u32,
            offset_of!(GpuLight, c_pad) as u32,
        ]
    );
    assert_eq!(l.strides["Light"], size_of::<GpuLight>() as u32);
    assert_eq!(
        offsets(&l, "Material"),
        vec![
            0,
            offset_of!(GpuMaterial, kd) as u32,
            offset_of!(GpuMaterial, ks_shininess) as u32
        ]
    );
    assert_eq!(l.strides["Material"], size_of::<GpuMaterial>() as u32);
    assert_eq!(
        offsets(&l, "Frame"),
        vec![
            0,
            offset_of!(GpuFrame, background) as u32,
            offset_of!(GpuFrame, counts) as u32
        ]
    );
}

#[test]
fn object_light_and_frame_match_gbuffer_vert() {
    let l = shader("gbuffer.vert");
    assert_eq!(
        offsets(&l, "Object"),
        vec![
            0,
            offset_of!(GpuObject, normal_matrix) as u32,
            offset_of!(GpuObject, info) as u32
        ]
    );
    assert_eq!(l.strides["Object"], size_of::<GpuObject>() as u32);
    assert_eq!(l.strides["Light"], size_of::<GpuLight>() as u32);
    assert_eq!(
        offsets(&l, "Frame"),
        vec![
            0,
            offset_of!(GpuFrame, background) as u32,
            offset_of!(GpuFrame, counts) as u32
        ]
    );
}
