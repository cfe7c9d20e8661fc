// cull.comp: light culling with a certified bound. One workgroup per tile builds the list of
// lights its pixels evaluate, and the bound of what the dropped lights would have added.
//
// For a light and a tile (or cluster) whose lit surface points lie in the view-space box B,
// with normals in the box N and materials no brighter than k_a, k_d, k_s (per channel maxima
// over the tile), the contribution at any pixel of the tile is at most (lighting.glsl's I with
// max(0, l.n) <= 1 and max(0, r.v)^alpha <= 1):
//
//   att(d_min) * spot_max * (k_a L_a + k_d lambert_max L_d + k_s L_s)
//
// lambert_max = min(1, max over B, N of n . (P - p) / d_min) bounds l.n (unit normals).
// d_min: distance from the light to B (att decreases with d since a, b, c >= 0); spot_max:
// (cos of the smallest angle between the spot axis and B's bounding sphere)^e, and exactly 0
// when the whole sphere lies outside the cone; a light with L_a = 0 that lies behind every
// surface of the tile (max over B, N of n . (P - p) < 0) contributes exactly 0 as well.
//
// Which lights may go (push constant `mode`):
//   CULL_EXACT   only those whose bound is exactly 0 (cone misses, behind with no ambient);
//   CULL_CUTOFF  also any whose own bound is below `limit` (the anchors' finite ranges);
//   CULL_BUDGET  the smallest bounds first, while their sum stays <= `limit`: the bounds are
//                binned by powers of two of limit (a bin counts at its upper edge), and every
//                bin is dropped whose cumulative sum fits.
// Directional lights are always kept; ambient lights are folded into frame.ambient.
//
// Two levels: level 1 culls all lights for super tiles of CULL_TILE_PX pixels, level 2 culls a
// parent's list for tiles (and, with SLICES > 1, depth slices of a tile: clusters). The dropped
// sums of level 2 include the parent's. A budget gives level 1 half of itself, level 2 the rest.
//
// No cap: a tile's list is allocated from one counter after counting. Where the list buffer is
// too small the tile is flagged TILE_OVERFLOW and keeps no list: its pixels evaluate the
// parent's list (or every light), so nothing is ever dropped silently; the host grows the
// buffer for the next frame.

#version 450
#extension GL_GOOGLE_include_directive : require

#include "common.glsl"
#include "lighting.glsl"

layout(local_size_x = 256) in;

layout(set = 0, binding = 0, rgba32f) uniform readonly image2D g_position;
layout(set = 0, binding = 1, rgba32f) uniform readonly image2D g_normal;
layout(set = 0, binding = 2, rgba32ui) uniform readonly uimage2D g_ids;
layout(set = 0, binding = 3, std430) readonly buffer Materials { Material materials[]; };
layout(set = 0, binding = 4, std430) readonly buffer Lights { Light lights[]; };
layout(set = 0, binding = 5, std140) uniform FrameBlock { Frame frame; };
layout(set = 0, binding = 6, std430) buffer Tiles { Tile tiles[]; };
layout(set = 0, binding = 7, std430) buffer Lists { uint lists[]; };
// x: list entries allocated; y: 1 if any tile overflowed
layout(set = 0, binding = 8, std430) buffer Counters { uvec4 counters; };
// which slice each pixel belongs to (level 2 with SLICES > 1)
layout(set = 0, binding = 9, r32ui) uniform writeonly uimage2D cluster_image;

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
} pc;

const uint BINS = 48u;  // budget bins: upper edges limit * 2^0 .. limit * 2^-47

// Order-preserving map of floats to uints, for atomicMin/atomicMax in shared memory.
uint fkey(float f) {
    uint b = floatBitsToUint(f);
    return (b & 0x80000000u) != 0u ? ~b : b | 0x80000000u;
}
float unkey(uint k) {
    return uintBitsToFloat((k & 0x80000000u) != 0u ? k & 0x7fffffffu : ~k);
}

// Per slice: box of points (0-5), of normals (6-11), material maxima (12-20), pixels (21).
const uint FIELDS = 22u;
shared uint s_red[SLICES * FIELDS];
shared uint s_zmin, s_zmax;
shared uint s_bins[BINS];
shared uint s_kept, s_cursor, s_offset, s_flags;
shared float s_drop_limit;
shared vec3 s_sum[256];

