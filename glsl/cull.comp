// cull.comp: light culling with a certified bound. One workgroup per tile builds the list of
// lights its pixels evaluate, and the bound of what the dropped lights would have added.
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
// Two levels: level 1 culls all lights for super tiles of CULL_TILE_PX pixels, level 2 culls a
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

const uint MAX_GROUPS = 2048u;   // the host refuses more

const uint BINS = 48u;  // budget bins: upper edges limit * 2^0 .. limit * 2^-47
const uint SAMPLE = 4u; // a budget's first binning looks at every SAMPLE-th candidate

// The share of a budget level 1 spends: half, or with the far field, which only level 2
// builds (level 1 can only drop lights, and what it drops is no longer there for level 2 to
// expand more cheaply), an eighth. Level 2 spends what level 1 left.
// With the hierarchy, level 1 does nothing and level 2's walk may spend TREE_SHARE of the
// budget on the nodes it leaves out; the lights of the leaves it opens get the rest.
const float TREE_SHARE = 0.5;
const uint TREE_TRIES = 4u;
#if FAR_FIELD
const float LEVEL1_SHARE = 0.125;
#else
const float LEVEL1_SHARE = 0.5;
#endif

// Order-preserving map of floats to uints, for atomicMin/atomicMax in shared memory.
uint fkey(float f) {
    uint b = floatBitsToUint(f);
    return (b & 0x80000000u) != 0u ? ~b : b | 0x80000000u;
}
float unkey(uint k) {
    return uintBitsToFloat((k & 0x80000000u) != 0u ? k & 0x7fffffffu : ~k);
}

// Per slice: box of points (0-5), of normals (6-11), material maxima (12-20), pixels (21),
// smallest shininess (22), material minima of k_a (23-25) and k_d (26-28).
const uint FIELDS = 29u;
shared uint s_red[SLICES * FIELDS];
#if SLICES > 1
shared uint s_zmin, s_zmax;
#endif
shared uint s_bins[BINS];
shared uint s_kept, s_offset, s_flags;
shared float s_drop_limit;
#if FAR_FIELD && CULL_LEVEL == 2
const uint PARTS = FAR_TERMS;   // the far-field coefficients are reduced one channel at a time
#else
const uint PARTS = 9u;
#endif
shared float s_part[PARTS * WG];   // per invocation: its dropped A, D, S sums (or far terms)
shared float s_far[3u * FAR_TERMS];
shared uint s_far_count;
shared uint s_nd, s_dm;   // far field: the tile's largest |n . (p - c)| and |p - c|
shared float s_total[9];
shared uint s_groups[MAX_GROUPS / 32u];   // level 2: the light groups this tile's lists touch
// Pass A's verdicts as bits (kept or not), where they suffice for pass B (KEEP_WORDS: what the
// device's shared memory leaves, set by the host).
shared uint s_keep[KEEP_WORDS];
shared uint s_scan[WG];   // pass B: kept entries before each invocation's block
#if LIGHT_TREE && CULL_LEVEL == 2
shared uint s_wave[2][TREE_WAVE];   // the walk's current and next wave of nodes
shared uint s_wave_n[2];
shared uint s_near[TREE_NEAR];      // the leaves it opened (hierarchy walk)
shared uint s_near_n, s_walk_fail;
shared float s_tree_far[3u * FAR_TERMS];
#endif

struct Bounds {
    vec3 bmin, bmax, nmin, nmax, ka, kd, ks;
    vec3 ka_min, kd_min;    // the dimmest material's (for lower bounds)
    float nd, dm;           // far field: largest |n . (p - c)| and |p - c| over the pixels
    float shininess;        // the smallest of the tile's materials
    // Cones for the specular bound: the points' bounding sphere (centre c, radius rb), the
    // directions to the viewer (axis v0, half-angle thv) and the normals (n0, thn).
    vec3 c, v0, n0;
    float rb, thv, thn;
};

const float PI = 3.14159265;

// The cones of `t` for specular_max (once per tile).
void specular_cones(inout Bounds t) {
    t.c = 0.5 * (t.bmin + t.bmax);
    float mag = max(max(max(abs(t.bmin.x), abs(t.bmin.y)), abs(t.bmin.z)),
                    max(max(abs(t.bmax.x), abs(t.bmax.y)), abs(t.bmax.z)));
    t.rb = 0.5 * length(t.bmax - t.bmin) + 8.0 * 1.1920929e-7 * mag;
    float dc;
    t.v0 = dir_and_length(-t.c, dc);
    t.thv = dc > t.rb ? asin(min(t.rb / dc, 1.0)) : PI;
    // unit normals n in the box: n . n0 >= cN . n0 - |n - cN| >= cN . n0 - (half diagonal)
    vec3 cn = 0.5 * (t.nmin + t.nmax);
    float lc;
    t.n0 = dir_and_length(cn, lc);
    float cos_n = lc - 0.5 * length(t.nmax - t.nmin);
    t.thn = cos_n > 0.0 ? acos(min(cos_n, 1.0)) : PI;
}

// An upper bound of the specular factor max(0, r.v)^alpha (Phong) or max(0, n.h)^alpha
// (Blinn-Phong) at every point of the tile, for a light anywhere in the sphere (P, rp). The
// direction to the light lies within thl = asin((rb + rp) / |P - c|) of l0 = (P - c) / |P - c|.
// Phong: reflecting l about n moves r by at most thl when l moves by thl and by 2 thn when n
// moves by thn, so angle(r, v) >= angle(r0, v0) - thl - 2 thn - thv. Blinn-Phong: h = (l + v) /
// |l + v| with |l + v| >= 2 cos(gmax / 2), gmax the largest angle between l and v, and
// |l + v - (l0 + v0)| <= thl + thv, so h lies within asin((thl + thv) / (2 cos(gmax / 2))) of h0,
// and angle(n, h) >= angle(n0, h0) - thn - that. 2e-3 rad and 1e-4 on the cosine cover the
// rounding of acos, asin and the lighting pass. 1 where no cone helps.
float specular_max(vec3 P, float rp, Bounds t) {
    float dist;
    vec3 l0 = dir_and_length(P - t.c, dist);
    float rr = t.rb + rp;
    if (!(dist > rr) || t.thv >= PI || t.thn >= PI) return 1.0;
    float thl = asin(min(rr / dist, 1.0));
#if SPECULAR_BLINN
    float gmax = acos(clamp(dot(l0, t.v0), -1.0, 1.0)) + thl + t.thv + 2e-3;
    if (gmax >= PI) return 1.0;
    vec3 h0 = normalize_or_zero(l0 + t.v0);
    float dh = asin(min((thl + t.thv) / (2.0 * cos(0.5 * gmax)), 1.0));
    float angle = acos(clamp(dot(t.n0, h0), -1.0, 1.0)) - t.thn - dh - 2e-3;
#else
    vec3 r0 = reflect(-l0, t.n0);   // 2 (n0 . l0) n0 - l0
    float angle = acos(clamp(dot(r0, t.v0), -1.0, 1.0)) - thl - 2.0 * t.thn - t.thv - 2e-3;
#endif
    if (!(angle > 0.0)) return 1.0;
    if (angle >= 0.5 * PI) return 0.0;
    return pow_pos(min(cos(angle) + 1e-4, 1.0), t.shininess);
}

