// cull_tile.glsl: the phases of cull.comp that concern one tile (or slice) before its lights
// are tested: clearing the workgroup's shared memory, the depth range and the per-slice boxes
// of its lit pixels, the Bounds read from them, the extents the far field's remainder needs,
// and the light hierarchy's cut (LIGHT_TREE, with the sort of the leaves it opened).
// cull.comp's main calls them in this order, then
// the light tests of cull_tests.glsl.

#ifndef CULL_TILE_GLSL
#define CULL_TILE_GLSL

// Clear the reductions and the group bits; level 1's first workgroup also starts the
// lighting's indirect dispatch arguments. Ends with a barrier.
void start_tile(uint tid) {
    for (uint k = tid; k < SLICES * FIELDS; k += WG) {
        uint f = k % FIELDS;
        // minima start at +max, maxima at -max, pixel counts at 0
        bool is_min = f < 3u || (f >= 6u && f < 9u) || f >= 22u;
        s_red[k] = f == 21u ? 0u : fkey(is_min ? F32_MAX : -F32_MAX);
    }
#if SLICES > 1
    if (tid == 0u) {
        s_zmin = fkey(F32_MAX);
        s_zmax = fkey(-F32_MAX);
    }
#endif
    for (uint k = tid; k < MAX_GROUPS / 32u; k += WG) s_groups[k] = 0u;
    // Level 1 (which runs first) starts the lighting's indirect dispatch arguments.
    if (pc.parent_base == ~0u && gl_WorkGroupID.xy == uvec2(0u)) {
        for (uint g = tid; g < light_groups(); g += WG) {
            work[4u * g] = 0u;
            work[4u * g + 1u] = 1u;
            work[4u * g + 2u] = 1u;
        }
    }
    barrier();
}

// Pixel k of the tile at `origin` (row-major over tile_px x tile_px), and its ids: whether it
// lies in the image and is lit per fragment (the only pixels culling bounds).
bool tile_pixel(uvec2 origin, uint k, out ivec2 px, out uvec4 ids) {
    uvec2 q = origin + uvec2(k % pc.tile_px, k / pc.tile_px);
    px = ivec2(q);
    ids = uvec4(0u);
    if (any(greaterThanEqual(q, frame.counts.yz))) return false;
    ids = load_ids(px);
    return ids.x != 0u && ids.w == SHADING_PHONG;
}

// The slice of a point at view depth `depth` (-z): slices of equal ratio in depth between the
// tile's zmin and zmax (zmin > 0: points lie in front of the camera); 0 without a range.
uint slice_of(float depth, float zmin, float zmax) {
    if (!(zmax > zmin && zmin > 0.0)) return 0u;
    float t = log2(depth / zmin) / log2(zmax / zmin);
    return uint(clamp(int(t * float(SLICES)), 0, SLICES - 1));
}

#if SLICES > 1
// The depth range of the tile's lit points (slices divide it).
void depth_range(uvec2 origin, uint pixels, uint tid, out float zmin, out float zmax) {
    for (uint k = tid; k < pixels; k += WG) {
        ivec2 px;
        uvec4 ids;
        if (!tile_pixel(origin, k, px, ids)) continue;
        float z = -load_position(px).z;
        atomicMin(s_zmin, fkey(z));
        atomicMax(s_zmax, fkey(z));
    }
    barrier();
    zmin = unkey(s_zmin);
    zmax = unkey(s_zmax);
}
#endif

// Per slice: the boxes of points and normals, the brightest and dimmest material, the lit
// pixels (s_red; with SLICES > 1 each pixel's slice also goes to cluster_image). Ends with a
// barrier.
void reduce_boxes(uvec2 origin, uint pixels, uint tid, float zmin, float zmax) {
    for (uint k = tid; k < pixels; k += WG) {
        ivec2 px;
        uvec4 ids;
        if (!tile_pixel(origin, k, px, ids)) continue;
        vec3 p = load_position(px);
        // normalized as the lighting pass does, so the box holds the normals it uses
        vec3 n = normalize_or_zero(load_normal(px));
        uint slice = 0u;
#if SLICES > 1
        slice = slice_of(-p.z, zmin, zmax);
        imageStore(cluster_image, px, uvec4(slice));
#endif
        Material m = materials[ids.z];
        uint b = slice * FIELDS;
        for (uint i = 0u; i < 3u; ++i) {
            atomicMin(s_red[b + i], fkey(p[i]));
            atomicMax(s_red[b + 3u + i], fkey(p[i]));
            atomicMin(s_red[b + 6u + i], fkey(n[i]));
            atomicMax(s_red[b + 9u + i], fkey(n[i]));
            atomicMax(s_red[b + 12u + i], fkey(m.ka[i]));
            atomicMax(s_red[b + 15u + i], fkey(m.kd[i]));
            atomicMax(s_red[b + 18u + i], fkey(m.ks_shininess[i]));
            atomicMin(s_red[b + 23u + i], fkey(m.ka[i]));
            atomicMin(s_red[b + 26u + i], fkey(m.kd[i]));
        }
        atomicAdd(s_red[b + 21u], 1u);
        atomicMin(s_red[b + 22u], fkey(m.ks_shininess.w));
    }
    barrier();
}

