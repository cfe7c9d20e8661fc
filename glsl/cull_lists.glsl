// cull_lists.glsl: what becomes of each candidate light of a tile (keep, drop, or a budget's
// bin), the bins' edges, the light groups a level-2 tile hands to the lighting dispatch, and
// where a tile's candidates come from (every light, the parent's list, or the leaves the
// hierarchy walk opened) with the runs they form. Included by cull.comp after cull_far.glsl.

// What becomes of one candidate light. Passes A and B both ask this, so their counts agree
// by construction.
const uint VERDICT_SKIP = 0u;   // an ambient light: folded into frame.ambient
const uint VERDICT_KEEP = 1u;
const uint VERDICT_DROP = 2u;   // bound 0, or below the cutoff
const uint VERDICT_BIN = 3u;    // budget: droppable, in bin (verdict - VERDICT_BIN)

uint bin_of(float b, float limit);

// `far`: the light may join the far field at that cost; `cubic`: to third order
// (far_remainder). `M`: with the far field, where the light goes (dropped or far) its
// specular part is shaded at the midpoint M of its interval [specular_lower, S] (the tile adds
// k_s M to its pixels: the far record's last vec4, cull_far.glsl's write_far_record), and S
// is then half the interval's width: what that costs. (Blinn-Phong seen near normal incidence
// keeps (n . h)^alpha ~ 0.015 for distant lights, real light that dropping charged in full.)
uint verdict_order(Light L, Bounds t, float limit, out vec3 A, out vec3 D, out vec3 S,
                   out bool far, out bool cubic, out vec3 M) {
    A = vec3(0.0);
    D = vec3(0.0);
    S = vec3(0.0);
    M = vec3(0.0);
    far = false;
    cubic = false;
    if (uint(L.position_type.w) == LIGHT_AMBIENT) return VERDICT_SKIP;
    bool keep = light_bound(L, t, A, D, S);
#if FAR_FIELD && CULL_LEVEL == 2
    if (!keep && pc.mode == CULL_BUDGET && max(S.x, max(S.y, S.z)) > 0.0) {
        vec3 lo = min(specular_lower(L, t), S);
        M = 0.5 * (S + lo);   // eq:specular-midpoint
        S = 0.5 * (S - lo);
    }
#endif
    float bound = scalar_bound(A, D, S, t);
#if FAR_FIELD && CULL_LEVEL == 2
    // Leaving the light out costs its whole bound (dropped), or, where it may join the far
    // field, the expansion's remainder in place of its diffuse part (ambient and specular
    // are still dropped with their bounds): whichever is smaller.
    vec3 R;
    bool third;
    if (!keep && pc.mode == CULL_BUDGET && far_remainder(L, t, R, third)) {
        float f = scalar_bound(A, R, S, t);
        if (f < bound) {
            D = R;
            bound = f;
            far = true;
            cubic = third;
        }
    }
#endif
    if (keep || !finite_f32(bound)) return VERDICT_KEEP;  // an overflowed bound certifies nothing
    if (pc.mode == CULL_CUTOFF) return bound < limit ? VERDICT_DROP : VERDICT_KEEP;
    if (bound == 0.0) return VERDICT_DROP;
    if (pc.mode == CULL_BUDGET && bound < limit) return VERDICT_BIN + bin_of(bound, limit);
    return VERDICT_KEEP;
}

// verdict_order without the order, for the passes that only count, bin or list.
uint verdict(Light L, Bounds t, float limit, out vec3 A, out vec3 D, out vec3 S, out bool far) {
    bool cubic;
    vec3 M;
    return verdict_order(L, t, limit, A, D, S, far, cubic, M);
}

// Budget bin of a bound b in (0, limit): ceil(BINS_PER_OCTAVE log2(b / limit)) counted down
// from 0.
uint bin_of(float b, float limit) {
    int e = int(ceil(float(BINS_PER_OCTAVE) * log2(b / limit)));
    return uint(clamp(-e, 0, int(BINS) - 1));
}

float bin_edge(uint k, float limit) {
    return limit * exp2(-float(k) / float(BINS_PER_OCTAVE));
}

// Whether a budget leaves out the light of verdict v: its bound is 0, or it is in a bin pass A
// found room for (bins up to drop_limit's edge).
bool left_out(uint v, float limit, float drop_limit) {
    return v == VERDICT_DROP ||
           (v >= VERDICT_BIN && bin_edge(v - VERDICT_BIN, limit) <= drop_limit);
}

uint light_groups() {
    return light_groups_of(frame.counts.x);
}

// Mark in s_groups the light groups a sorted list (or every light, `all`) has lights in.
void mark_groups(uint first, uint count, bool all) {
    uint groups = light_groups();
    for (uint g = gl_LocalInvocationIndex; g < groups; g += WG) {
        bool hit = all;
        if (!all && count > 0u) {
            uint lo = 0u, hi = count;   // first entry >= g * LIGHTS_PER_GROUP
            while (lo < hi) {
                uint mid = (lo + hi) / 2u;
                if (lists[first + mid] < g * LIGHTS_PER_GROUP) {
                    lo = mid + 1u;
                } else {
                    hi = mid;
                }
            }
            hit = lo < count && lists[first + lo] < (g + 1u) * LIGHTS_PER_GROUP;
        }
        if (hit) atomicOr(s_groups[g / 32u], 1u << (g % 32u));
    }
}