struct Bounds {
    vec3 bmin, bmax, nmin, nmax, ka, kd, ks;
};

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
    float scale = max(max(max(abs(P.x), abs(P.y)), abs(P.z)),
                      max(max(abs(t.bmin.x), abs(t.bmin.y)), abs(t.bmin.z)));
    scale = max(scale, max(max(abs(t.bmax.x), abs(t.bmax.y)), abs(t.bmax.z)));
    float slack = 8.0 * 1.1920929e-7 * scale;          // rounding of P - p in the lighting
    vec3 gap = max(max(t.bmin - P, P - t.bmax), vec3(0.0));
    float d;
    dir_and_length(gap, d);
    d = max(d - slack, 0.0);
    float att = 1.0 / max((L.diffuse_a.w * d + L.specular_b.w) * d + L.c_pad.x, ATTENUATION_FLOOR);
    att *= 1.0 + 1e-5;
    float spot = 1.0;
    if (type == LIGHT_SPOT) {
        vec3 c = 0.5 * (t.bmin + t.bmax);
        float r = 0.5 * length(t.bmax - t.bmin) + slack;
        float dist;
        vec3 w = dir_and_length(c - P, dist);
        float cos_max = 1.0;
        if (dist > r) {
            float axis = acos(clamp(dot(L.direction_cos.xyz, w), -1.0, 1.0));
            float spread = asin(clamp(r / dist, 0.0, 1.0));
            cos_max = cos(max(axis - spread - 1e-3, 0.0));  // 1e-3 rad: acos/asin rounding
        }
        spot = cos_max >= L.direction_cos.w - 1e-4 ? pow_pos(min(cos_max + 1e-4, 1.0),
                                                             L.ambient_exponent.w) : 0.0;
    }
    // Behind every surface point: max over the boxes of n . (P - p) < 0 (interval products).
    vec3 lo = P - t.bmax, hi = P - t.bmin;
    vec3 m = max(max(t.nmin * lo, t.nmin * hi), max(t.nmax * lo, t.nmax * hi));
    float upper = m.x + m.y + m.z;
    vec3 nmag = max(abs(t.nmin), abs(t.nmax));
    vec3 tmag = max(abs(lo), abs(hi));
    float margin = 1e-4 * dot(nmag, tmag);
    bool behind = upper < -margin;
    // The diffuse factor: l.n = n.(P - p) / |P - p| <= upper / d_min for unit normals.
    float lambert = d > 0.0 ? clamp((max(upper, 0.0) + margin) / d, 0.0, 1.0) : 1.0;
    float s = att * spot;
    if (!(s > 0.0)) {
        return false;
    }
    s = min(s, F32_MAX);
    A = s * L.ambient_exponent.rgb;
    if (!behind) {
        D = (s * lambert) * L.diffuse_a.rgb;
        S = s * L.specular_b.rgb;
    }
    return false;
}

bool finite_f32(float x) {
    return (floatBitsToUint(x) & 0x7f800000u) != 0x7f800000u;  // bits: NaN-safe on lavapipe
}

float scalar_bound(vec3 A, vec3 D, vec3 S, Bounds t) {
    vec3 b = t.ka * A + t.kd * D + t.ks * S;
    return max(max(b.x, b.y), b.z);
}

// What becomes of one candidate light. Passes A and B both ask this, so their counts agree
// by construction.
const uint VERDICT_SKIP = 0u;   // an ambient light: folded into frame.ambient
const uint VERDICT_KEEP = 1u;
const uint VERDICT_DROP = 2u;   // bound 0, or below the cutoff
const uint VERDICT_BIN = 3u;    // budget: droppable, in bin (verdict - VERDICT_BIN)

uint bin_of(float b, float limit);

