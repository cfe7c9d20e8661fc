// cull_tile.glsl: the phases of cull.comp that concern one tile (or slice) before its lights
// are tested: clearing the workgroup's shared memory, the depth range and the per-slice boxes
// of its lit pixels, the Bounds read from them, the extents the far field's remainder needs,
// and the budget this level may spend. cull.comp's main calls them in this order (with the
// light cut of cull_cut.glsl before the budget), then the light tests of cull_tests.glsl.

#ifndef CULL_TILE_GLSL
#define CULL_TILE_GLSL

// Clear the reductions and the group bits; level 1's first workgroup also starts the
// lighting's indirect dispatch arguments. Ends with a barrier.
void start_tile(uint tid) {
    for (uint k = tid; k < SLICES * FIELDS; k += WG) {
        uint f = k % FIELDS;
        // minima start at +max, maxima at -max, pixel counts at 0
        bool is_min = f < 3u || (f >= 6u && f < 9u) || (f >= 22u && f < 29u);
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

// The tile's wedge: the unit normals (x, y and z components of the four, as Bounds holds
// them) of the planes through the eye and the outer pixel centres' rays of the tile's left,
// right, bottom and top edges (frame.unproject, gbuffer.glsl: the ray through pixel centre
// (X, Y) is (ax X + bx, ay Y + by, -1)), oriented so that the tile's points lie on their
// negative side. Only the directions come from here: reduce_boxes takes each plane's offset
// as the largest m . p over the decoded points, so the half-spaces hold every point whatever
// the positions' layout or rounding. All zero where the rays are not finite.
void wedge_planes(uvec2 origin, out vec4 wx, out vec4 wy, out vec4 wz) {
    vec4 u = frame.unproject;
    vec2 lo = vec2(origin) + 0.5, hi = vec2(origin + pc.tile_px) - 0.5;
    float sx = u.x < 0.0 ? -1.0 : 1.0, sy = u.z < 0.0 ? -1.0 : 1.0;
    // plane through the eye containing the rays of column X: normal (-1, 0, -(ax X + bx))
    vec3 l = sx * normalize(vec3(-1.0, 0.0, -(u.x * lo.x + u.y)));
    vec3 r = sx * normalize(vec3(1.0, 0.0, u.x * hi.x + u.y));
    vec3 b = sy * normalize(vec3(0.0, -1.0, -(u.z * lo.y + u.w)));
    vec3 t = sy * normalize(vec3(0.0, 1.0, u.z * hi.y + u.w));
    wx = vec4(l.x, r.x, b.x, t.x);
    wy = vec4(l.y, r.y, b.y, t.y);
    wz = vec4(l.z, r.z, b.z, t.z);
    vec4 s = wx + wy + wz;   // components of at most 1: non-finite only where one is
    if (any(isnan(s)) || any(isinf(s))) wx = wy = wz = vec4(0.0);
}

// Per slice: the boxes of points and normals, the brightest and dimmest material, the lit
// pixels, the wedge's offsets (s_red; with SLICES > 1 each pixel's slice also goes to
// cluster_image). Ends with a barrier.
void reduce_boxes(uvec2 origin, uint pixels, uint tid, float zmin, float zmax) {
    vec4 wx, wy, wz;
    wedge_planes(origin, wx, wy, wz);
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
        atomicMax(s_red[b + 29u], fkey(m.ks_shininess.w));
        vec4 w = wx * p.x + wy * p.y + wz * p.z;   // no loop: the driver counts its passes
        atomicMax(s_red[b + 30u], fkey(w.x));
        atomicMax(s_red[b + 31u], fkey(w.y));
        atomicMax(s_red[b + 32u], fkey(w.z));
        atomicMax(s_red[b + 33u], fkey(w.w));
    }
    barrier();
}

// The Bounds of slice `slice` of the tile at `origin` from its reductions, with its specular
// cones and its wedge.
Bounds slice_bounds(uint slice, uvec2 origin) {
    uint b = slice * FIELDS;
    Bounds t;
    wedge_planes(origin, t.wx, t.wy, t.wz);
    t.wh = vec4(unkey(s_red[b + 30u]), unkey(s_red[b + 31u]), unkey(s_red[b + 32u]),
                unkey(s_red[b + 33u]));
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
    t.shininess_max = unkey(s_red[b + 29u]);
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
