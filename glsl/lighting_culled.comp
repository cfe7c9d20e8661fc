// lighting_culled.comp: the deferred lighting pass after light culling (cull.comp ran
// first). The same sum as lighting.comp, but each pixel evaluates only the lights of its
// tile's (or cluster's) list, adds the far field's expansion where the
// tile replaced far lights by it (far_field.glsl), and writes the certified bound of what
// culling dropped (k_a ΣA + k_d ΣD + k_s ΣS with its own material) and the
// number of lights it evaluated to bound_image. Part of the many-lights machinery
// (docs/many-lights.md); lighting.comp is the brute-force pass it refines.
//
// Words used here (docs/architecture.md, "Glossary"): a *batch* is LIGHTS_PER_BATCH
// consecutive lights in one uniform block; a *window* is one of the LIGHT_WINDOWS batches a
// dispatch binds at dynamic offsets; a *group* is those LIGHT_WINDOWS windows, one dispatch;
// a *tile* is the CULL_TILE x CULL_TILE pixels of one workgroup, its *super tile* the level-1
// tile around it; a *slice* is a depth range of a tile (clustered culling, SLICES > 1), a
// *record* the Tile struct of one tile or slice.
//
// Light data path (the uniform-window path; docs/PLATFORM.md): the list holds light indices
// in increasing order (cull.comp writes them so), and the lights come from uniform buffers,
// one named block per window, each window's loop reading its own block at an index loaded
// from the list (as fast as the brute-force batches on lavapipe, 2.4x faster than a storage
// buffer). A binary search finds where the group's lights begin in a list. The first
// dispatch runs over every tile; each later one is indirect, over just the tiles culling
// found to have lights in its group (cull.comp's Work): the lights are in spatial order
// (upload.rs), so a tile's list touches a few groups, and on lavapipe even an empty
// full-screen dispatch costs ~30 ms at 640x360. (Groups also keep every invocation well below
// llvmpipe's 65,535 loop iterations.) The first dispatch adds the folded ambient term. A tile
// whose list overflowed evaluates its parent's list, or every light.
//
// PRECISION 64: the surface is rebuilt in f64 (surface64.glsl) and the lights read from
// lights64; vertex-lit pixels keep their f32 colour (culling lists cover Phong pixels only).

#version 450
#extension GL_GOOGLE_include_directive : require
// PRECISION (the `precision` knob, src/settings.rs): 32, 64 (f64 surfaces and lighting,
// surface64.glsl) or 16 (f16 arithmetic in shade_light, summed in f32).
#if PRECISION == 64
#extension GL_ARB_gpu_shader_fp64 : require
#define LIGHT_REAL 64
#elif PRECISION == 16
#extension GL_EXT_shader_explicit_arithmetic_types_float16 : require
#define LIGHT_REAL 16
#endif

#include "common.glsl"
#include "cull_records.glsl"
#include "lighting.glsl"
#include "light_groups.glsl"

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
// binding 4: the HDR result, accumulated across light groups (the `hdr` knob)
#if HDR_F16
layout(set = 0, binding = 4, rgba16f) uniform image2D out_hdr;
#else
layout(set = 0, binding = 4, rgba32f) uniform image2D out_hdr;
#endif
// binding 5: all materials, indexed by the G-buffer's material id
layout(set = 0, binding = 5, std430) readonly buffer Materials { Material materials[]; };
// binding 6: window 0 of this dispatch's lights (dynamic offset into the light buffer)
layout(set = 0, binding = 6, std140) uniform LightBatch { Light batch[LIGHTS_PER_BATCH]; };

#if PRECISION == 64
// bindings 25-29: the scene in f64; the light loops read lights64 instead of the windows
#include "surface64.glsl"
#define acc3 dvec3
#else
#define acc3 vec3
#endif

