// cull.comp: light culling with a certified bound. One workgroup per tile builds the list of
// lights its pixels evaluate, and the bound of what the dropped lights would have added.
//
// Glossary (docs/architecture.md, "Glossary", has the same words):
//   batch       LIGHTS_PER_BATCH consecutive lights, one uniform block (the brute-force pass
//               dispatches once per batch)
//   window      one of the LIGHT_WINDOWS batches a culled lighting dispatch binds
//   group       LIGHT_WINDOWS windows: one culled lighting dispatch (light_groups.glsl)
//   run         RUN (32) consecutive candidates of a list, with their merged bound (GpuRun);
//               one word of verdict bits
//   record      the Tile struct of one super tile, tile or slice (tiles[]): its list and
//               the sums of what it dropped
//   super tile  a level-1 tile (64x64 pixels; 128x128 clustered)
//   tile        a level-2 tile, CULL_TILE x CULL_TILE pixels: one workgroup here and in the
//               culled lighting
//   slice       one of a tile's SLICES depth ranges; a tile's slice is a cluster
//   node, leaf  the light hierarchy (gpu/tree.rs): a leaf is a run of the light buffer, a node
//               BRANCH consecutive nodes of the level below, with its bound and moments
//
// For a light and a tile (or cluster) whose lit surface points lie in the view-space box B,
// with normals in the box N and materials no brighter than k_a, k_d, k_s (per channel maxima
// over the tile, shininess at least the tile's smallest), the contribution at any pixel of the
// tile is at most (lighting.glsl's I term by term):
//
//   att(d_min) * spot_max * (k_a L_a + k_d lambert_max L_d + k_s spec_max L_s)
//
// lambert_max = min(1, max over B, N of n . (P - p) / d_min) bounds l.n (unit normals);
// spec_max bounds max(0, r.v)^alpha (or max(0, n.h)^alpha) from cones around the directions
// to the light, to the viewer and of the normals (specular_max): the specular term of a
// distant light is what kept most lights of a floor above a cutoff before it.
// d_min: distance from the light to B (att decreases with d since a, b, c >= 0, and so does a
// range window, which makes att exactly 0 from d_min >= R on: window_max); spot_max:
// (cos of the smallest angle between the spot axis and B's bounding sphere)^e, and exactly 0
// when the whole sphere lies outside the cone; a light with L_a = 0 that lies behind every
// surface of the tile (max over B, N of n . (P - p) < 0) contributes exactly 0 as well.
//
// Which lights may go (push constant `mode`):
//   CULL_EXACT   only those whose bound is exactly 0 (cone misses, beyond range, behind with
//                no ambient);
//   CULL_CUTOFF  also any whose own bound is below `limit` (the anchors' finite ranges);
//   CULL_BUDGET  the smallest bounds first, while their sum stays <= `limit`: the bounds are
//                binned by eighths of an octave below limit (a bin counts at its upper edge:
//                BINS_PER_OCTAVE, cull_shared.glsl), and every
//                bin is dropped whose cumulative sum fits.
// Directional lights are always kept; ambient lights are folded into frame.ambient.
//
// Two levels: level 1 culls all lights for super tiles (64x64 pixels tiled, 128x128 clustered:
// plan/culling.rs, cull_tiles), level 2 culls a
// parent's list for tiles (and, with SLICES > 1, depth slices of a tile: clusters). The dropped
// sums of level 2 include the parent's. A budget gives level 1 LEVEL1_SHARE of itself, level 2
// the rest; with FAR_FIELD, level 2 may also replace lights by its far-field expansion.
// With LIGHT_TREE, level 1 does nothing and level 2 finds a light cut of the hierarchy
// instead (cull_cut.glsl): a budget refines the node of largest cost first until the nodes
// left out fit TREE_SHARE of it (a far node joins the expansion through its moments,
// eq:far-group, its remainder eq:far-group-remainder); the lights of the leaves it opens are
// tested as above.
//
// No cap: a tile's list is allocated from one counter after counting. Where the list buffer is
// too small the tile is flagged TILE_OVERFLOW and keeps no list: its pixels evaluate the
// parent's list (or every light), so nothing is ever dropped silently; the host grows the
// buffer for the next frame.