// An upper bound of the range window W(d') = clamp(1 - (d'/R)^4, 0, 1)^2 over d' >= d (W
// falls with d'): exactly 0 where d >= R (1 + 1e-5), since the lighting pass then computes
// d' / R >= 1 (d already has the slack of P - p taken off); else W at d (1 - 1e-4), with a
// relative and an absolute margin for the rounding of 1 - x^4 near x = 1. 1 without a range.
float window_max(float d, float range) {
    if (!(range > 0.0)) return 1.0;
    if (d >= range * (1.0 + 1e-5)) return 0.0;
    return min(range_window(d * (1.0 - 1e-4), range) * (1.0 + 1e-4) + 1e-6, 1.0);
}

// The range of light L's window (0: none), as the lighting pass reads it.
float light_range(Light L) {
#if !HAS_RANGE
    return 0.0;
#elif RANGE_FOLDED
    return float(ATT_RANGE);
#else
    return LIGHT_RANGE(L);
#endif
}

// The distance terms of a light anywhere in the box [lo, hi] (a point: lo = hi) over the
// tile, with attenuation coefficients at most those of every such light (abc = a, b, c) and
// a range at least theirs (0: some has none):
// att(d_min), the diffuse factor's bound lambert_max, and whether the light lies behind every
// surface of the tile (max over the boxes of n . (P - p) < 0, by interval products, for unit
// normals l . n = n . (P - p) / |P - p| <= that / d_min). `slack` covers the rounding of
// P - p in the lighting pass.
void box_terms(vec3 lo, vec3 hi, float slack, vec3 abc, float range, Bounds t, out float att,
               out float lambert, out bool behind) {
    vec3 gap = max(max(t.bmin - hi, lo - t.bmax), vec3(0.0));
    float d;
    dir_and_length(gap, d);
    d = max(d - slack, 0.0);
    att = 1.0 / max((abc.x * d + abc.y) * d + abc.z, ATTENUATION_FLOOR);
    att *= (1.0 + 1e-5) * window_max(d, range);
    vec3 plo = lo - t.bmax, phi = hi - t.bmin;   // P - p over both boxes
    vec3 m = max(max(t.nmin * plo, t.nmin * phi), max(t.nmax * plo, t.nmax * phi));
    float upper = m.x + m.y + m.z;
    vec3 nmag = max(abs(t.nmin), abs(t.nmax));
    vec3 tmag = max(abs(plo), abs(phi));
    float margin = 1e-4 * dot(nmag, tmag);
    behind = upper < -margin;
    lambert = d > 0.0 ? clamp((max(upper, 0.0) + margin) / d, 0.0, 1.0) : 1.0;
}

// The rounding slack of P - p for lights in [lo, hi] against the tile's box.
float box_slack(vec3 lo, vec3 hi, Bounds t) {
    vec3 mag = max(max(abs(lo), abs(hi)), max(abs(t.bmin), abs(t.bmax)));
    return 8.0 * 1.1920929e-7 * max(max(mag.x, mag.y), mag.z);
}

// The cosine of the smallest angle between a spot axis (within `spread` of `axis`) and the
// direction from a light within the sphere around `apex` to a tile point, the two spheres'
// radii summing to rr: 1 where the spheres overlap. 1e-3 rad covers acos/asin rounding.
float cone_cos_max(vec3 apex, float rr, vec3 axis, float spread, Bounds t) {
    float dist;
    vec3 w = dir_and_length(t.c - apex, dist);
    if (!(dist > rr)) return 1.0;
    float angle = acos(clamp(dot(axis, w), -1.0, 1.0));
    return cos(max(angle - asin(clamp(rr / dist, 0.0, 1.0)) - spread - 1e-3, 0.0));
}

// The bound of light L over the tile (per channel: ambient, diffuse, specular parts) and
// whether it must be kept whatever it contributes (directional). Margins cover f32 rounding
// of the lighting pass, so an "exactly 0" is never wrong.
bool light_bound(Light L, Bounds t, out vec3 A, out vec3 D, out vec3 S) {
    uint type = uint(L.position_type.w);
    A = vec3(0.0);
    D = vec3(0.0);
    S = vec3(0.0);
    if (type == LIGHT_DIRECTIONAL) {
        return true;
    }
    vec3 P = L.position_type.xyz;
    float slack = box_slack(P, P, t);
    float att, lambert;
    bool behind;
    box_terms(P, P, slack, vec3(L.diffuse_a.w, L.specular_b.w, LIGHT_C(L)), light_range(L), t,
              att, lambert, behind);
    float spot = 1.0;
    if (type == LIGHT_SPOT) {
        float rr = 0.5 * length(t.bmax - t.bmin) + slack;
        float cos_max = cone_cos_max(P, rr, LIGHT_SPOT_AXIS(L), 0.0, t);
        spot = cos_max >= LIGHT_COS(L) - 1e-4 ? pow_pos(min(cos_max + 1e-4, 1.0),
                                                        LIGHT_EXPONENT(L)) : 0.0;
    }
    float s = att * spot;
    if (!(s > 0.0)) {
        return false;
    }
    s = min(s, F32_MAX);
    A = s * LIGHT_LA(L);
    if (!behind) {
        D = (s * lambert) * L.diffuse_a.rgb;
        S = (s * specular_max(P, 0.0, t)) * L.specular_b.rgb;
    }
    return false;
}