// The Bounds of slice `slice` from its reductions, with its specular cones.
Bounds slice_bounds(uint slice) {
    uint b = slice * FIELDS;
    Bounds t;
    for (uint i = 0u; i < 3u; ++i) {
        t.bmin[i] = unkey(s_red[b + i]);
        t.bmax[i] = unkey(s_red[b + 3u + i]);
        t.nmin[i] = unkey(s_red[b + 6u + i]);
        t.nmax[i] = unkey(s_red[b + 9u + i]);
        t.ka[i] = unkey(s_red[b + 12u + i]);
        t.kd[i] = unkey(s_red[b + 15u + i]);
        t.ks[i] = unkey(s_red[b + 18u + i]);
        t.ka_min[i] = unkey(s_red[b + 23u + i]);
        t.kd_min[i] = unkey(s_red[b + 26u + i]);
    }
    t.shininess = unkey(s_red[b + 22u]);
    t.cubic_below = 0.0;
    specular_cones(t);
    return t;
}

#if FAR_FIELD && CULL_LEVEL == 2
// The far field's remainder: over slice `slice`'s lit pixels, the largest distance from the
// expansion centre c (the box's) and the largest |n . (p - c)| (t.dm, t.nd).
void far_extents(inout Bounds t, uint slice, uvec2 origin, uint pixels, uint tid, float zmin,
                 float zmax) {
    // For the far field's remainder: over this slice's lit pixels, the largest distance
    // from the expansion centre c (the box's) and the largest |n . (p - c)|, each pixel
    // with its own normal (0 for a flat tile through c: the remainder's largest terms go
    // with it).
    if (tid == 0u) {
        s_nd = fkey(0.0);
        s_dm = fkey(0.0);
    }
    barrier();
    for (uint k = tid; k < pixels; k += WG) {
        ivec2 px;
        uvec4 ids;
        if (!tile_pixel(origin, k, px, ids)) continue;
        vec3 p = load_position(px);
        vec3 n = normalize_or_zero(load_normal(px));
#if SLICES > 1
        if (slice_of(-p.z, zmin, zmax) != slice) continue;   // as reduce_boxes put it
#endif
        atomicMax(s_nd, fkey(abs(dot(n, p - t.c))));
        atomicMax(s_dm, fkey(length(p - t.c)));
    }
    barrier();
    t.nd = unkey(s_nd);
    t.dm = unkey(s_dm);
}
#endif

#if LIGHT_TREE && CULL_LEVEL == 2
// Sort s_near's first n entries (bitonic, in place; padded to a power of two with ~0u).
void sort_near(uint n) {
    uint tid = gl_LocalInvocationIndex;
    uint size = 1u;
    while (size < n) size <<= 1u;
    for (uint k = n + tid; k < size; k += WG) s_near[k] = ~0u;
    barrier();
    for (uint k = 2u; k <= size; k <<= 1u) {
        for (uint j = k >> 1u; j > 0u; j >>= 1u) {
            for (uint i = tid; i < size; i += WG) {
                uint l = i ^ j;
                if (l > i) {
                    uint x = s_near[i], y = s_near[l];
                    bool up = (i & k) == 0u;
                    if ((x > y) == up) {
                        s_near[i] = y;
                        s_near[l] = x;
                    }
                }
            }
            barrier();
        }
    }
}

