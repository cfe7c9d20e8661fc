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
//                binned by powers of two of limit (a bin counts at its upper edge), and every
//                bin is dropped whose cumulative sum fits.
// Directional lights are always kept; ambient lights are folded into frame.ambient.
//
// Two levels: level 1 culls all lights for super tiles (64x64 pixels tiled, 128x128 clustered:
// plan/culling.rs, cull_tiles), level 2 culls a
// parent's list for tiles (and, with SLICES > 1, depth slices of a tile: clusters). The dropped
// sums of level 2 include the parent's. A budget gives level 1 LEVEL1_SHARE of itself, level 2
// the rest; with FAR_FIELD, level 2 may also replace lights by its far-field expansion.
// With LIGHT_TREE, level 1 does nothing and level 2 walks the light hierarchy instead
// (walk_tree): a far node joins the expansion through its moments (eq:far-group, its
// remainder eq:far-group-remainder), the lights of the leaves it opens are tested as above.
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
// walk fell back to every light; z: far nodes, w: records that walked the hierarchy
layout(set = 0, binding = 8, std430) buffer Counters { uvec4 counters; };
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
} pc;


// The workgroup's shared memory and a tile's bounds (cull_shared.glsl), the per-light and
// per-run bounds, the far field and hierarchy walk, the verdicts, and the tile's own phases
// (its pixels' boxes, the far field's extents, the hierarchy's cut): one file per concern, in
// the order each needs the one before.
#include "cull_shared.glsl"
#include "cull_bounds.glsl"
#include "cull_far.glsl"
#include "cull_lists.glsl"
#include "cull_tile.glsl"

void main() {
    uint tid = gl_LocalInvocationIndex;
    uvec2 tile = gl_WorkGroupID.xy;
    uvec2 origin = tile * pc.tile_px;
    uint pixels = pc.tile_px * pc.tile_px;

    start_tile(tid);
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
    Tile parent;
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
        uint b = slice * FIELDS;
        Bounds t = slice_bounds(slice);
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
#endif
            }
            barrier();
            continue;
        }
#if FAR_FIELD && CULL_LEVEL == 2
        // For the far field's remainder: the extents of this slice's pixels around c.
        far_extents(t, slice, origin, pixels, tid, zmin, zmax);
#endif
#if LIGHT_TREE && CULL_LEVEL == 2
        // The hierarchy's cut: what it leaves out, and the leaves' lights as candidates.
        uint tree_nodes = cut_hierarchy(t, tid, pa, pd, ps, candidates);
