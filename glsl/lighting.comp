// lighting.comp: the deferred lighting pass, brute force. One invocation per pixel sums the
// contributions of one batch of lights for the surface the G-buffer recorded there:
//
//   I(p) = sum over the batch's lights L of shade_light(L)       (docs/equations.md, "per-light
//                                                                  sum"; shade_light: lighting.glsl)
//
// On a CPU driver lights arrive in batches of LIGHTS_PER_BATCH that fit
// maxUniformBufferRange, bound at a dynamic offset (on lavapipe a uniform-buffer array indexed
// by the loop counter ran 2.4-8x faster than a storage buffer: docs/PLATFORM.md); on a GPU
// (LIGHTS_STORAGE) they are read from one storage buffer. The host dispatches once per batch:
// the first batch writes the output, later ones add to it.
//
// Pixels of flat and Gouraud objects were lit in the raster pass: their colour is copied from
// the G-buffer. Uncovered pixels get the background.
//
// Its siblings, each a variant the plan picks: lighting_f64.comp (precision = "f64": the
// surface and the lights in f64) and, in the many-lights part, lighting_culled.comp (each
// pixel evaluates only its tile's light list).

#version 450
#extension GL_GOOGLE_include_directive : require
// PRECISION (the `precision` knob, src/settings.rs): 32, or 16 (f16 arithmetic in
// shade_light, summed in f32).
#if PRECISION == 16
#extension GL_EXT_shader_explicit_arithmetic_types_float16 : require
#define LIGHT_REAL 16
#elif PRECISION == 64
#error "precision = f64 is lighting_f64.comp"
#endif

#include "common.glsl"
#include "lighting.glsl"

layout(local_size_x = TILE, local_size_y = TILE) in;

// binding 7: background colour, image size (the targets may be larger than the frame)
layout(set = 0, binding = 7, std140) uniform FrameBlock { Frame frame; };
// bindings 0-3: the G-buffer written by the raster pass (0 and 1 per the positions and
// normals knobs; gbuffer.glsl declares 0-2 and decodes them, with the objects at 30 for each
// pixel's material and shading model)
#define G_POSITION_BINDING 0
#define G_NORMAL_BINDING 1
#define G_IDS_BINDING 2
#define G_OBJECTS_BINDING 30
#include "gbuffer.glsl"
layout(set = 0, binding = 3, rgba32f) uniform readonly image2D g_color;
// binding 4: the HDR result, accumulated across light batches (the `hdr` knob)
#if HDR_F16
layout(set = 0, binding = 4, rgba16f) uniform image2D out_hdr;
#else
layout(set = 0, binding = 4, rgba32f) uniform image2D out_hdr;
#endif
// binding 5: all materials, indexed by the G-buffer's material id
layout(set = 0, binding = 5, std430) readonly buffer Materials { Material materials[]; };
// Where the lights come from (the plan's choice per device, plan/batches.rs):
#ifndef LIGHTS_STORAGE
#define LIGHTS_STORAGE 0
#endif
#if LIGHTS_STORAGE
// binding 8: every light, in one storage buffer (a GPU's fast path); this dispatch's are
// lights[window_base, window_base + count)
layout(set = 0, binding = 8, std430) readonly buffer Lights { Light lights[]; };
#define BATCH_LIGHT(i) lights[pc.window_base + (i)]
#else
// binding 6: this batch of lights, a uniform buffer at a dynamic offset (a CPU driver's)
layout(set = 0, binding = 6, std140) uniform LightBatch { Light batch[LIGHTS_PER_BATCH]; };
#define BATCH_LIGHT(i) batch[i]
#endif

// The first three words of the pass's push constants (gpu::layout::LightingPush).
layout(push_constant) uniform Push {
    uint count;        // lights in this dispatch
    uint first;        // 1: write; 0: accumulate onto earlier dispatches
    uint window_base;  // the storage path: index of this dispatch's first light
} pc;

void main() {
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    if (!all(lessThan(uvec2(px), frame.counts.yz))) {
        return;   // the targets may be larger than the frame
    }
    uvec4 ids = load_ids(px);   // x: object + 1 (0: background), z: material, w: shading
    if (ids.x == 0u || ids.w != SHADING_PHONG) {
        // Background, or lit per vertex or per face in the raster pass: written once.
        if (pc.first == 1u) {
            vec3 c = ids.x == 0u ? frame.background.rgb : imageLoad(g_color, px).rgb;
            imageStore(out_hdr, px, output_value(c));
        }
        return;
    }
    vec3 sum = pc.first == 1u ? vec3(0) : imageLoad(out_hdr, px).rgb;
    rvec3 p = rvec3(load_position(px));                  // view space: the eye at the origin
    rvec3 n = normalize_or_zero(rvec3(load_normal(px)));
    rvec3 v = normalize_or_zero(-p);                     // towards the viewer
    Material m = materials[ids.z];
    for (uint i = 0u; i < pc.count; ++i) {
        sum += vec3(shade_light(BATCH_LIGHT(i), m, p, n, v));  // eq:light-sum
    }
    imageStore(out_hdr, px, output_value(sum));
}