// A walk's cut, taken: what its nodes left out cost (tot: A, D, S, summed over the workgroup)
// into pa, pd, ps, its far groups' expansion into s_tree_far, and the lights of the leaves it
// opened (sorted) as the candidates. Returns the far nodes it took.
uint take_cut(uint tid, vec3 tot[3], FarSum tacc, uint fn, inout vec3 pa, inout vec3 pd,
              inout vec3 ps, inout uint candidates) {
    pa = tot[0];
    pd = tot[1];
    ps = tot[2];
#if FAR_FIELD
    reduce_far(far_sum_result(tacc));
    for (uint k = tid; k < 3u * FAR_TERMS; k += WG) s_tree_far[k] = s_far[k];
#endif
    atomicAdd(s_far_count, fn);
    barrier();
    uint tree_nodes = s_far_count;
    uint n = s_near_n;
    sort_near(n);
    g_source = FROM_TREE;
    uint leaves = (frame.counts.x + RUN - 1u) / RUN;
    candidates = n * RUN;
    if (n > 0u && s_near[n - 1u] == leaves - 1u) {
        candidates -= leaves * RUN - frame.counts.x;
    }
    return tree_nodes;
}

// The hierarchy's cut for the tile: where it fits, the budget's share the nodes it leaves out
// cost (added to pa, pd, ps), its far groups' expansion (s_tree_far), and the lights of the
// leaves it opened as the candidates (g_source = FROM_TREE); else every light. Returns the
// far nodes it took.
uint cut_hierarchy(Bounds t, uint tid, inout vec3 pa, inout vec3 pd, inout vec3 ps,
                   inout uint candidates) {
    // The hierarchy: find the threshold tau at which the nodes left out (dropped or into
    // the far field as groups) cost at most TREE_SHARE of the budget, walking again with
    // a smaller tau where they cost more (the cost of a cut falls about like tau^(3/5):
    // docs/many-lights.md, "Light hierarchy"); the lights of the leaves it opens are this
    // tile's candidates, tested one by one as before with what the walk left of the
    // budget. Where no walk fits (or one overflows its arrays), every light is a candidate.
    // Exact and cutoff walk once: the nodes that add exactly 0, or (a cutoff) whose every
    // light's own bound is below it, go whole (node_verdict); what a cutoff drops so is
    // certified as for a run of lights.
    g_source = FROM_ALL;
    candidates = frame.counts.x;
    uint tree_nodes = 0u;
    for (uint k = tid; k < 3u * FAR_TERMS; k += WG) s_tree_far[k] = 0.0;
    if (tid == 0u) s_far_count = 0u;
    // The walks' share of the driver's loop limit (cull_shared.glsl): what is left once the
    // tests over every light (where every walk fails) and the walks' workgroup sums are
    // reserved, over LOOP_LANES (a vector runs each loop as long as its longest invocation).
    uint reserve = tests_loops(frame.counts.x) + (TREE_TRIES + 1u) * loops_of(WG, 1u)
                 + 4096u;   // (walk_within is checked between steps: their overshoot)
    bool room = loops_fit(reserve);
    g_walk = 0u;
    g_walk_allowance = room ? (uint(LOOP_LIMIT) - g_loops - reserve) / LOOP_LANES : 0u;
    if (tid == 0u) s_walk_loops = 0u;
    barrier();
    if (pc.mode != CULL_BUDGET && pc.roots_count > 0u && room) {
        vec3 ta = vec3(0.0), td = vec3(0.0), ts = vec3(0.0);
        FarSum tacc = far_sum_zero();
        uint fn = 0u;
        if (!walk_tree(t, pc.mode == CULL_CUTOFF ? pc.limit : 0.0, ta, td, ts, tacc, fn)) {
            workgroup_sums(ta, td, ts, frame.counts.x, true);
            vec3 tot[3];
            for (uint k = 0u; k < 9u; ++k) tot[k / 3u][k % 3u] = s_total[k];
            barrier();
            tree_nodes = take_cut(tid, tot, tacc, fn, pa, pd, ps, candidates);
        }
    }
    if (pc.mode == CULL_BUDGET && pc.roots_count > 0u && room) {
        float share = TREE_SHARE * pc.limit;
        // tau brackets: below `opens_too_many` s_near (or a stack) overflows, from
        // `too_costly` on the cut costs more than the share
        float tau = share / 64.0, good = 0.0, too_costly = 0.0, opens_too_many = 0.0;
        // up to TREE_TRIES walks to find tau (the last one again at the best tau that fit
        // where the last try did not)
        for (uint attempt = 0u; attempt <= TREE_TRIES; ++attempt) {
            if (attempt == TREE_TRIES) {
                if (!(good > 0.0)) break;
                tau = good;
            }
            vec3 ta = vec3(0.0), td = vec3(0.0), ts = vec3(0.0);
            FarSum tacc = far_sum_zero();
            uint fn = 0u;
            if (walk_tree(t, tau, ta, td, ts, tacc, fn)) {
                // too many nodes opened: a larger tau takes more of them whole
                if (attempt == TREE_TRIES) break;
                opens_too_many = max(opens_too_many, tau);
                tau = too_costly > 0.0 ? sqrt(tau * too_costly) : tau * 16.0;
                continue;
            }
            workgroup_sums(ta, td, ts, frame.counts.x, true);
            vec3 tot[3];
            for (uint k = 0u; k < 9u; ++k) tot[k / 3u][k % 3u] = s_total[k];
            float cost = scalar_bound(tot[0], tot[1], tot[2], t);
            barrier();
            bool fits = cost <= share;
            // accept a fit that spends at least half the share (or the last try)
            if (fits && (cost >= 0.5 * share || attempt + 1u >= TREE_TRIES)) {
                tree_nodes = take_cut(tid, tot, tacc, fn, pa, pd, ps, candidates);
                break;
            }
            if (fits) good = max(good, tau);
            if (!fits) too_costly = too_costly > 0.0 ? min(too_costly, tau) : tau;
            // the cost of a cut grows about like tau^(3/5) (docs): aim at 0.75 of the share
            float f = cost > 0.0 ? pow(0.75 * share / cost, 5.0 / 3.0) : 1024.0;
            float next = tau * clamp(f, 1.0 / 1024.0, 1024.0);
            // never back above a tau that did not fit, nor below one that did (nor below
            // one that opened too many nodes)
            tau = fits ? max(next, tau * 1.5) : min(next, tau * 0.5);
            if (!fits && opens_too_many > 0.0) tau = sqrt(opens_too_many * too_costly);
        }
    }
    // The walks' loops, charged for the longest invocation in a vector (uniform again).
    atomicMax(s_walk_loops, g_walk);
    barrier();
    g_loops += LOOP_LANES * s_walk_loops + (TREE_TRIES + 1u) * loops_of(WG, 1u);
    if (tid == 0u && tree_nodes > 0u) {
        atomicAdd(counters.z, tree_nodes);
    }
    if (tid == 0u) atomicAdd(counters.w, 1u);
    // (y's bit 0 flags an overflow; the rest counts the records that fell back)
    if (tid == 0u && g_source != FROM_TREE) atomicAdd(counters.y, 2u);
    barrier();
    return tree_nodes;
}
#endif