#version 450
#extension GL_GOOGLE_include_directive : require

#include "common.glsl"
#include "cull_records.glsl"
#include "light_groups.glsl"
#include "lighting.glsl"
#include "far_field.glsl"

// WG invocations (host define: 256 at level 1, one per pixel at level 2, where many small
// tiles make the barriers' cost, which grows with the invocations, the larger part).
layout(local_size_x = WG) in;

layout(set = 0, binding = 5, std140) uniform FrameBlock { Frame frame; };
// bindings 0 and 1: positions and normals, stored as the G-buffer knobs say (gbuffer.glsl:
// the lighting pass decodes them with the same functions, so the boxes hold its inputs)
#define G_POSITION_BINDING 0
#define G_NORMAL_BINDING 1
#define G_IDS_BINDING 2
#define G_OBJECTS_BINDING 13
#include "gbuffer.glsl"
layout(set = 0, binding = 3, std430) readonly buffer Materials { Material materials[]; };
layout(set = 0, binding = 4, std430) readonly buffer Lights { Light lights[]; };
layout(set = 0, binding = 6, std430) buffer Tiles { Tile tiles[]; };
layout(set = 0, binding = 7, std430) buffer Lists { uint lists[]; };
// x: list entries allocated; y: bit 0, a tile overflowed; bits 1..: records whose hierarchy
// walk fell back to every light; z: far nodes, w: records that walked the hierarchy;
// counters_b.x: records cut short by the driver's loop limit (cull_shared.glsl, LOOP_LIMIT);
// y, z: the light cuts' nodes and opened leaves, summed over the records that took one; w:
// with the lab's LOOP_CANARY, invocations that passed more loops than their account;
// counters_c x, y, z: records whose cut failed for a full frontier, for too many opened
// leaves, for the loop limit (cull_cut.glsl, CUT_FULL ..); w: of the far nodes, those taken
// to third order
layout(set = 0, binding = 8, std430) buffer Counters {
    uvec4 counters;
    uvec4 counters_b;
    uvec4 counters_c;
};
// which slice each pixel belongs to (level 2 with SLICES > 1)
layout(set = 0, binding = 9, r32ui) uniform writeonly uimage2D cluster_image;
// The culled lighting's work: for each group of LIGHT_WINDOWS light batches (the lights one of
// its dispatches reads), the tiles whose lists hold a light of the group. Words 4g..4g+3: the
// indirect dispatch arguments of group g (x = tiles, y = z = 1); from word 4 * groups: group
// g's tile indices at 4 * groups + g * tiles_total.
layout(set = 0, binding = 10, std430) buffer Work { uint work[]; };
// Runs of RUN lights bounded together: of the light buffer (built by the host), and of the
// super tiles' lists (built by level 1, at list position / RUN: lists start at multiples of RUN).
layout(set = 0, binding = 11, std430) readonly buffer AllRuns { Run all_runs[]; };
layout(set = 0, binding = 12, std430) buffer ListRuns { Run list_runs[]; };
// Level 2 with FAR_FIELD: per level-2 record, its far-field expansion (far_field.glsl).
layout(set = 0, binding = 14, std430) writeonly buffer Far { vec4 far_records[]; };
// The light hierarchy (gpu/tree.rs): leaves are the light buffer's runs, roots last.
layout(set = 0, binding = 15, std430) readonly buffer Tree { Node nodes[]; };
// Level 2 with LIGHT_TREE: each workgroup's region for its walk (cull_shared.glsl).
layout(set = 0, binding = 16, std430) coherent buffer TreeScratch { uint tree_scratch[]; };

layout(push_constant) uniform Push {
    uint mode;          // CULL_EXACT, CULL_CUTOFF or CULL_BUDGET
    float limit;        // the cutoff, or this level's budget
    uint tile_px;       // tile side in pixels
    uint tiles_x;       // tiles per row at this level
    uint out_base;      // index of this level's first record in `tiles`
    uint parent_base;   // level 2: index of level 1's first record; level 1: ~0u
    uint parent_ratio;  // level 2: tiles per parent side
    uint parent_tiles_x;
    uint capacity;      // entries the list buffer holds
    uint tiles_total;   // level-2 tiles (not slices)
    float relative;     // light_error_relative (0: none): budget max(limit, relative * lower)
    uint roots_first;   // LIGHT_TREE: the hierarchy's first root node
    uint roots_count;
    uint row_base;      // level 2: the first row and column of tiles of this dispatch (the
    uint col_base;      // host's chunks)
} pc;


