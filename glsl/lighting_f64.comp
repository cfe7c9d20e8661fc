// lighting_f64.comp: the deferred lighting pass in f64 (precision = "f64"), brute force.
// The same sum as lighting.comp, with nothing rounded to f32: each pixel's
// surface point and normal are rebuilt in f64 from its triangle (surface64.glsl) instead of
// read from the f32 G-buffer, the lights and materials come from f64 storage buffers, and
// shade_light runs in double (lighting.glsl with LIGHT_REAL 64). Flat and Gouraud pixels are
// relit here too, at their three vertices' shade points, their colours interpolated as the
// raster pass would (so the whole image is f64 up to the final f32 store).
//
// The host still dispatches once per batch of LIGHTS_PER_BATCH lights (the first writes, later
// ones add); this batch's lights are lights64[window_base, window_base + count).

#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_ARB_gpu_shader_fp64 : require
#define LIGHT_REAL 64

#include "common.glsl"
#include "lighting.glsl"

layout(local_size_x = TILE, local_size_y = TILE) in;

// binding 7: background colour, image size (the targets may be larger than the frame)
layout(set = 0, binding = 7, std140) uniform FrameBlock { Frame frame; };
// bindings 0-2: the G-buffer written by the raster pass; only its ids (which triangle, which
// material, which shading) are read here (gbuffer.glsl, the objects at 30)
#define G_POSITION_BINDING 0
#define G_NORMAL_BINDING 1
#define G_IDS_BINDING 2
#define G_OBJECTS_BINDING 30
#include "gbuffer.glsl"
// binding 4: the HDR result, accumulated across light batches (the `hdr` knob)
#if HDR_F16
layout(set = 0, binding = 4, rgba16f) uniform image2D out_hdr;
#else
layout(set = 0, binding = 4, rgba32f) uniform image2D out_hdr;
#endif

// bindings 25-29: the scene in f64 (objects, vertices, indices, lights, materials)
#include "surface64.glsl"

// The first three words of the pass's push constants (gpu::layout::LightingPush).
layout(push_constant) uniform Push {
    uint count;        // lights in this batch
    uint first;        // 1: write; 0: accumulate onto earlier batches
    uint window_base;  // index of this batch's first light
} pc;

void main() {
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    if (!all(lessThan(uvec2(px), frame.counts.yz))) {
        return;   // the targets may be larger than the frame
    }
    uvec4 ids = load_ids(px);   // x: object + 1 (0: background), z: material, w: shading
    if (ids.x == 0u) {
        if (pc.first == 1u) {
            imageStore(out_hdr, px, output_value(frame.background.rgb));
        }
        return;
    }
    dvec3 sum = pc.first == 1u ? dvec3(0) : dvec3(imageLoad(out_hdr, px).rgb);
    Surface64 s = surface64(ids, px);
    Material64 m = materials64[ids.z];
    if (ids.w == SHADING_PHONG) {
        dvec3 v = normalize_or_zero(-s.p);
        for (uint i = 0u; i < pc.count; ++i) {
            sum += shade_light(lights64[pc.window_base + i], m, s.p, s.n, v);
        }
    } else {
        // Flat and Gouraud: the three vertex colours (this batch's share), interpolated.
        for (int j = 0; j < 3; ++j) {
            dvec3 pj = s.shade_point[j];
            dvec3 vj = normalize_or_zero(-pj);
            dvec3 cj = dvec3(0.0lf);
            for (uint i = 0u; i < pc.count; ++i) {
                cj += shade_light(lights64[pc.window_base + i], m, pj, s.vertex_normal[j], vj);
            }
            sum += s.weights[j] * cj;
        }
    }
    imageStore(out_hdr, px, output_value(vec3(sum)));
}