#endif
        // This level's share of the budget, and the tiles' certified lower bound (relative
        // budgets).
        float lower;
        float limit = tile_limit(t, tid, candidates, parent, pa, pd, ps, lower);

        // Pass A: count the kept lights (a budget bins the droppable ones below).
        // Each invocation counts its own kept lights; one shared atomic per invocation at the
        // end (shared atomics per light were a large part of the pass on lavapipe).
        uint my_kept = 0u;
        vec3 da = vec3(0.0), dd = vec3(0.0), ds = vec3(0.0);   // the dropped lights' bounds
        // Candidates go RUN at a time (run w: candidates w * RUN ..). Against a cutoff a whole
        // run is dropped at once where its brightest member's bound is below it (run_bound):
        // the same lights go as one by one, for one test instead of RUN, and the dropped bound
        // is that of the run's summed intensities; exactly, where the run adds exactly 0
        // (every member's cone misses, or all lie behind with no ambient term). Otherwise
        // every member gets its verdict.
        //
        // Cutoff and exact decide each light by its own bound, so pass A's verdicts are final:
        // invocation k takes the k-th block of runs, sums what it drops and counts what it
        // keeps, and pass B writes its kept entries after those of the blocks before it. The
        // verdicts travel in s_keep as bits where they fit (per_light; pass B only copies),
        // else s_keep marks the runs dropped whole (per_run) and pass B gives the other runs'
        // members their verdicts again. (Walking every candidate in chunks of 256 with a
        // barrier each cost 3.5 s of level 2 at 1M lights, against 0.2 s for the verdicts
        // once runs are dropped whole.) A budget bins its candidates in a loop of its own
        // below.
        bool blockwise = pc.mode != CULL_BUDGET;   // and runs are tested whole
        uint runs = (candidates + RUN - 1u) / RUN;
        bool per_light = blockwise && runs <= KEEP_WORDS;
        bool per_run = !per_light && blockwise && runs <= KEEP_WORDS * 32u;
        uint block = (runs + WG - 1u) / WG;
        if (per_run) {   // (per_light writes every word it uses)
            for (uint k = tid; k < (runs + 31u) / 32u; k += WG) s_keep[k] = 0u;
            barrier();
        }
        uint w0 = blockwise ? min(tid * block, runs) : 0u;
        uint w1 = blockwise ? min(w0 + block, runs) : 0u;
        for (uint w = w0; w < w1; ++w) {
            uint n = min(RUN, candidates - w * RUN);
            if (blockwise) {
                float one;
                vec3 A, D, S;
                // (an if, not ?: : selecting between the two buffers' struct types failed
                // glslang's optimizer)
                Run R;
                if (all_lights) {
                    R = all_runs[w];
                } else {
                    R = list_runs[parent.list.x / RUN + w];
                }
                // exact: only a run that adds exactly 0 (cones that miss, behind without ambient)
                bool ok = run_bound(R, t, one, A, D, S);
                if (ok && (pc.mode == CULL_CUTOFF ? one < limit : one == 0.0)) {
                    da += A;
                    dd += D;
                    ds += S;
                    if (per_light) s_keep[w] = 0u;
                    if (per_run) atomicOr(s_keep[w / 32u], 1u << (w % 32u));
                    continue;
                }
            }
            uint bits = 0u;
            for (uint j = 0u; j < n; ++j) {
                uint c = w * RUN + j;
                vec3 A, D, S;
                bool far;
                uint v = verdict(lights[candidate(c)], t, limit, A, D, S,
                                 far);
                if (v == VERDICT_KEEP) {
                    bits |= 1u << j;
                    my_kept += 1u;
                } else if (blockwise && v == VERDICT_DROP) {
                    da += A;
                    dd += D;
                    ds += S;
                } else if (v >= VERDICT_BIN) {
                    atomicAdd(s_bins[v - VERDICT_BIN], 1u);
                }
            }
            if (per_light) s_keep[w] = bits;
        }
        s_scan[tid] = my_kept;
        barrier();
        if (tid == 0u && blockwise) scan_and_allocate();
        barrier();
        bool overflow = blockwise && s_flags != 0u;

        // Pass B: write the kept lights, sum the dropped lights' bounds (unless pass A did).
        // Every list is sorted by light index (level 1 takes the lights in order; level 2 a
        // sorted parent list), which the culled lighting's uniform-buffer windows rely on.
        //
        // Blockwise: the scan of the blocks' kept counts (above) places each block's entries.
        if (blockwise && !overflow) {
            uint pos = s_offset + s_scan[tid];
            for (uint w = w0; w < w1; ++w) {
                uint n = min(RUN, candidates - w * RUN);
                uint bits = 0u;
                if (per_light) {
                    bits = s_keep[w];
                } else if (!per_run || (s_keep[w / 32u] & (1u << (w % 32u))) == 0u) {
                    for (uint j = 0u; j < n; ++j) {   // the same verdicts as in pass A
                        uint c = w * RUN + j;
                        vec3 A, D, S;
                        bool far;
                        uint v = verdict(lights[candidate(c)], t, limit,
                                         A, D, S, far);
                        if (v == VERDICT_KEEP) bits |= 1u << j;
                    }
                }
                while (bits != 0u) {
                    uint c = w * RUN + uint(findLSB(bits));
                    bits &= bits - 1u;
                    lists[pos++] = candidate(c);
                }
            }
        }
        // A budget. Pass A bins the candidates by what leaving each out would cost (its
        // bound, or with the far field its far-field cost where smaller), and the bins are
        // dropped from the smallest up while their summed upper edges fit the limit. To save
        // most of pass A's verdicts it first bins every SAMPLE-th candidate (counts scaled up)
        // aiming at 3/4 of the limit, and pass B then sums exactly what that choice leaves
        // out: where the sum exceeds the limit, both run again over every candidate, whose
        // exact counts make it fit by construction. So the certified bound never exceeds the
        // budget, and a sample only costs time when it misjudges.
        //
        // Pass B gives every candidate its verdict again (strided, so neighbouring
        // invocations read neighbouring lights), sums what it drops (and adds what joins the
        // far field to the expansion) and marks what it keeps in s_keep where the bits fit
        // (KEEP_WORDS * 32 candidates). Then each invocation counts the marks of its block of
        // words, a scan places the blocks, the list is allocated, and each invocation writes
        // its entries in candidate order (sorted, as the lighting's windows need). Where the
        // bits do not fit, invocations take blocks of candidates and ask for the verdicts a
        // third time as they write. (Chunks of WG candidates with a barrier each, and blocks
        // read by every invocation at once, both cost more on lavapipe.)