// The bound of a whole run R over the tile (exactly 0 where every member is a spot whose cone
// misses the tile): light_bound with the light anywhere in R's box,
// R's smallest attenuation coefficients and spot factor 1 (>= any spot's). `one`: the scalar
// bound of its brightest member (largest intensities), which is >= each member's own bound, so
// `one < cutoff` drops exactly the lights the cutoff would drop one by one. A, D, S: the parts
// of the sum over its members (from the summed intensities), which add to the dropped bounds.
// False where R cannot be bounded (a member without position, or an overflow).
bool finite_f32(float x);

bool run_bound(Run R, Bounds t, out float one, out vec3 A, out vec3 D, out vec3 S) {
    A = vec3(0.0);
    D = vec3(0.0);
    S = vec3(0.0);
    one = 0.0;
    if (R.box_min.w != 0.0) return false;
    vec3 rmin = R.box_min.xyz, rmax = R.box_max_la.xyz;
    float slack = box_slack(rmin, rmax, t);
    vec3 centre = 0.5 * (rmin + rmax);
    float radius = 0.5 * length(rmax - rmin) + slack;
    // Every member a spot whose cone misses the tile: the run adds exactly 0. Each member's
    // axis lies within the spread of the run's axis, so each member's cone misses where the
    // run's widest one does at the smallest angle that allows (light_bound's test).
    if (R.spot_axis_spread.w < PI) {
        float rr = 0.5 * length(t.bmax - t.bmin) + radius + slack;
        float cos_max = cone_cos_max(centre, rr, R.spot_axis_spread.xyz, R.spot_axis_spread.w, t);
        if (cos_max < R.sum_d_cos.w - 1e-4) return true;   // one = 0, A = D = S = 0
    }
    float att, lambert;
    bool behind;
    box_terms(rmin, rmax, slack, R.att_ld.xyz, R.range_pad.x, t, att, lambert, behind);
    float spec = specular_max(centre, radius, t);
    float dl = behind ? 0.0 : att * lambert, sl = behind ? 0.0 : att * spec;
    vec3 ka = t.ka, kd = t.kd, ks = t.ks;
    float kam = max(max(ka.x, ka.y), ka.z), kdm = max(max(kd.x, kd.y), kd.z);
    float ksm = max(max(ks.x, ks.y), ks.z);
    one = kam * att * R.box_max_la.w + kdm * dl * R.att_ld.w + ksm * sl * R.sum_a_ls.w;
    A = min(att * R.sum_a_ls.rgb, vec3(F32_MAX));
    D = min(dl * R.sum_d_cos.rgb, vec3(F32_MAX));
    S = min(sl * R.sum_s.rgb, vec3(F32_MAX));
    float total = max(max(A.x, A.y), A.z) + max(max(D.x, D.y), D.z) + max(max(S.x, S.y), S.z);
    return finite_f32(one) && finite_f32(total * (kam + kdm + ksm));
}

bool finite_f32(float x) {
    return (floatBitsToUint(x) & 0x7f800000u) != 0x7f800000u;  // bits: NaN-safe on lavapipe
}

// The distance from P to the farthest point of the tile's box.
float farthest(vec3 P, Bounds t) {
    float d;
    dir_and_length(max(abs(P - t.bmin), abs(P - t.bmax)), d);
    return d;
}

// The sums over the workgroup of every invocation's a, d and s into s_total (0-2, 3-5, 6-8):
// invocation k < 9 adds up component k of all WG partial sums (two barriers; a tree over 256
// took 27, a large part of a tile's fixed cost on lavapipe). f32 sums of positive terms err
// by at most (terms - 1) 2^-24 relative, and every partial and total sum has at most
// candidates / WG + 1 + WG terms: `up` scales the totals by that much more (upper bounds) or
// less (lower bounds). Every invocation must call it; s_total may be read until the next
// barrier that precedes a write to it.
void workgroup_sums(vec3 a, vec3 d, vec3 s, uint candidates, bool up) {
    uint tid = gl_LocalInvocationIndex;
    vec3 parts[3] = vec3[3](a, d, s);
    for (uint k = 0u; k < 9u; ++k) s_part[k * WG + tid] = parts[k / 3u][k % 3u];
    barrier();
    if (tid < 9u) {
        float sum = 0.0;
        for (uint k = 0u; k < WG; ++k) sum += s_part[tid * WG + k];
        float terms = float(candidates / WG + 1u + WG);
        s_total[tid] = sum * (up ? 1.0 + terms * 6e-8 : max(1.0 - terms * 6e-8, 0.0));
    }
    barrier();
}

// Invocation 0, once s_scan holds each invocation's kept count: turn it into the entries
// before each invocation, and allocate the list (s_offset, s_kept), or flag the tile
// TILE_OVERFLOW (s_flags) where it does not fit. Lists start at multiples of RUN, so level 1's
// runs of a list have a place.
void scan_and_allocate() {
    uint kept = 0u;
    for (uint k = 0u; k < WG; ++k) {
        uint n = s_scan[k];
        s_scan[k] = kept;
        kept += n;
    }
    uint offset = atomicAdd(counters.x, (kept + RUN - 1u) / RUN * RUN);
    s_flags = 0u;
    if (offset + kept > pc.capacity || offset + kept < offset) {
        s_flags = TILE_OVERFLOW;
        atomicOr(counters.y, 1u);
    }
    s_offset = offset;
    s_kept = kept;
}

float scalar_bound(vec3 A, vec3 D, vec3 S, Bounds t) {
    vec3 b = t.ka * A + t.kd * D + t.ks * S;
    return max(max(b.x, b.y), b.z);
}