// The budget this level may spend on the tile: level 1 LEVEL1_SHARE of it, level 2 what the
// parent's drops left on the tile's brightest material; with a relative budget
// max(E, R * lower), `lower` the certified lower bound of every pixel's value (0 otherwise).
float tile_limit(Bounds t, uint tid, uint candidates, Tile parent, vec3 pa, vec3 pd, vec3 ps,
                 out float lower) {
    // A relative budget: the certified lower bound of every pixel's value, the sum of the
    // candidates' lower bounds (every term is >= 0, so a sum over any subset of the lights
    // bounds the whole from below; smallest channel), at level 2 at least its super
    // tile's (which holds for each of its pixels), and the budget max(E, R * lower).
    lower = 0.0;
    // (0 is a lower bound too: where the driver's loop limit leaves no room for the sum)
    bool room = pc.mode == CULL_BUDGET && pc.relative > 0.0
             && loops_fit(loops_of(candidates, WG) + budget_loops(candidates));
    if (room) {
        g_loops += loops_of(candidates, WG);
        vec3 lo = vec3(0.0);
        for (uint c = tid; c < candidates; c += WG) {
            lo += light_lower(lights[candidate(c)], t);
        }
        workgroup_sums(lo, vec3(0.0), vec3(0.0), candidates, false);
        vec3 total = vec3(s_total[0], s_total[1], s_total[2])
                   + t.ka_min * frame.ambient.rgb * (1.0 - 1e-5);
        lower = min(min(total.x, total.y), total.z);
        barrier();
    }
    if (pc.mode == CULL_BUDGET && pc.relative > 0.0 && g_source == FROM_PARENT) {
        lower = max(lower, parent.dropped_d.w);
    }
    // This level's share of the budget: level 1 LEVEL1_SHARE of it, level 2 what the
    // parent's drops left on this tile's brightest material.
    float limit = pc.limit;
    if (pc.mode == CULL_BUDGET && pc.parent_base == ~0u) {
        limit = LEVEL1_SHARE * max(pc.limit, pc.relative * lower);
    } else if (pc.mode == CULL_BUDGET) {
        float total = max(pc.limit, pc.relative * lower);
        limit = max(total - scalar_bound(pa, pd, ps, t), 0.0);
    }
    return limit;
}

#endif