layout(set = 0, binding = 9, std430) readonly buffer Tiles { Tile tiles[]; };
layout(set = 0, binding = 10, std430) readonly buffer Lists { uint lists[]; };
layout(set = 0, binding = 11, r32ui) uniform readonly uimage2D cluster_image;
// rgb: certified bound of the dropped lights; a: lights evaluated
layout(set = 0, binding = 12, rgba32f) uniform writeonly image2D bound_image;
// bindings 13-23: windows 1 to 11 (dynamic offsets into the light buffer). One named block
// each: a loop indexing an array of blocks switched buffers inside the loop, and ran at
// storage-buffer speed on lavapipe.
#if LIGHT_WINDOWS != 12
#error "WINDOW and WALK below name 12 windows"
#endif
#define WINDOW(K, B) \
    layout(set = 0, binding = B, std140) uniform LightWindow##K { Light window##K[LIGHTS_PER_BATCH]; };
WINDOW(1, 13) WINDOW(2, 14) WINDOW(3, 15) WINDOW(4, 16) WINDOW(5, 17) WINDOW(6, 18)
WINDOW(7, 19) WINDOW(8, 20) WINDOW(9, 21) WINDOW(10, 22) WINDOW(11, 23)
// binding 24: per light group, the tiles whose lists touch it (cull.comp's Work)
layout(set = 0, binding = 24, std430) readonly buffer Work { uint work[]; };
// binding 31: per level-2 record, the far field's expansion (far_field.glsl)
layout(set = 0, binding = 31, std430) readonly buffer Far { vec4 far_records[]; };
#include "far_field.glsl"

layout(push_constant) uniform Push {
    uint count;         // the brute-force pass's batch size; here 1: sum the lights evaluated
                        // (binding 32; only a host's `auto` frame, which has no read-back)
    uint first;         // 1: the first dispatch (writes); 0: a later group (accumulates)
    uint window_base;   // index of this dispatch's first light (of its windows)
    uint tiles_x;       // level-2 tiles (workgroups of the first dispatch) per row
    uint tiles_base;    // index of the first level-2 record
    uint parent_ratio;  // level-2 tiles per level-1 side
    uint parent_tiles_x;
    uint tiles_total;   // level-2 tiles, the stride of the per-group tile lists
    float limit;        // PIXEL_CUT: each pixel's budget
    uint roots_first;   // PIXEL_CUT: the hierarchy's first root node, and its roots
    uint roots_count;
    uint walk_pass;     // PIXEL_CUT: which of the walk's dispatches this is (0: the first)
} pc;

#if PIXEL_CUT
#extension GL_KHR_shader_subgroup_vote : require
// The per-pixel cut (pixel_cut.glsl) reads the light hierarchy and every light (a storage
// buffer: the lights a walk reaches are not in one window), not the tiles' lists.
layout(set = 0, binding = 33, std430) readonly buffer Tree { Node nodes[]; };
layout(set = 0, binding = 34, std430) readonly buffer AllLights { Light all_lights[]; };
#include "light_bounds.glsl"
#include "far_bounds.glsl"
#include "pixel_cut.glsl"
// binding 35: each pixel's walk between dispatches (slot: tile-major, as the workgroups go);
// binding 36: the walk's dispatches, [k] the indirect arguments of dispatch k (written by the
// walks still going at the end of dispatch k - 1; zeroed by the host), and [0].x the pixels
// whose walk the last dispatch cut short (the host reads both after the frame).
layout(set = 0, binding = 35, std430) buffer PixelWalks { PixelWalk walks[]; };
layout(set = 0, binding = 36, std430) buffer WalkArgs { uvec4 walk_args[PIXEL_WALK_DISPATCHES]; };
#endif

#if TILE != CULL_TILE
#error "the culled lighting runs one workgroup per culling tile"
#endif

// The culling tile this workgroup lights: the first dispatch covers every tile, in a grid;
// a later one only the tiles culling listed for its light group, from a list.
uvec2 my_tile() {
    if (pc.first == 1u) return gl_WorkGroupID.xy;
    uint groups = light_groups_of(frame.counts.x);
    uint group = pc.window_base / LIGHTS_PER_GROUP;
    uint t = work[4u * groups + group * pc.tiles_total + gl_WorkGroupID.x];
    return uvec2(t % pc.tiles_x, t / pc.tiles_x);
}