#if FAR_FIELD && CULL_LEVEL == 2
        FarSum acc = far_sum_zero();   // this invocation's far lights' expansion terms
        uint my_far = 0u;
#endif
        bool budget = !blockwise;
        bool bits_fit = candidates <= KEEP_WORDS * 32u;
        uint words = (candidates + 31u) / 32u;
        // blocks: of words (bits fit) or of candidates (else)
        uint units = bits_fit ? words : candidates;
        uint per = (units + WG - 1u) / WG;
        uint u0 = min(tid * per, units), u1 = min(u0 + per, units);
        uint my_kept_b = 0u;
        uint stride = candidates >= 16u * WG ? SAMPLE : 1u;
        for (uint attempt = 0u; budget && attempt < 2u; ++attempt) {
            for (uint k = tid; k < BINS; k += WG) s_bins[k] = 0u;
            barrier();
            for (uint c = tid * stride; c < candidates; c += WG * stride) {
                vec3 A, D, S;
                bool far;
                uint v = verdict(lights[candidate(c)], t, limit, A, D, S,
                                 far);
                if (v >= VERDICT_BIN) atomicAdd(s_bins[v - VERDICT_BIN], stride);
            }
            barrier();
            if (tid == 0u) {
                float target = stride > 1u ? 0.75 * limit : limit;
                float sum = 0.0;
                uint first_dropped = BINS;   // bins >= this index are dropped
                for (int k = int(BINS) - 1; k >= 0; --k) {
                    // 1 + 1e-5: log2's rounding may put a bound a hair above its bin's edge
                    float next = sum + float(s_bins[k]) * bin_edge(uint(k), limit) * (1.0 + 1e-5);
                    if (next > target) break;
                    sum = next;
                    first_dropped = uint(k);
                }
                s_drop_limit = first_dropped < BINS ? bin_edge(first_dropped, limit) : 0.0;
            }
            if (bits_fit) {
                for (uint k = tid; k < words; k += WG) s_keep[k] = 0u;
            }
            barrier();
            float drop_limit = s_drop_limit;
            da = vec3(0.0);
            dd = vec3(0.0);
            ds = vec3(0.0);
            my_kept_b = 0u;
#if FAR_FIELD && CULL_LEVEL == 2
            acc = far_sum_zero();
            my_far = 0u;
#endif
            uint first = bits_fit ? tid : u0, last = bits_fit ? candidates : u1;
            uint step = bits_fit ? WG : 1u;
            for (uint c = first; c < last; c += step) {
                uint idx = candidate(c);
                vec3 A, D, S;
                bool far;
                uint v = verdict(lights[idx], t, limit, A, D, S, far);
                bool dropped = left_out(v, limit, drop_limit);
                if (dropped) {
                    da += A;
                    dd += D;
                    ds += S;
#if FAR_FIELD && CULL_LEVEL == 2
                    if (far) {
                        far_sum_light(lights[idx], t.c, acc);
                        my_far += 1u;
                    }
#endif
                } else if (v != VERDICT_SKIP) {
                    my_kept_b += 1u;
                    if (bits_fit) atomicOr(s_keep[c / 32u], 1u << (c % 32u));
                }
            }
            if (stride == 1u) break;   // exact counts: the choice fits by construction
            // The exact sum of what the sampled choice leaves out (rounded up as the tile
            // record's is), against the limit.
            workgroup_sums(da, dd, ds, candidates, true);
            vec3 tot[3];
            for (uint k = 0u; k < 9u; ++k) tot[k / 3u][k % 3u] = s_total[k];
            bool fits = scalar_bound(tot[0], tot[1], tot[2], t) <= limit;
            barrier();
            if (fits) break;
            stride = 1u;
        }
        if (budget) {
            if (bits_fit) {
                my_kept_b = 0u;
                for (uint k = u0; k < u1; ++k) my_kept_b += uint(bitCount(s_keep[k]));
            }
            s_scan[tid] = my_kept_b;
        }
        barrier();
        if (budget && tid == 0u) scan_and_allocate();
        barrier();
        if (budget) overflow = s_flags != 0u;