// A lower bound of light L's exact contribution at every lit point of the tile (per channel,
// the tile's dimmest material): where light_bound takes the nearest point of the box, this
// takes the farthest, d_max (att, and a range window, fall with d), and the smallest n . l
// over the boxes of points and normals (interval products: n . (P - p) >= lo > 0 gives
// l . n >= lo / d_max). A spot light counts 0 (its cone may miss), a directional one
// k_a L_a + k_d min(n . l) L_d, an ambient one nothing (frame.ambient is added once). Margins
// cover f32 rounding downwards. The relative budget spends R times the sum of these.
vec3 light_lower(Light L, Bounds t) {
    uint type = uint(L.position_type.w);
    if (type == LIGHT_AMBIENT || type == LIGHT_SPOT) return vec3(0.0);
    vec3 la = LIGHT_LA(L), ld = L.diffuse_a.rgb;
    if (type == LIGHT_DIRECTIONAL) {
        vec3 l = -LIGHT_DIRECTION(L);
        vec3 m = min(t.nmin * l, t.nmax * l);
        float nl = m.x + m.y + m.z - 1e-5;
        return (t.ka_min * la + t.kd_min * ld * max(nl, 0.0)) * (1.0 - 1e-4);
    }
    vec3 P = L.position_type.xyz;
    float slack = box_slack(P, P, t);
    float d_max = farthest(P, t) * (1.0 + 1e-5) + slack;
    float q = (L.diffuse_a.w * d_max + L.specular_b.w) * d_max + LIGHT_C(L);
    float att = 1.0 / max(q, ATTENUATION_FLOOR);
    float range = light_range(L);
    if (range > 0.0) {
        att *= max(range_window(d_max * (1.0 + 1e-4), range) * (1.0 - 1e-4) - 1e-6, 0.0);
    }
    vec3 plo = P - t.bmax, phi = P - t.bmin;   // P - p over the box
    vec3 m = min(min(t.nmin * plo, t.nmin * phi), min(t.nmax * plo, t.nmax * phi));
    vec3 nmag = max(abs(t.nmin), abs(t.nmax));
    vec3 tmag = max(abs(plo), abs(phi));
    float lo = m.x + m.y + m.z - 1e-4 * dot(nmag, tmag);
    float lambert = lo > 0.0 && d_max > 0.0 ? min(lo / d_max, 1.0) : 0.0;
    vec3 r = att * (t.ka_min * la + t.kd_min * ld * lambert) * (1.0 - 1e-4);
    return finite_f32(r.x + r.y + r.z) ? r : vec3(0.0);
}

#if FAR_FIELD && CULL_LEVEL == 2
// |g1|, |g2| and |g2'| at rho (far_field.glsl's header; src/far_field.rs, kernel_magnitudes),
// as bounded ratios times powers of 1/rho so that nothing overflows below rho = 1e4.
void far_magnitudes(float rho, float a, float b, float c, out float g1, out float g2,
                    out float g3) {
    float u = 1.0 / rho;
    float v = 1.0 / ((a * rho + b) * rho + c);
    float s1 = ((3.0 * a * rho + 2.0 * b) * rho + c) * v;
    float n2 = ((15.0 * a * a * rho + 21.0 * a * b) * rho + (10.0 * a * c + 8.0 * b * b)) *
                   rho * rho + (9.0 * b * c * rho + 3.0 * c * c);
    float n3 = ((((105.0 * a * a * a * rho + 228.0 * a * a * b) * rho
                 + (105.0 * a * a * c + 177.0 * a * b * b)) * rho
                + (192.0 * a * b * c + 48.0 * b * b * b)) * rho
               + (63.0 * a * c * c + 87.0 * b * b * c)) * rho * rho
             + (60.0 * b * c * c * rho + 15.0 * c * c * c);
    float u3 = u * u * u;
    g1 = s1 * u3 * v;
    g2 = n2 * v * v * (u3 * u * u) * v;
    g3 = n3 * v * v * v * (u3 * u3) * v;
}

// Whether light L may join this tile's far field, and if so R, per channel of L_d, the bound
// of what that costs at any pixel of the tile (the lighting pass multiplies it by k_d): the
// expansion's remainder (far_field.glsl, eq:far-remainder) plus the rounding of its f32
// accumulation (partial sums of at most lights / WG + 1 + WG terms), of its evaluation and of
// p - p0. Eligible: a point light without a range, no nearer than rho0 > 0 and no farther than
// 1e4 from the tile's box, in front of every tangent plane of the tile (n . (y - p) > 0 at
// every pixel, so max(0, n . l) never clamps).
bool far_remainder(Light L, Bounds t, out vec3 R) {
    R = vec3(0.0);
    if (uint(L.position_type.w) != LIGHT_POINT || light_range(L) > 0.0) return false;
    vec3 P = L.position_type.xyz;
    float slack = box_slack(P, P, t);
    vec3 gap = max(max(t.bmin - P, P - t.bmax), vec3(0.0));
    float rho0;
    dir_and_length(gap, rho0);
    rho0 = rho0 * (1.0 - 1e-5) - slack;
    float rho1 = farthest(P, t) * (1.0 + 1e-5) + slack;
    if (!(rho0 > 0.0) || !(rho1 < 1e4)) return false;
    // In front at every pixel: n . (y - p) = n . (y - c) - n . (p - c) >= the smallest
    // n . (y - c) over the box of normals - nd (which, unlike the box of points, knows that a
    // flat tile is flat).
    float slack_c = box_slack(t.c, t.c, t);
    float nd = t.nd * (1.0 + 1e-5) + 2.0 * slack_c;
    vec3 vc = P - t.c;
    vec3 nlo = min(t.nmin * vc, t.nmax * vc), nhi = max(t.nmin * vc, t.nmax * vc);
    float front = nlo.x + nlo.y + nlo.z - nd;
    float margin = 1e-4 * (length(vc) + nd) + 2.0 * slack;
    if (!(front > margin)) return false;
    float a = L.diffuse_a.w, b = L.specular_b.w, c = LIGHT_C(L);
    float p0 = (a * rho0 + b) * rho0 + c;
    if (!(p0 > 2.0 * ATTENUATION_FLOOR)) return false;
    // |g1|, |g2|, |g2'| at rho0 (each falls with rho), as bounded ratios times powers of 1/rho0
    float u = 1.0 / rho0, v = 1.0 / p0;
    float g1, g2, g3, g1f, g2f, g3f;
    far_magnitudes(rho0, a, b, c, g1, g2, g3);
    far_magnitudes(rho1, a, b, c, g1f, g2f, g3f);
    // (rounding: values used as upper bounds up, as lower bounds down)
    g1 *= 1.0 + 1e-4;
    g2 *= 1.0 + 1e-4;
    g3 *= 1.0 + 1e-4;
    g2f *= 1.0 - 1e-4;
    g3f *= 1.0 - 1e-4;
    // The third derivative of n . F along delta = p - c (src/far_field.rs, remainder_parts),
    // bounded with the tile's own largest |n . delta| (nd) and |delta| (dm), |n . r| <=
    // |n . (y - c)| + nd over the box of normals, |r . delta| <= rho1 dm, and the two
    // opposite-signed n . r terms together: |delta|^3 (n.r) sigma rho (3 g2 - C rho^2 sigma^2),
    // C = |g2'| / rho, |sigma| <= 1, at most rho1 max(sigma* (K1 - K2 sigma*^2),
    // C(rho0) rho1^2 - 3 g2(rho1)) with K1 = 3 g2(rho0), K2 = C(rho1) rho0^2.
    float delta = t.dm * (1.0 + 1e-5) + 2.0 * slack_c;
    float nr = max(abs(nlo.x + nlo.y + nlo.z), abs(nhi.x + nhi.y + nhi.z)) * (1.0 + 1e-5)
             + nd + 1e-5 * length(vc);
    float d2 = delta * delta, d3 = d2 * delta;
    float k1 = 3.0 * g2, k2 = g3f / rho1 * rho0 * rho0;
    float sigma = k2 > 0.0 ? min(sqrt(k1 / (3.0 * k2)), 1.0) : 1.0;
    float joint = max(max(sigma * (k1 - k2 * sigma * sigma), g3 * u * rho1 * rho1 - 3.0 * g2f),
                      0.0) * (1.0 + 1e-4);
    float third = 3.0 * g1 * nd * d2 + 3.0 * g2 * nd * rho1 * rho1 * d2 + nr * rho1 * joint * d3;  // eq:far-remainder
    float remainder = third / 6.0;
    // The Taylor polynomial's terms, for the rounding: |F| <= att, |J| <= h + |g1| rho^2,
    // |H| <= 3 |g1| rho + |g2| rho^3.
    float m1 = u * v + g1 * rho1 * rho1;
    float m2 = 3.0 * g1 * rho1 + g2 * rho1 * rho1 * rho1;
    // The additions a term's rounding passes through: its block (FAR_BLOCK), the blocks of
    // an invocation's at most counts / WG + 1 lights, the tree's groups, the workgroup's WG.
    float terms = float(FAR_BLOCK + (frame.counts.x / WG + 1u) / FAR_BLOCK + 2u + WG);
    float rounding = (v + m1 * delta + 0.5 * m2 * delta * delta) * (2e-5 + terms * 6e-8)
                   + m1 * box_slack(t.c, t.c, t);
    float k = (remainder + rounding) * (1.0 + 1e-4);
    R = k * L.diffuse_a.rgb;
    return finite_f32(k) && finite_f32(R.x + R.y + R.z);
}
#endif