// Where a tile's candidates come from: every light, the parent's list (from list entry
// g_first), or the leaves the hierarchy walk opened (near_leaf, in order: leaf k holds lights
// 32k ..).
const uint FROM_ALL = 0u;
const uint FROM_PARENT = 1u;
const uint FROM_TREE = 2u;
uint g_source = FROM_ALL;
uint g_first = 0u;


// Candidate c of a tile (g_source).
uint candidate(uint c) {
#if LIGHT_TREE && CULL_LEVEL == 2
    if (g_source == FROM_TREE) return near_leaf(c / RUN) * RUN + c % RUN;
#endif
    return g_source == FROM_ALL ? c : lists[g_first + c];
}

// The run of the n list entries from `first` (gpu/layout.rs builds the light buffer's the same
// way on the host).
Run run_of(uint first, uint n) {
    Run R;
    R.box_min = vec4(vec3(F32_MAX), 0.0);
    R.box_max_la = vec4(vec3(-F32_MAX), 0.0);
    R.att_ld = vec4(vec3(F32_MAX), 0.0);
    R.sum_a_ls = vec4(0.0);
    R.sum_d_cos = vec4(0.0, 0.0, 0.0, 1.0);
    R.sum_s = vec4(0.0);
    // the largest range, 0 as soon as a member has none (gpu/layout.rs, GpuRun::of)
    R.range_pad = vec4(n > 0u ? light_range(lights[lists[first]]) : 0.0, 0.0, 0.0, 0.0);
    vec3 axis = vec3(0.0);
    bool spots = true;
    for (uint j = 0u; j < n; ++j) {
        Light L = lights[lists[first + j]];
        uint type = uint(L.position_type.w);
        if (type != LIGHT_POINT && type != LIGHT_SPOT) R.box_min.w = 1.0;
        spots = spots && type == LIGHT_SPOT;
        axis += LIGHT_SPOT_AXIS(L);
        R.sum_d_cos.w = min(R.sum_d_cos.w, LIGHT_COS(L));
        float r = light_range(L);
        R.range_pad.x = R.range_pad.x == 0.0 || r == 0.0 ? 0.0 : max(R.range_pad.x, r);
        R.box_min.xyz = min(R.box_min.xyz, L.position_type.xyz);
        R.box_max_la.xyz = max(R.box_max_la.xyz, L.position_type.xyz);
        R.att_ld.xyz = min(R.att_ld.xyz, vec3(L.diffuse_a.w, L.specular_b.w, LIGHT_C(L)));
        vec3 la = LIGHT_LA(L), ld = L.diffuse_a.rgb, ls = L.specular_b.rgb;
        R.box_max_la.w = max(R.box_max_la.w, max(max(la.x, la.y), la.z));
        R.att_ld.w = max(R.att_ld.w, max(max(ld.x, ld.y), ld.z));
        R.sum_a_ls.w = max(R.sum_a_ls.w, max(max(ls.x, ls.y), ls.z));
        R.sum_a_ls.rgb += la;
        R.sum_d_cos.rgb += ld;
        R.sum_s.rgb += ls;
    }
    // f32 sums of at most RUN terms: a relative 1e-5 more bounds their rounding
    R.sum_a_ls.rgb *= 1.0 + 1e-5;
    R.sum_d_cos.rgb *= 1.0 + 1e-5;
    R.sum_s.rgb *= 1.0 + 1e-5;
    // The cone of the spot axes (a second look at the members; run_bound's 1e-3 rad margin
    // covers acos's rounding).
    float la;
    vec3 a = dir_and_length(axis, la);
    R.spot_axis_spread = vec4(a, PI);
    if (spots && la > 0.0) {
        float spread = 0.0;
        for (uint j = 0u; j < n; ++j) {
            vec3 d = LIGHT_SPOT_AXIS(lights[lists[first + j]]);
            spread = max(spread, acos(clamp(dot(d, a), -1.0, 1.0)));
        }
        R.spot_axis_spread.w = spread;
    } else {
        R.sum_d_cos.w = -1.0;
    }
    return R;
}

// Level 2, once every slice marked its groups (s_groups): hand this tile to the lighting
// dispatch of every light group it touches (Work's layout: cull.comp, binding 10).
void hand_to_groups(uint tid, uint tile_index) {
    uint groups = light_groups();
    uint base = 4u * groups;
    for (uint g = tid; g < groups; g += WG) {
        if ((s_groups[g / 32u] & (1u << (g % 32u))) != 0u) {
            uint slot = atomicAdd(work[4u * g], 1u);
            work[base + g * pc.tiles_total + slot] = tile_index;
        }
    }
}