// The record whose list (and dropped sums) this workgroup's pixels use: their tile's (or
// cluster's), else, where that list overflowed, its super tile's (level-1 records come first).
Tile effective_tile(Tile t, uvec2 tile) {
    if ((t.list.z & TILE_OVERFLOW) == 0u) return t;
    return tiles[(tile.y / pc.parent_ratio) * pc.parent_tiles_x + tile.x / pc.parent_ratio];
}

// The lights a tile's pixels evaluate: its own list, else its parent's, else all of them.
void tile_list(Tile t, uvec2 tile, out uint first, out uint count, out bool all) {
    Tile e = effective_tile(t, tile);
    first = e.list.x;
    count = e.list.y;
    all = (e.list.z & TILE_OVERFLOW) != 0u;
    if (all) count = frame.counts.x;
}

// The light index of list entry i (every light, in order, when the list overflowed).
uint entry(uint first, uint i, bool all) {
    return all ? i : lists[first + i];
}

// The first entry of a sorted list whose light index is >= value.
uint lower_bound(uint first, uint count, bool all, uint value) {
    if (all) return min(value, count);
    uint lo = 0u, hi = count;
    while (lo < hi) {
        uint mid = (lo + hi) / 2u;
        if (lists[first + mid] < value) {
            lo = mid + 1u;
        } else {
            hi = mid;
        }
    }
    return lo;
}
// A pixel this pass does not light (ids.x: object + 1, 0 for the background; else lit per
// vertex in the raster pass): its colour as it is, and no bound.
void write_unlit(ivec2 px, uvec4 ids) {
    vec3 c = ids.x == 0u ? frame.background.rgb : imageLoad(g_color, px).rgb;
    imageStore(out_hdr, px, output_value(c));
    imageStore(bound_image, px, vec4(0.0));
}

#if PIXEL_CUT
// One of the per-pixel cut's dispatches (pc.walk_pass: the first direct, over every tile; each
// later one indirect, run only where some walk went on past the one before): each lit pixel
// walks the hierarchy (pixel_cut.glsl) as far as one dispatch's loop passes go, keeps where it
// stopped in `walks` and asks for the next dispatch; the pixel is written in the dispatch its
// walk ends in, and the last one (PIXEL_WALK_DISPATCHES) drops what is left with its bound.
void pixel_main() {
    ivec2 px = ivec2(gl_WorkGroupID.xy * TILE + gl_LocalInvocationID.xy);
    if (!all(lessThan(uvec2(px), frame.counts.yz))) return;
    uint slot = (gl_WorkGroupID.y * pc.tiles_x + gl_WorkGroupID.x) * (TILE * TILE)
              + gl_LocalInvocationIndex;
    PixelWalk w;
    if (pc.walk_pass > 0u) {
        w = walks[slot];
        if (w.state.x == WALK_END) return;   // over in an earlier dispatch
    }
    uvec4 ids = load_ids(px);
    if (ids.x == 0u || ids.w != SHADING_PHONG) {   // background, or lit per vertex
        write_unlit(px, ids);
        walks[slot].state.x = WALK_END;
        return;
    }
    vec3 p = load_position(px);
    vec3 n = normalize_or_zero(load_normal(px));
    Material m = materials[ids.z];
    vec3 v = normalize_or_zero(-p);
    Bounds t = pixel_bounds(p, n, m);
    if (pc.walk_pass == 0u) w = pixel_walk_start(t, m.ka.rgb * frame.ambient.rgb);  // folded
    bool last = pc.walk_pass + 1u >= PIXEL_WALK_DISPATCHES;
    if (pixel_walk(p, n, v, m, t, pc.limit, last, w)) atomicAdd(walk_args[0].x, 1u);
    walks[slot] = w;
    if (w.state.x != WALK_END) {   // on in the next dispatch, over every tile
        uint next = pc.walk_pass + 1u;
        atomicMax(walk_args[next].x, pc.tiles_x);
        atomicMax(walk_args[next].y, (frame.counts.z + TILE - 1u) / TILE);
        atomicMax(walk_args[next].z, 1u);
        return;
    }
    vec3 bound = w.state.w != 0u ? vec3(F32_MAX) : w.bound_pending.rgb;
    imageStore(bound_image, px, vec4(bound, float(w.state.y + w.state.z)));
    imageStore(out_hdr, px, output_value(w.sum_spent.rgb));
}
#endif