#if FAR_FIELD && CULL_LEVEL == 2
// The sum over the workgroup of every invocation's expansion, one channel at a time, into
// s_far (rounding: a blocked sum per invocation, then WG partial sums, which the remainders'
// margins cover). Every invocation must call it.
void reduce_far(FarAcc acc) {
    uint tid = gl_LocalInvocationIndex;
    for (uint ch = 0u; ch < 3u; ++ch) {
        for (uint k = 0u; k < FAR_TERMS; ++k) s_part[k * WG + tid] = acc.c[ch][k];
        barrier();
        if (tid < FAR_TERMS) {
            float sum = 0.0;
            for (uint k = 0u; k < WG; ++k) sum += s_part[tid * WG + k];
            s_far[ch * FAR_TERMS + tid] = sum;
        }
        barrier();
    }
}
#endif

#if LIGHT_TREE && CULL_LEVEL == 2
// Whether hierarchy node N may join this tile's far field as a group, and if so R, per
// channel of L_d, the bound of what that costs at any pixel (the lighting pass multiplies it
// by k_d): the group expansion's remainder (eq:far-group-remainder; src/far_field.rs,
// group_remainder) plus the rounding of its f32 terms, accumulation and evaluation. As for
// one light (far_remainder): point lights without a range, one attenuation (the host's
// flag), the node's box no nearer than rho0 > 0 and no farther than 1e4 from the tile's box,
// and in front of every tangent plane of the tile. The third derivative of n . F along
// e = s - delta (s = y - Y, delta = p - c) is bounded per light by
//   |e|^2 ne (3 |g1| + 3 |g2| rho1^2) + |e|^3 nr rho1 (3 |g2| + |g2'| rho1),
// ne >= |n . e| (ns + nd), |e| <= |s| + dm, summed through the node's moments of |s|.
// `members`: the bound of expanding each light about its own position instead (s = 0: the
// per-light remainder over the node's box, summed), for a leaf whose lights are added one by
// one.
bool node_remainder(Node N, Bounds t, bool members, out vec3 R) {
    R = vec3(0.0);
    if (N.centre_flags.w != 1.0) return false;
    vec3 lo = N.run.box_min.xyz, hi = N.run.box_max_la.xyz;
    float slack = box_slack(lo, hi, t);
    vec3 gap = max(max(t.bmin - hi, lo - t.bmax), vec3(0.0));
    float rho0;
    dir_and_length(gap, rho0);
    rho0 = rho0 * (1.0 - 1e-5) - slack;
    float rho1;
    dir_and_length(max(abs(hi - t.bmin), abs(lo - t.bmax)), rho1);
    rho1 = rho1 * (1.0 + 1e-5) + slack;
    if (!(rho0 > 0.0) || !(rho1 < 1e4)) return false;
    float slack_c = box_slack(t.c, t.c, t);
    float nd = t.nd * (1.0 + 1e-5) + 2.0 * slack_c;
    // n . (y - c) over the boxes of normals and of the node's lights (interval products)
    vec3 vlo = lo - t.c, vhi = hi - t.c;
    vec3 m0 = min(min(t.nmin * vlo, t.nmin * vhi), min(t.nmax * vlo, t.nmax * vhi));
    vec3 m1 = max(max(t.nmin * vlo, t.nmin * vhi), max(t.nmax * vlo, t.nmax * vhi));
    float ilo = m0.x + m0.y + m0.z, ihi = m1.x + m1.y + m1.z;
    float vmag = length(max(abs(vlo), abs(vhi)));
    float margin = 1e-4 * (vmag + nd) + 2.0 * slack;
    if (!(ilo - nd > margin)) return false;
    float nr = max(abs(ilo), abs(ihi)) * (1.0 + 1e-5) + nd + 1e-5 * vmag;
    // |n . s| over the normals and the offsets s in the node's box about Y
    vec3 Y = N.centre_flags.xyz;
    vec3 slo = lo - Y, shi = hi - Y;
    vec3 s0 = min(min(t.nmin * slo, t.nmin * shi), min(t.nmax * slo, t.nmax * shi));
    vec3 s1 = max(max(t.nmin * slo, t.nmin * shi), max(t.nmax * slo, t.nmax * shi));
    float ns = max(abs(s0.x + s0.y + s0.z), abs(s1.x + s1.y + s1.z)) * (1.0 + 1e-5)
             + 1e-5 * length(max(abs(slo), abs(shi))) + slack;
    // Members: each light expanded about its own r0 (far_accumulate), s = 0 for each.
    float ne = members ? nd : ns + nd;
    float a = N.att.x, b = N.att.y, c = N.att.z;
    float p0 = (a * rho0 + b) * rho0 + c;
    if (!(p0 > 2.0 * ATTENUATION_FLOOR)) return false;
    float u = 1.0 / rho0, v = 1.0 / p0;
    float g1, g2, g3;
    far_magnitudes(rho0, a, b, c, g1, g2, g3);
    g1 *= 1.0 + 1e-4;
    g2 *= 1.0 + 1e-4;
    g3 *= 1.0 + 1e-4;
    float dm = t.dm * (1.0 + 1e-5) + 2.0 * slack_c;
    float k2 = (3.0 * g1 + 3.0 * g2 * rho1 * rho1) * ne;          // eq:far-group-remainder
    float k3 = nr * rho1 * (3.0 * g2 + g3 * rho1);
    // |F|, |J|, |H| at r0 (for the rounding), as in far_remainder
    float mj = u * v + g1 * rho1 * rho1;
    float mh = 3.0 * g1 * rho1 + g2 * rho1 * rho1 * rho1;
    // The additions a term's rounding passes through (FarSum): its block, the blocks of what
    // one invocation's walk takes (depth first it may take any part of the tree: at most
    // every light and node once), the sum with the flat lights', the workgroup's WG.
    uint taken = frame.counts.x + uint(nodes.length());
    float terms = float(FAR_BLOCK + taken / FAR_BLOCK + 2u + WG);
    float rel = 2e-5 + terms * 6e-8;
    for (uint ch = 0u; ch < 3u; ++ch) {
        vec4 m = N.abs_w[ch];   // sum w |s|, w |s|^2, w |s|^3, w
        if (members) m.xyz = vec3(0.0);
        float e2 = m.y + 2.0 * dm * m.x + dm * dm * m.w;
        float e3 = m.z + 3.0 * dm * m.y + 3.0 * dm * dm * m.x + dm * dm * dm * m.w;
        float rem = (k2 * e2 + k3 * e3) / 6.0;
        // the terms' sizes: W (|F| + |J| dm + |H| dm^2 / 2) plus the moments' corrections
        // |J| |S1| + |H| (|M2| / 2 + |S1| dm), |S1| <= sum w |s|, |M2| <= sum w |s|^2
        float size = m.w * (v + mj * dm + 0.5 * mh * dm * dm) + mj * m.x
                   + mh * (0.5 * m.y + m.x * dm);
        R[ch] = (rem + size * rel + m.w * mj * slack_c) * (1.0 + 1e-4);
    }
    return finite_f32(R.x + R.y + R.z);
}