uint verdict(Light L, Bounds t, float limit, out vec3 A, out vec3 D, out vec3 S) {
    A = vec3(0.0);
    D = vec3(0.0);
    S = vec3(0.0);
    if (uint(L.position_type.w) == LIGHT_AMBIENT) return VERDICT_SKIP;
    bool keep = light_bound(L, t, A, D, S);
    float bound = scalar_bound(A, D, S, t);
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

void main() {
    uint tid = gl_LocalInvocationIndex;
    uvec2 tile = gl_WorkGroupID.xy;
    uvec2 origin = tile * pc.tile_px;
    uvec2 size = frame.counts.yz;
    uint pixels = pc.tile_px * pc.tile_px;

    for (uint k = tid; k < SLICES * FIELDS; k += 256u) {
        uint f = k % FIELDS;
        // minima start at +max, maxima at -max, pixel counts at 0
        bool is_min = f < 3u || (f >= 6u && f < 9u);
        s_red[k] = f == 21u ? 0u : fkey(is_min ? F32_MAX : -F32_MAX);
    }
    if (tid == 0u) {
        s_zmin = fkey(F32_MAX);
        s_zmax = fkey(-F32_MAX);
    }
    barrier();

    // The depth range of the tile's lit points (slices divide it).
    for (uint k = tid; k < pixels; k += 256u) {
        uvec2 px = origin + uvec2(k % pc.tile_px, k / pc.tile_px);
        if (any(greaterThanEqual(px, size))) continue;
        uvec4 ids = imageLoad(g_ids, ivec2(px));
        if (ids.x == 0u || ids.w != SHADING_PHONG) continue;
        float z = -imageLoad(g_position, ivec2(px)).z;
        atomicMin(s_zmin, fkey(z));
        atomicMax(s_zmax, fkey(z));
    }
    barrier();
    float zmin = unkey(s_zmin), zmax = unkey(s_zmax);

    // Per slice: the boxes of points and normals, and the brightest material.
    for (uint k = tid; k < pixels; k += 256u) {
        uvec2 px = origin + uvec2(k % pc.tile_px, k / pc.tile_px);
        if (any(greaterThanEqual(px, size))) continue;
        uvec4 ids = imageLoad(g_ids, ivec2(px));
        if (ids.x == 0u || ids.w != SHADING_PHONG) continue;
        vec3 p = imageLoad(g_position, ivec2(px)).xyz;
        // normalized as the lighting pass does, so the box holds the normals it uses
        vec3 n = normalize_or_zero(imageLoad(g_normal, ivec2(px)).xyz);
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
        }
        atomicAdd(s_red[b + 21u], 1u);
    }
    barrier();

    uint tile_index = tile.y * pc.tiles_x + tile.x;
    // The candidates: every light (level 1), or the parent's list.
    Tile parent;
    bool all_lights = true;
    if (pc.parent_base != ~0u) {
        uvec2 pt = tile / pc.parent_ratio;
        parent = tiles[pc.parent_base + pt.y * pc.parent_tiles_x + pt.x];
        all_lights = (parent.list.z & TILE_OVERFLOW) != 0u;
    }
    uint candidates = all_lights ? frame.counts.x : parent.list.y;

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
        }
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
            }
            barrier();
            continue;
        }
        // This level's share of the budget: what the parent's drops left on this tile's
        // brightest material.
        float limit = pc.limit;
        if (pc.mode == CULL_BUDGET && pc.parent_base != ~0u) {
            limit = max(pc.limit - scalar_bound(pa, pd, ps, t), 0.0);
        }

        // Pass A: count the kept lights (and, for a budget, bin the droppable ones).
        if (tid == 0u) {
            s_kept = 0u;
            s_cursor = 0u;
        }
        for (uint k = tid; k < BINS; k += 256u) s_bins[k] = 0u;
        barrier();
        // Each invocation counts its own kept lights; one shared atomic per invocation at the
        // end (shared atomics per light were a large part of the pass on lavapipe).
        uint my_kept = 0u;
        for (uint c = tid; c < candidates; c += 256u) {
            vec3 A, D, S;
            uint v = verdict(lights[all_lights ? c : lists[parent.list.x + c]], t, limit, A, D, S);
            if (v == VERDICT_KEEP) {
                my_kept += 1u;
            } else if (v >= VERDICT_BIN) {
                atomicAdd(s_bins[v - VERDICT_BIN], 1u);
            }
        }
        atomicAdd(s_kept, my_kept);
        barrier();
        if (tid == 0u) {
            // Budget: drop bins from the smallest up while their summed upper edges fit.
            float drop_limit = 0.0;   // budget: the largest bin edge dropped
            uint kept = s_kept;
            if (pc.mode == CULL_BUDGET) {
                float sum = 0.0;
                uint first_dropped = BINS;   // bins >= this index are dropped
                for (int k = int(BINS) - 1; k >= 0; --k) {
                    // 1 + 1e-5: log2's rounding may put a bound a hair above its bin's edge
                    float next = sum + float(s_bins[k]) * bin_edge(uint(k), limit) * (1.0 + 1e-5);
                    if (next > limit) break;
                    sum = next;
                    first_dropped = uint(k);
                }
                for (uint k = 0u; k < first_dropped; ++k) kept += s_bins[k];
                drop_limit = first_dropped < BINS ? bin_edge(first_dropped, limit) : 0.0;
            }
            s_drop_limit = drop_limit;
            uint offset = atomicAdd(counters.x, kept);
            s_flags = 0u;
            if (offset + kept > pc.capacity || offset + kept < offset) {
                s_flags = TILE_OVERFLOW;
                atomicOr(counters.y, 1u);
            }
            s_offset = offset;
            s_kept = kept;
        }
        barrier();
        bool overflow = s_flags != 0u;
        float drop_limit = s_drop_limit;

        // Pass B: write the kept lights, sum the dropped lights' bounds.
        vec3 da = vec3(0.0), dd = vec3(0.0), ds = vec3(0.0);
        // In chunks of 256 candidates: a position within a chunk comes from a shared counter
        // that never passes 256, and the chunk's base advances once per chunk. (One counter for
        // the whole list, without the barriers, was slower on lavapipe: 13.3 s of culling at a
        // million lights against 10.8 s.)
        uint chunks = overflow ? 0u : (candidates + 255u) / 256u;
        if (tid == 0u) s_cursor = 0u;
        uint base_pos = s_offset;
        for (uint chunk = 0u; chunk < chunks; ++chunk) {
            uint c = chunk * 256u + tid;
            bool write = false;
            uint idx = 0u;
            if (c < candidates) {
                idx = all_lights ? c : lists[parent.list.x + c];
                vec3 A, D, S;
                uint v = verdict(lights[idx], t, limit, A, D, S);
                // a budget drops the bins pass A found room for
                bool dropped = v == VERDICT_DROP ||
                               (v >= VERDICT_BIN && bin_edge(v - VERDICT_BIN, limit) <= drop_limit);
                if (dropped) {
                    da += A;
                    dd += D;
                    ds += S;
                } else {
                    write = v != VERDICT_SKIP;
                }
            }
            barrier();
            if (write) {
                lists[base_pos + atomicAdd(s_cursor, 1u)] = idx;
            }
            barrier();
            base_pos += s_cursor;
            barrier();
            if (tid == 0u) s_cursor = 0u;
        }
        // Sum the dropped bounds over the workgroup, one part at a time.
        vec3 parts[3] = vec3[3](da, dd, ds);
        vec3 total[3];
        for (uint part = 0u; part < 3u; ++part) {
            s_sum[tid] = parts[part];
            barrier();
            for (uint stride = 128u; stride > 0u; stride >>= 1) {
                if (tid < stride) s_sum[tid] += s_sum[tid + stride];
                barrier();
            }
            total[part] = s_sum[0];
            barrier();
        }
        if (tid == 0u) {
            Tile r;
            r.list = uvec4(s_offset, overflow ? 0u : s_kept, overflow ? TILE_OVERFLOW : 0u,
                           candidates);
            r.box_min = vec4(t.bmin, zmin);
            r.box_max = vec4(t.bmax, zmax);
            // An overflowed tile keeps nothing of its own: only the parent's drops count.
            r.dropped_a = vec4(pa + (overflow ? vec3(0.0) : total[0]), 0.0);
            r.dropped_d = vec4(pd + (overflow ? vec3(0.0) : total[1]), 0.0);
            r.dropped_s = vec4(ps + (overflow ? vec3(0.0) : total[2]), 0.0);
            tiles[out_index] = r;
        }
        barrier();
    }
}
