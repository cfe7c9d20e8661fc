// lighting.comp: the deferred lighting pass. One invocation per pixel sums the contributions
// of one batch of lights (lighting.glsl) for the surface the G-buffer recorded there.
//
// Light data path: on lavapipe a uniform-buffer array indexed by the loop counter ran ~8x
// faster than a storage buffer (docs/PLATFORM.md), so lights arrive in batches of
// LIGHTS_PER_BATCH that fit maxUniformBufferRange, bound at a dynamic offset. The host
// dispatches once per batch: the first batch writes the output, later batches add to it.
//
// Pixels of flat and Gouraud objects were lit in the raster pass: their colour is copied from
// the G-buffer. Uncovered pixels get the background colour.

#version 450
#extension GL_GOOGLE_include_directive : require

#include "common.glsl"
#include "lighting.glsl"

layout(local_size_x = TILE, local_size_y = TILE) in;

// bindings 0-3: the G-buffer written by the raster pass
layout(set = 0, binding = 0, rgba32f) uniform readonly image2D g_position;
layout(set = 0, binding = 1, rgba32f) uniform readonly image2D g_normal;
layout(set = 0, binding = 2, rgba32ui) uniform readonly uimage2D g_ids;
layout(set = 0, binding = 3, rgba32f) uniform readonly image2D g_color;
// binding 4: the HDR result, accumulated across light batches
layout(set = 0, binding = 4, rgba32f) uniform image2D out_hdr;
// binding 5: all materials, indexed by the G-buffer's material id
layout(set = 0, binding = 5, std430) readonly buffer Materials { Material materials[]; };
// binding 6: this batch of lights (dynamic offset into the light buffer)
layout(set = 0, binding = 6, std140) uniform LightBatch { Light batch[LIGHTS_PER_BATCH]; };
// binding 7: background colour, image size (the targets may be larger than the frame)
layout(set = 0, binding = 7, std140) uniform FrameBlock { Frame frame; };

layout(push_constant) uniform Push {
    uint count;  // lights in this batch
    uint first;  // 1: write; 0: accumulate onto earlier batches
} pc;

void main() {
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(uvec2(px), frame.counts.yz))) {
        return;
    }
    uvec4 ids = imageLoad(g_ids, px);
    if (ids.x == 0u || ids.w != SHADING_PHONG) {
        if (pc.first == 1u) {
            vec3 c = ids.x == 0u ? frame.background.rgb : imageLoad(g_color, px).rgb;
            imageStore(out_hdr, px, vec4(saturate_f32(c), 1.0));
        }
        return;
    }
    vec3 p = imageLoad(g_position, px).xyz;
    vec3 n = normalize_or_zero(imageLoad(g_normal, px).xyz);
    vec3 v = normalize_or_zero(-p);
    Material m = materials[ids.z];
    vec3 sum = pc.first == 1u ? vec3(0.0) : imageLoad(out_hdr, px).rgb;
    for (uint i = 0u; i < pc.count; ++i) {
        sum += shade_light(batch[i], m, p, n, v);
    }
    imageStore(out_hdr, px, vec4(saturate_f32(sum), 1.0));
}