const uint NODE_ZERO = 0u;   // adds exactly 0 to every pixel of the tile
const uint NODE_TAKE = 1u;   // left out: dropped with its bound, or into the far field
const uint NODE_OPEN = 2u;   // its children (or, a leaf, its lights) are looked at
const uint NODE_MEMBERS = 3u;   // a leaf whose lights each join the far field

// What becomes of node N at threshold tau: as for one light (verdict), leaving it out costs
// its whole bound (run_bound, dropped) or, where the far field may take it, its remainder in
// place of its diffuse part (ambient and specular still dropped with their bounds),
// whichever is smaller; it is left out where that cost is at most tau.
uint node_verdict(Node N, Bounds t, float tau, out vec3 A, out vec3 D, out vec3 S,
                  out bool far) {
    far = false;
    float one;
    bool ok = run_bound(N.run, t, one, A, D, S);
    if (!ok) return NODE_OPEN;
    float cost = scalar_bound(A, D, S, t);
    if (cost == 0.0) return NODE_ZERO;
    vec3 R;
    if (node_remainder(N, t, false, R)) {
        float f = scalar_bound(A, R, S, t);
        if (f < cost) {
            cost = f;
            D = R;
            far = true;
        }
    }
    if (finite_f32(cost) && cost <= tau) return NODE_TAKE;
    // A leaf may still go whole into the far field light by light (its 32 lights' own
    // expansions cost less than the group's, and need no verdicts one by one).
    if (N.links.y == 0u && node_remainder(N, t, true, R)) {
        float f = scalar_bound(A, R, S, t);
        if (finite_f32(f) && f <= tau) {
            D = R;
            return NODE_MEMBERS;
        }
    }
    return NODE_OPEN;
}

// What node_verdict decides for node idx, carried out by this invocation: a node left out
// adds its cost to (da, dd, ds) and, in the far field, to `acc`; an opened leaf goes into
// s_near. Returns whether its children are to be looked at.
bool walk_node(uint idx, Bounds t, float tau, inout vec3 da, inout vec3 dd, inout vec3 ds,
               inout FarSum acc, inout uint far_nodes) {
    Node N = nodes[idx];
    vec3 A, D, S;
    bool far;
    uint v = node_verdict(N, t, tau, A, D, S, far);
    if (v == NODE_TAKE || v == NODE_MEMBERS) {
        da += A;
        dd += D;
        ds += S;
        if (v == NODE_MEMBERS) {
            for (uint j = 0u; j < N.links.w; ++j) {
                far_sum_light(lights[N.links.z + j], t.c, acc);
            }
            far_nodes += 1u;
        } else if (far) {
            far_sum_group(N, t.c, acc);
            far_nodes += 1u;
        }
        return false;
    }
    if (v == NODE_OPEN && N.links.y == 0u) {
        uint slot = atomicAdd(s_near_n, 1u);
        if (slot < TREE_NEAR) {
            s_near[slot] = idx;
        } else {
            s_walk_fail = 1u;
        }
        return false;
    }
    return v == NODE_OPEN;
}

