// lighting.comp: the deferred lighting pass. One invocation per pixel sums the contributions
// of one batch of lights (lighting.glsl) for the surface the G-buffer recorded there.
//
// Light data path: on lavapipe a uniform-buffer array indexed by the loop counter ran ~8x
// faster than a storage buffer (docs/PLATFORM.md), so lights arrive in batches of
// LIGHTS_PER_BATCH that fit maxUniformBufferRange, bound at a dynamic offset. The host
// dispatches once per batch: the first batch writes the output, later batches add to it.
//
// With CULLING (cull.comp ran first) each pixel evaluates only its tile's (or cluster's) list,
// read from storage buffers, in runs of pc.count list entries, one dispatch per run (llvmpipe
// ends any shader loop after 65,535 iterations in all, so no invocation may loop longer; runs
// past a tile's list return at once). The first run adds the folded ambient term and
// writes the certified bound of what culling dropped (k_a ΣA + k_d ΣD + k_s ΣS with its own
// material) and the number of lights it evaluated to bound_image. A tile whose list
// overflowed evaluates its parent's list, or every light.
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

#if CULLING
layout(set = 0, binding = 8, std430) readonly buffer Lights { Light lights[]; };
layout(set = 0, binding = 9, std430) readonly buffer Tiles { Tile tiles[]; };
layout(set = 0, binding = 10, std430) readonly buffer Lists { uint lists[]; };
layout(set = 0, binding = 11, r32ui) uniform readonly uimage2D cluster_image;
// rgb: certified bound of the dropped lights; a: lights evaluated
layout(set = 0, binding = 12, rgba32f) uniform writeonly image2D bound_image;
#endif

layout(push_constant) uniform Push {
    uint count;  // lights in this batch
    uint first;  // 1: write; 0: accumulate onto earlier batches
    uint run_start;     // culling: first list entry of this run
    uint tiles_x;       // culling: level-2 tiles per row
    uint tiles_base;    // culling: index of the first level-2 record
    uint parent_ratio;  // culling: level-2 tiles per level-1 side
    uint parent_tiles_x;
} pc;

#if CULLING
// The record whose list (and dropped sums) this workgroup's pixels use: their tile's (or
// cluster's), else, where that list overflowed, its super tile's (level-1 records come first).
Tile effective_tile(Tile t) {
    if ((t.list.z & TILE_OVERFLOW) == 0u) return t;
    uvec2 tile = gl_WorkGroupID.xy * TILE / CULL_TILE;
    return tiles[(tile.y / pc.parent_ratio) * pc.parent_tiles_x + tile.x / pc.parent_ratio];
}

// The lights a tile's pixels evaluate: its own list, else its parent's, else all of them.
void tile_list(Tile t, out uint first, out uint count, out bool all) {
    Tile e = effective_tile(t);
    first = e.list.x;
    count = e.list.y;
    all = (e.list.z & TILE_OVERFLOW) != 0u;
    if (all) count = frame.counts.x;
}
#endif

#if CULLING
shared uint s_slices;  // the slices this workgroup's pixels belong to, as bits
#endif

void main() {
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    bool inside = all(lessThan(uvec2(px), frame.counts.yz));
#if !CULLING
    if (!inside) {
        return;
    }
#endif
    uvec4 ids = inside ? imageLoad(g_ids, px) : uvec4(0u);
    bool lit = ids.x != 0u && ids.w == SHADING_PHONG;
#if CULLING
    // Whole workgroups take part in the loops below (the list loads are uniform per tile).
    uvec2 tile = gl_WorkGroupID.xy * TILE / CULL_TILE;
    uint base = pc.tiles_base + (tile.y * pc.tiles_x + tile.x) * SLICES;
    uint my_slice = 0u;
#if SLICES > 1
    if (lit) my_slice = imageLoad(cluster_image, px).x;
    // Only the slices some pixel of this workgroup is in (usually one or two of them).
    if (gl_LocalInvocationIndex == 0u) s_slices = 0u;
    barrier();
    if (lit) atomicOr(s_slices, 1u << my_slice);
    barrier();
    uint present = s_slices;
#else
    uint present = 1u;
#endif
    vec3 p = inside ? imageLoad(g_position, px).xyz : vec3(0.0);
    vec3 n = inside ? normalize_or_zero(imageLoad(g_normal, px).xyz) : vec3(0.0);
    vec3 v = normalize_or_zero(-p);
    Material m = materials[lit ? ids.z : 0u];
    uint begin = pc.run_start, end = pc.run_start + pc.count;
    vec3 sum = vec3(0.0);
    if (lit) {
        sum = pc.first == 1u ? m.ka.rgb * frame.ambient.rgb   // the ambient lights, folded
                             : imageLoad(out_hdr, px).rgb;     // earlier runs
    }
    uint evaluated = 0u;
    for (uint s = 0u; s < SLICES; ++s) {
        if ((present & (1u << s)) == 0u) continue;
        uint first, count;
        bool all;
        tile_list(tiles[base + s], first, count, all);
        bool mine = lit && my_slice == s;
        if (mine) evaluated = count;
        for (uint i = begin; i < min(count, end); ++i) {
            uint idx = all ? i : lists[first + i];
            Light L = lights[idx];
            if (mine && (!all || uint(L.position_type.w) != LIGHT_AMBIENT)) {
                sum += shade_light(L, m, p, n, v);
            }
        }
    }
    if (!inside || (pc.first == 0u && (!lit || evaluated <= begin))) {
        return;   // outside, or nothing of this pixel's list in this run
    }
    if (!lit) {
        vec3 c = ids.x == 0u ? frame.background.rgb : imageLoad(g_color, px).rgb;
        imageStore(out_hdr, px, vec4(saturate_f32(c), 1.0));
        imageStore(bound_image, px, vec4(0.0));
        return;
    }
    if (pc.first == 0u) {
        imageStore(out_hdr, px, vec4(saturate_f32(sum), 1.0));
        return;
    }
    Tile t = effective_tile(tiles[base + my_slice]);
    if ((t.list.z & TILE_OVERFLOW) != 0u) {   // every light was evaluated: nothing dropped
        t.dropped_a = vec4(0.0);
        t.dropped_d = vec4(0.0);
        t.dropped_s = vec4(0.0);
    }
    vec3 bound = m.ka.rgb * t.dropped_a.rgb + m.kd.rgb * t.dropped_d.rgb
               + m.ks_shininess.rgb * t.dropped_s.rgb;
    imageStore(bound_image, px, vec4(bound, float(evaluated)));
    imageStore(out_hdr, px, vec4(saturate_f32(sum), 1.0));
#else
    if (!lit) {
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
#endif
}