// The workgroup's shared memory and a tile's bounds (cull_shared.glsl), the per-light and
// per-run bounds (cull_bounds.glsl), the far field's remainders (cull_far.glsl), the lists'
// helpers (cull_lists.glsl), the tile's own phases (cull_tile.glsl: its pixels' boxes, the
// far field's extents, its budget), the hierarchy's light cut (cull_cut.glsl, the budget's
// descent; cull_hierarchy.glsl, the exact walk and the cut taken), then its light tests and
// record (cull_tests.glsl): one file per concern, in the order each needs the one before.
// main below is the recipe: per slice, bounds, limit, tests, records, the groups to hand on.
#include "light_bounds.glsl"
#include "far_bounds.glsl"
#include "cull_shared.glsl"
#include "cull_bounds.glsl"
#include "cull_far.glsl"
#include "cull_lists.glsl"
#include "cull_tile.glsl"
#include "cull_cut.glsl"
#include "cull_hierarchy.glsl"
#include "cull_tests.glsl"

void main() {
    uint tid = gl_LocalInvocationIndex;
    uvec2 tile = gl_WorkGroupID.xy + uvec2(pc.col_base, pc.row_base);
    uvec2 origin = tile * pc.tile_px;
    uint pixels = pc.tile_px * pc.tile_px;

#if PIXEL_CUT && CULL_LEVEL == 2
    return;   // each pixel walks the hierarchy itself (pixel_cut.glsl): no tile records
#endif
    start_tile(tid);
    g_loops = 0u;
#if LIGHT_TREE && CULL_LEVEL == 2
    g_scratch = (gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x) * scratch_words();
#endif
#if LIGHT_TREE && CULL_LEVEL == 1
    // With the hierarchy, level 2 walks it over every light: level 1 only starts the work,
    // and its records say "every light" (which is what a level-2 tile falls back to).
    if (tid == 0u) {
        Tile e;
        e.list = uvec4(0u, 0u, TILE_OVERFLOW, frame.counts.x);
        e.box_min = vec4(0.0);
        e.box_max = vec4(0.0);
        e.dropped_a = vec4(0.0);
        e.dropped_d = vec4(0.0);
        e.dropped_s = vec4(0.0);
        tiles[pc.out_base + tile.y * pc.tiles_x + tile.x] = e;
    }
    return;
#endif

    // The depth range of the tile's lit points (slices divide it; one slice's is its box's).
    float zmin = 0.0, zmax = 0.0;
#if SLICES > 1
    depth_range(origin, pixels, tid, zmin, zmax);
#endif
    // Per slice: the boxes of points and normals, and the brightest material.
    reduce_boxes(origin, pixels, tid, zmin, zmax);

#if SLICES == 1
    // One slice: its box gives the depth range (view space looks down -z).
    zmin = -unkey(s_red[5]);
    zmax = -unkey(s_red[2]);
#endif
    uint tile_index = tile.y * pc.tiles_x + tile.x;
    // The candidates: every light (level 1), or the parent's list.
    // (zero where there is no parent: level 1, and level 2 with the hierarchy, whose records
    // read no field of it)
    Tile parent;
    parent.list = uvec4(0u, 0u, TILE_OVERFLOW, 0u);
    parent.box_min = vec4(0.0);
    parent.box_max = vec4(0.0);
    parent.dropped_a = vec4(0.0);
    parent.dropped_d = vec4(0.0);
    parent.dropped_s = vec4(0.0);
    bool all_lights = true;
    if (pc.parent_base != ~0u && LIGHT_TREE == 0) {
        uvec2 pt = tile / pc.parent_ratio;
        parent = tiles[pc.parent_base + pt.y * pc.parent_tiles_x + pt.x];
        all_lights = (parent.list.z & TILE_OVERFLOW) != 0u;
    }
    uint candidates = all_lights ? frame.counts.x : parent.list.y;
    g_source = all_lights ? FROM_ALL : FROM_PARENT;
    g_first = all_lights ? 0u : parent.list.x;

    for (uint slice = 0u; slice < SLICES; ++slice) {
        g_loops += LOOP_SLICE;   // this slice's loops of fixed length (cull_shared.glsl)
        uint b = slice * FIELDS;
        Bounds t = slice_bounds(slice, origin);
        uint lit = s_red[b + 21u];
        uint out_index = pc.out_base + tile_index * SLICES + slice;
        vec3 pa = vec3(0.0), pd = vec3(0.0), ps = vec3(0.0);
        if (!all_lights && pc.parent_base != ~0u) {
            pa = parent.dropped_a.rgb;
            pd = parent.dropped_d.rgb;
            ps = parent.dropped_s.rgb;
        }
        if (lit == 0u) {
            if (tid == 0u) {
                Tile e;
                e.list = uvec4(0u, 0u, TILE_EMPTY, 0u);
                e.box_min = vec4(0.0, 0.0, 0.0, zmin);
                e.box_max = vec4(0.0, 0.0, 0.0, zmax);
                e.dropped_a = vec4(pa, 0.0);
                e.dropped_d = vec4(pd, 0.0);
                e.dropped_s = vec4(ps, 0.0);
                tiles[out_index] = e;
#if FAR_FIELD && CULL_LEVEL == 2
                far_records[(out_index - pc.out_base) * FAR_VEC4S] = vec4(0.0);
                far_records[(out_index - pc.out_base + 1u) * FAR_VEC4S - 1u] = vec4(0.0);
#endif
            }
            barrier();
            continue;
        }
#if FAR_FIELD && CULL_LEVEL == 2
        // For the far field's remainder: the extents of this slice's pixels around c.
        far_extents(t, slice, origin, pixels, tid, zmin, zmax);
#endif
        uint tree_nodes = 0u;   // far nodes the hierarchy's cut took
#if LIGHT_TREE && CULL_LEVEL == 2
        // The hierarchy's cut: what it leaves out, and the leaves' lights as candidates.
        tree_nodes = cut_hierarchy(t, tid, pa, pd, ps, candidates);
#endif
        // This level's share of the budget, and the tiles' certified lower bound (relative
        // budgets).
        float lower;
        float limit = tile_limit(t, tid, candidates, parent, pa, pd, ps, lower);
        t.cubic_below = 0.125 * limit / float(max(candidates, 1u));

        // The tests: which candidates are kept and written to the tile's list
        // (cull_tests.glsl), with this invocation's part of what the rest could add.
        vec3 da = vec3(0.0), dd = vec3(0.0), ds = vec3(0.0);
        FarSum acc = far_sum_zero();   // the far lights' expansion terms (far field)
        FarK kacc = far_k_zero();      // and the K terms of those joining to third order
        uint my_far = 0u;
        vec3 sm = vec3(0.0);           // the specular midpoints of what it leaves out
        bool overflow;
        if (pc.mode == CULL_BUDGET) {
            overflow = budget_tests(tid, t, limit, candidates, da, dd, ds, acc, kacc, my_far,
                                    sm);
        } else {
            overflow = blockwise_tests(tid, t, limit, candidates, all_lights, parent.list.x,
                                       da, dd, ds);
        }
        write_record(tid, out_index, overflow, candidates, t, zmin, zmax, da, dd, ds, pa, pd,
                     ps, lower);
#if FAR_FIELD && CULL_LEVEL == 2
        write_far_record(tid, out_index, t, acc, kacc, my_far, tree_nodes, sm, candidates);
#endif
        // Level 2: the light groups the list the lighting will walk touches (this workgroup's
        // own list entries, written above, must be visible to it first).
        memoryBarrierBuffer();
        barrier();
        if (pc.parent_base != ~0u) {
            if (!overflow) {
                mark_groups(s_offset, s_kept, false);
            } else {
                mark_groups(parent.list.x, parent.list.y, all_lights);
            }
        }
        barrier();
    }
    if (pc.parent_base != ~0u) hand_to_groups(tid, tile_index);
#if defined(LOOP_CANARY) && LOOP_LIMIT > 0
    loop_canary();
#endif
}