// One walk of the hierarchy at threshold tau: waves of nodes from the roots, breadth first,
// each invocation taking nodes of the wave (walk_node) and putting the children of those it
// opens into the next wave; where the next wave is full, the invocation walks that node's
// subtree itself, depth first (a private stack of TREE_STACK). s_walk_fail: s_near or a stack
// would overflow (the tile then tests every light instead): returned, once every invocation
// has read it (the next walk resets it).
const uint TREE_STACK = 40u;
bool walk_tree(Bounds t, float tau, inout vec3 da, inout vec3 dd, inout vec3 ds,
               inout FarSum acc, inout uint far_nodes) {
    uint tid = gl_LocalInvocationIndex;
    if (tid == 0u) {
        s_wave_n[0] = min(pc.roots_count, TREE_WAVE);
        s_wave_n[1] = 0u;
        s_near_n = 0u;
        s_walk_fail = pc.roots_count > TREE_WAVE ? 1u : 0u;
    }
    for (uint k = tid; k < min(pc.roots_count, TREE_WAVE); k += WG) {
        s_wave[0][k] = pc.roots_first + k;
    }
    barrier();
    uint cur = 0u;
    while (true) {
        uint n = min(s_wave_n[cur], TREE_WAVE);
        bool stop = n == 0u || s_walk_fail != 0u;
        barrier();   // every invocation has read them before any may set s_walk_fail
        if (stop) break;
        for (uint i = tid; i < n; i += WG) {
            uint idx = s_wave[cur][i];
            if (idx == ~0u) continue;   // a place reserved by a node that did not fit
            Node N = nodes[idx];
            if (!walk_node(idx, t, tau, da, dd, ds, acc, far_nodes)) continue;
            uint base = atomicAdd(s_wave_n[1u - cur], N.links.y);
            if (base + N.links.y <= TREE_WAVE) {
                for (uint j = 0u; j < N.links.y; ++j) s_wave[1u - cur][base + j] = N.links.x + j;
                continue;
            }
            for (uint j = base; j < TREE_WAVE; ++j) s_wave[1u - cur][j] = ~0u;
            // depth first from here
            uint stack[TREE_STACK];
            uint top = 0u;
            for (uint j = 0u; j < N.links.y; ++j) stack[top++] = N.links.x + j;
            // (llvmpipe ends a loop after 65,535 iterations: a walk that long fails instead)
            for (uint steps = 0u; top > 0u; ++steps) {
                if (steps >= 60000u) {
                    s_walk_fail = 1u;
                    break;
                }
                uint m = stack[--top];
                if (!walk_node(m, t, tau, da, dd, ds, acc, far_nodes)) continue;
                uvec4 links = nodes[m].links;
                if (top + links.y > TREE_STACK) {
                    s_walk_fail = 1u;
                    break;
                }
                for (uint j = 0u; j < links.y; ++j) stack[top++] = links.x + j;
            }
        }
        barrier();
        if (tid == 0u) s_wave_n[cur] = 0u;
        barrier();
        cur = 1u - cur;
    }
    barrier();
    bool failed = s_walk_fail != 0u;
    uint near = s_near_n;
    barrier();
    if (tid == 0u) s_near_n = min(near, TREE_NEAR);
    return failed;
}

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

#endif

// What becomes of one candidate light. Passes A and B both ask this, so their counts agree
// by construction.
const uint VERDICT_SKIP = 0u;   // an ambient light: folded into frame.ambient
const uint VERDICT_KEEP = 1u;
const uint VERDICT_DROP = 2u;   // bound 0, or below the cutoff
const uint VERDICT_BIN = 3u;    // budget: droppable, in bin (verdict - VERDICT_BIN)

uint bin_of(float b, float limit);

uint verdict(Light L, Bounds t, float limit, out vec3 A, out vec3 D, out vec3 S, out bool far) {
    A = vec3(0.0);
    D = vec3(0.0);
    S = vec3(0.0);
    far = false;
    if (uint(L.position_type.w) == LIGHT_AMBIENT) return VERDICT_SKIP;
    bool keep = light_bound(L, t, A, D, S);
    float bound = scalar_bound(A, D, S, t);
#if FAR_FIELD && CULL_LEVEL == 2
    // Leaving the light out costs its whole bound (dropped), or, where it may join the far
    // field, the expansion's remainder in place of its diffuse part (ambient and specular
    // are still dropped with their bounds): whichever is smaller.
    vec3 R;
    if (!keep && pc.mode == CULL_BUDGET && far_remainder(L, t, R)) {
        float f = scalar_bound(A, R, S, t);
        if (f < bound) {
            D = R;
            bound = f;
            far = true;
        }
    }
#endif
    if (keep || !finite_f32(bound)) return VERDICT_KEEP;  // an overflowed bound certifies nothing
    if (pc.mode == CULL_CUTOFF) return bound < limit ? VERDICT_DROP : VERDICT_KEEP;
    if (bound == 0.0) return VERDICT_DROP;
    if (pc.mode == CULL_BUDGET && bound < limit) return VERDICT_BIN + bin_of(bound, limit);
    return VERDICT_KEEP;
}

// Budget bin of a bound b in (0, limit): ceil(log2(b / limit)) counted down from 0.
uint bin_of(float b, float limit) {
    int e = int(ceil(log2(b / limit)));
    return uint(clamp(-e, 0, int(BINS) - 1));
}