#if FAR_FIELD && CULL_LEVEL == 2
        if (overflow) {   // the tile keeps no list of its own: nothing was left out of it
            acc = far_sum_zero();
            my_far = 0u;
        }
#endif
        if (budget && !overflow) {
            uint pos = s_offset + s_scan[tid];
            if (bits_fit) {
                for (uint k = u0; k < u1; ++k) {
                    uint bits = s_keep[k];
                    while (bits != 0u) {
                        uint c = k * 32u + uint(findLSB(bits));
                        bits &= bits - 1u;
                        lists[pos++] = candidate(c);
                    }
                }
            } else {
                float drop_limit = s_drop_limit;
                for (uint c = u0; c < u1; ++c) {
                    vec3 A, D, S;
                    bool far;
                    uint v = verdict(lights[candidate(c)], t, limit, A, D,
                                     S, far);
                    if (!left_out(v, limit, drop_limit) && v != VERDICT_SKIP) {
                        lists[pos++] = candidate(c);
                    }
                }
            }
        }
        // Level 1, cutoff or exact: the runs of this list, for level 2 (run_bound), once the
        // whole list is written.
        if (blockwise && pc.parent_base == ~0u) {
            memoryBarrierBuffer();
            barrier();
            if (!overflow) {
                for (uint r = tid; r * RUN < s_kept; r += WG) {
                    list_runs[s_offset / RUN + r] =
                        run_of(s_offset + r * RUN, min(RUN, s_kept - r * RUN));
                }
            }
        }
        // Sum the dropped bounds over the workgroup (upper bounds).
        workgroup_sums(da, dd, ds, candidates, true);
        vec3 total[3];
        for (uint k = 0u; k < 9u; ++k) total[k / 3u][k % 3u] = s_total[k];
        if (tid == 0u) {
            Tile r;
            r.list = uvec4(s_offset, overflow ? 0u : s_kept, overflow ? TILE_OVERFLOW : 0u,
                           candidates);
            r.box_min = vec4(t.bmin, zmin);
            r.box_max = vec4(t.bmax, zmax);
            // An overflowed tile keeps nothing of its own: only the parent's drops count.
            r.dropped_a = vec4(pa + (overflow ? vec3(0.0) : total[0]), 0.0);
            // (w: the certified lower bound of its pixels' values, for a relative budget)
            r.dropped_d = vec4(pd + (overflow ? vec3(0.0) : total[1]), lower);
            r.dropped_s = vec4(ps + (overflow ? vec3(0.0) : total[2]), 0.0);
            tiles[out_index] = r;
        }
#if FAR_FIELD && CULL_LEVEL == 2
        // The far field: the sum of the invocations' expansions (and the hierarchy's groups),
        // written with the expansion centre and the count of what it holds.
        if (tid == 0u) s_far_count = 0u;
        reduce_far(far_sum_result(acc));
#if LIGHT_TREE
        for (uint k = tid; k < 3u * FAR_TERMS; k += WG) s_far[k] += s_tree_far[k];
        if (tid == 0u) s_far_count = tree_nodes;
        barrier();
#endif
        atomicAdd(s_far_count, my_far);
        barrier();
        {
            uint rec = (out_index - pc.out_base) * FAR_VEC4S;
            for (uint k = tid; k < FAR_VEC4S; k += WG) {
                vec4 v = vec4(0.0);
                if (k == 0u) {
                    v = vec4(t.c, float(s_far_count));
                } else {
                    for (uint j = 0u; j < 4u; ++j) {
                        uint i = (k - 1u) * 4u + j;
                        if (i < 3u * FAR_TERMS) v[j] = s_far[i];
                    }
                }
                far_records[rec + k] = v;
            }
        }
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
    // Level 2: hand this tile to the lighting dispatch of every group it touches.
    if (pc.parent_base != ~0u) {
        uint groups = light_groups();
        uint base = 4u * groups;
        for (uint g = tid; g < groups; g += WG) {
            if ((s_groups[g / 32u] & (1u << (g % 32u))) != 0u) {
                uint slot = atomicAdd(work[4u * g], 1u);
                work[base + g * pc.tiles_total + slot] = tile_index;
            }
        }
    }
}