shared uint s_slices;  // the slices this workgroup's pixels belong to, as bits
// binding 32: the lights this frame's lit pixels evaluated (x, y: the sum, low and high word;
// z: the pixels that evaluated any), from which `culling = "auto"` learns whether culling
// paid (renderer/many_lights.rs), on the `record` path too, where nothing else is read back
layout(set = 0, binding = 32, std430) buffer Evaluated { uvec4 evaluated_sum; };

void main() {
#if PIXEL_CUT
    // Every light through this pixel's own cut of the hierarchy (the culling pass lists no
    // tile for the light groups' dispatches).
    pixel_main();
    return;
#endif
    // Whole workgroups take part in the loops below (the list loads are uniform per tile).
    uvec2 tile = my_tile();
    uint base = pc.tiles_base + (tile.y * pc.tiles_x + tile.x) * SLICES;
    ivec2 px = ivec2(tile * TILE + gl_LocalInvocationID.xy);
    bool inside = all(lessThan(uvec2(px), frame.counts.yz));
    uvec4 ids = inside ? load_ids(px) : uvec4(0u);
    bool lit = ids.x != 0u && ids.w == SHADING_PHONG;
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
#if PRECISION == 64
    // Vertex-lit pixels keep their f32 colour here (culling lists cover Phong pixels only).
    rvec3 p = rvec3(0), n = rvec3(0);
    if (lit) {
        Surface64 s = surface64(ids, px);
        p = s.p;
        n = s.n;
    }
    MATERIAL_T m = materials64[lit ? ids.z : 0u];
#else
    rvec3 p = rvec3(inside ? load_position(px) : vec3(0.0));
    rvec3 n = inside ? normalize_or_zero(rvec3(load_normal(px))) : rvec3(0);
    MATERIAL_T m = materials[lit ? ids.z : 0u];
#endif
    rvec3 v = normalize_or_zero(-p);
    acc3 sum = acc3(0);
    if (lit) {
        sum = pc.first == 1u ? acc3(m.ka.rgb) * acc3(frame.ambient.rgb)  // ambient, folded
                             : acc3(imageLoad(out_hdr, px).rgb);         // earlier dispatches
    }
    uint evaluated = 0u;
    bool touched = false;   // some light of this pixel's list lies in this dispatch's windows
    for (uint s = 0u; s < SLICES; ++s) {
        if ((present & (1u << s)) == 0u) continue;
        uint first, count;
        bool all;
        tile_list(tiles[base + s], tile, first, count, all);
        bool mine = lit && my_slice == s;
        if (mine) evaluated = count;
        uint i = lower_bound(first, count, all, pc.window_base);
        // Window K holds lights window_base + K * LIGHTS_PER_BATCH onwards: walk the entries
        // below its end, reading each light from window K's own block (f64: from lights64).
#if PRECISION == 64
#define FETCH(BLOCK, idx, start) lights64[idx]
#else
#define FETCH(BLOCK, idx, start) BLOCK[idx - start]
#endif
#define WALK(K, BLOCK)                                                                      \
        {                                                                                   \
            uint start = pc.window_base + K * LIGHTS_PER_BATCH;                             \
            uint end = start + LIGHTS_PER_BATCH;                                            \
            for (; i < count; ++i) {                                                        \
                uint idx = entry(first, i, all);                                            \
                if (idx >= end) break;                                                      \
                LIGHT_T L = FETCH(BLOCK, idx, start);                                       \
                touched = touched || mine;                                                  \
                if (mine && (!all || uint(L.position_type.w) != LIGHT_AMBIENT)) {           \
                    sum += acc3(shade_light(L, m, p, n, v));                                /* eq:light-sum-culled */ \
                }                                                                           \
            }                                                                               \
        }
        WALK(0u, batch) WALK(1u, window1) WALK(2u, window2) WALK(3u, window3)
        WALK(4u, window4) WALK(5u, window5) WALK(6u, window6) WALK(7u, window7)
        WALK(8u, window8) WALK(9u, window9) WALK(10u, window10) WALK(11u, window11)
#undef WALK
#undef FETCH
    }
    if (pc.first == 1u && pc.count == 1u && lit && evaluated > 0u) {
        // A 64-bit sum: the adder whose add wrapped the low word carries into the high one.
        // Atomics per pixel, not a workgroup sum: a barrier anywhere in the shader makes
        // llvmpipe run every invocation as a coroutine (measured: 5% of this pass even where
        // the branch is not taken).
        uint before = atomicAdd(evaluated_sum.x, evaluated);
        if (before > 0xFFFFFFFFu - evaluated) atomicAdd(evaluated_sum.y, 1u);
        atomicAdd(evaluated_sum.z, 1u);
    }
    if (!inside || (pc.first == 0u && !touched)) {
        return;   // outside, or nothing of this pixel's list in this dispatch
    }
    if (!lit) {
        write_unlit(px, ids);
        return;
    }
    if (pc.first == 0u) {
        imageStore(out_hdr, px, output_value(vec3(sum)));
        return;
    }
    Tile t = effective_tile(tiles[base + my_slice], tile);
    if ((t.list.z & TILE_OVERFLOW) != 0u) {   // every light was evaluated: nothing dropped
        t.dropped_a = vec4(0.0);
        t.dropped_d = vec4(0.0);
        t.dropped_s = vec4(0.0);
    }
#if FAR_FIELD
    // The far field this tile's culling replaced lights by: k_d n . T(p) per channel, where
    // the tile kept its own list (an overflowed one evaluates its parent's, far lights
    // included). Its remainder is part of dropped_d.
    if ((tiles[base + my_slice].list.z & TILE_OVERFLOW) == 0u) {
        uint rec = (base - pc.tiles_base + my_slice) * FAR_VEC4S;
        vec4 head = far_records[rec];
        if (head.w > 0.0) {
            float C[3u * FAR_TERMS];
            for (uint k = 0u; k < 3u * FAR_TERMS; ++k) {
                C[k] = far_records[rec + 1u + k / 4u][k % 4u];
            }
            vec3 d = vec3(p) - head.xyz;
            vec3 nf = vec3(n);
            vec3 far = vec3(far_dot(C, 0u, d, nf), far_dot(C, FAR_TERMS, d, nf),
                            far_dot(C, 2u * FAR_TERMS, d, nf));
            sum += acc3(vec3(m.kd.rgb) * far);
        }
        // The specular parts of what it left out, at their midpoints (cull_lists.glsl,
        // verdict_order; dropped_s holds their half widths), and the rounding of their sum.
        vec4 spec = far_records[rec + FAR_VEC4S - 1u];
        sum += acc3(vec3(m.ks_shininess.rgb) * spec.rgb);
        t.dropped_s.rgb += spec.rgb * spec.w;
    }
#endif
    vec3 bound = vec3(m.ka.rgb) * t.dropped_a.rgb + vec3(m.kd.rgb) * t.dropped_d.rgb
               + vec3(m.ks_shininess.rgb) * t.dropped_s.rgb;
    imageStore(bound_image, px, vec4(bound, float(evaluated)));
    imageStore(out_hdr, px, output_value(vec3(sum)));
}