float bin_edge(uint k, float limit) {
    return limit * exp2(-float(k));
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
// g_first), or the leaves the hierarchy walk opened (s_near, sorted: leaf k holds lights
// 32k ..).
const uint FROM_ALL = 0u;
const uint FROM_PARENT = 1u;
const uint FROM_TREE = 2u;
uint g_source = FROM_ALL;
uint g_first = 0u;


// Candidate c of a tile (g_source).
uint candidate(uint c) {
#if LIGHT_TREE && CULL_LEVEL == 2
    if (g_source == FROM_TREE) return s_near[c / RUN] * RUN + c % RUN;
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

void main() {
    uint tid = gl_LocalInvocationIndex;
    uvec2 tile = gl_WorkGroupID.xy;
    uvec2 origin = tile * pc.tile_px;
    uvec2 size = frame.counts.yz;
    uint pixels = pc.tile_px * pc.tile_px;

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

#if SLICES > 1
    // The depth range of the tile's lit points (slices divide it).
    for (uint k = tid; k < pixels; k += WG) {
        uvec2 px = origin + uvec2(k % pc.tile_px, k / pc.tile_px);
        if (any(greaterThanEqual(px, size))) continue;
        uvec4 ids = load_ids(ivec2(px));
        if (ids.x == 0u || ids.w != SHADING_PHONG) continue;
        float z = -load_position(ivec2(px)).z;
        atomicMin(s_zmin, fkey(z));
        atomicMax(s_zmax, fkey(z));
    }
    barrier();
    float zmin = unkey(s_zmin), zmax = unkey(s_zmax);
#endif

    // Per slice: the boxes of points and normals, and the brightest material.
    for (uint k = tid; k < pixels; k += WG) {
        uvec2 px = origin + uvec2(k % pc.tile_px, k / pc.tile_px);
        if (any(greaterThanEqual(px, size))) continue;
        uvec4 ids = load_ids(ivec2(px));
        if (ids.x == 0u || ids.w != SHADING_PHONG) continue;
        vec3 p = load_position(ivec2(px));
        // normalized as the lighting pass does, so the box holds the normals it uses
        vec3 n = normalize_or_zero(load_normal(ivec2(px)));
        uint slice = 0u;
#if SLICES > 1
        // Slices of equal ratio in depth (zmin > 0: points lie in front of the camera).
        if (zmax > zmin && zmin > 0.0) {
            float t = log2(-p.z / zmin) / log2(zmax / zmin);
            slice = uint(clamp(int(t * float(SLICES)), 0, SLICES - 1));
        }
        imageStore(cluster_image, ivec2(px), uvec4(slice));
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

#if SLICES == 1
    // One slice: its box gives the depth range (view space looks down -z).
    float zmin = -unkey(s_red[5]), zmax = -unkey(s_red[2]);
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
        specular_cones(t);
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
            uvec2 px = origin + uvec2(k % pc.tile_px, k / pc.tile_px);
            if (any(greaterThanEqual(px, size))) continue;
            uvec4 ids = load_ids(ivec2(px));
            if (ids.x == 0u || ids.w != SHADING_PHONG) continue;
            vec3 p = load_position(ivec2(px));
            vec3 n = normalize_or_zero(load_normal(ivec2(px)));
#if SLICES > 1
            uint own = 0u;   // the slice of the pass that built the boxes
            if (zmax > zmin && zmin > 0.0) {
                float ts = log2(-p.z / zmin) / log2(zmax / zmin);
                own = uint(clamp(int(ts * float(SLICES)), 0, SLICES - 1));
            }
            if (own != slice) continue;
#endif
            atomicMax(s_nd, fkey(abs(dot(n, p - t.c))));
            atomicMax(s_dm, fkey(length(p - t.c)));
        }
        barrier();
        t.nd = unkey(s_nd);
        t.dm = unkey(s_dm);
#endif
#if LIGHT_TREE && CULL_LEVEL == 2
        // The hierarchy: find the threshold tau at which the nodes left out (dropped or into
        // the far field as groups) cost at most TREE_SHARE of the budget, walking again with
        // a smaller tau where they cost more (the cost of a cut falls about like tau^(3/5):
        // docs/many-lights.md, "Light hierarchy"); the lights of the leaves it opens are this
        // tile's candidates, tested one by one as before with what the walk left of the
        // budget. Where no walk fits (or one overflows its arrays), every light is a candidate.
        g_source = FROM_ALL;
        candidates = frame.counts.x;
        uint tree_nodes = 0u;
        for (uint k = tid; k < 3u * FAR_TERMS; k += WG) s_tree_far[k] = 0.0;
        if (tid == 0u) s_far_count = 0u;
        barrier();
        if (pc.mode == CULL_BUDGET && pc.roots_count > 0u) {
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
                    pa = tot[0];
                    pd = tot[1];
                    ps = tot[2];
                    reduce_far(far_sum_result(tacc));
                    for (uint k = tid; k < 3u * FAR_TERMS; k += WG) s_tree_far[k] = s_far[k];
                    atomicAdd(s_far_count, fn);
                    barrier();
                    tree_nodes = s_far_count;
                    uint n = s_near_n;
                    sort_near(n);
                    g_source = FROM_TREE;
                    uint leaves = (frame.counts.x + RUN - 1u) / RUN;
                    candidates = n * RUN;
                    if (n > 0u && s_near[n - 1u] == leaves - 1u) {
                        candidates -= leaves * RUN - frame.counts.x;
                    }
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
        if (tid == 0u && tree_nodes > 0u) {
            atomicAdd(counters.z, tree_nodes);
        }
        if (tid == 0u) atomicAdd(counters.w, 1u);
        // (y's bit 0 flags an overflow; the rest counts the records that fell back)
        if (tid == 0u && g_source != FROM_TREE) atomicAdd(counters.y, 2u);
        barrier();
#endif
        // A relative budget: the certified lower bound of every pixel's value, the sum of the
        // candidates' lower bounds (every term is >= 0, so a sum over any subset of the lights
        // bounds the whole from below; smallest channel), at level 2 at least its super
        // tile's (which holds for each of its pixels), and the budget max(E, R * lower).
        float lower = 0.0;
        if (pc.mode == CULL_BUDGET && pc.relative > 0.0) {
            vec3 lo = vec3(0.0);
            for (uint c = tid; c < candidates; c += WG) {
                lo += light_lower(lights[candidate(c)], t);
            }
            workgroup_sums(lo, vec3(0.0), vec3(0.0), candidates, false);
            vec3 total = vec3(s_total[0], s_total[1], s_total[2])
                       + t.ka_min * frame.ambient.rgb * (1.0 - 1e-5);
            lower = min(min(total.x, total.y), total.z);
            barrier();
            if (g_source == FROM_PARENT) lower = max(lower, parent.dropped_d.w);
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
