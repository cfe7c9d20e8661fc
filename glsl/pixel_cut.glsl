// pixel_cut.glsl: the per-pixel light cut (PIXEL_CUT; docs/many-lights.md, "Per-pixel cut"):
// each pixel walks the light hierarchy (gpu/tree.rs) itself, from its roots, and for each
// node it meets either drops it at the midpoint of its enclosure [0, U] (costing U / 2),
// sums its lights' diffuse field as one group at this pixel's own point (a multipole of the
// third order or the second, eq:pixel-group; its remainder eq:pixel-group-remainder), or
// opens it: its children, or a leaf's lights evaluated exactly (shade_light). So a pixel's
// work grows with its cut, not with the light count, and its certificate is its own: the sum
// of what it actually spent, written to bound_image. The walk is depth first in index order
// without a stack (each node names the one after its subtree, Node.walk), so where it stands
// is one node index: a walk the driver's loop limit stops goes on in the next dispatch from
// its PixelWalk (lighting_culled.comp, pixel_main).
//
// Words: U, a node's bound at this pixel (light_bounds.glsl's run_bound, with this pixel's
// point, normal and material as the box: per channel k_a A + k_d D + k_s S); w, its weight,
// the summed intensities of its lights under this material (k_a . sum L_a + k_d . sum L_d +
// k_s . sum L_s over the channels: additive, so opening a node keeps the sum, where U is far
// larger for a big node than for its children together); `pending`, the sum of w over the
// nodes not yet looked at; `allow`, what a node may cost: (budget - spent) * min(PIXEL_GREED
// * w / pending, 1).
// Each allowance is at most what is left, so spent never passes the budget, whatever the
// order; a node that goes exactly (a leaf's lights) spends nothing and leaves its share to
// the nodes after it. (Weighting by U instead starved every node looked at while a near
// one's loose bound was still pending: 8,700 of 10,000 lights per pixel on the down scene.)
//
// Node N's diffuse field at p (F(r) = r h(|r|), far_field.glsl's header), r = Y - p, with
// the node's weight W, moments S1, M2, M3 about its centre Y (per channel), to third order:
//   n . sum w F(r + s) ~ h (W n.r + n.S1) + g1 (n.r r.S1 + n.M2 r + 1/2 n.r tr M2)
//                        + 1/2 g2 n.r r.M2 r + 1/2 g1 n.t + 1/2 g2 (M3[n, r, r] + n.r r.t)
//                        + 1/6 g3 n.r M3[r, r, r],   t_j = sum_k M3_jkk       (eq:pixel-group)
// (the contraction of F0 = W F + J S1 + 1/2 H : M2 + 1/6 K : M3 with n, eq:far-group-3 at
// delta = 0). Its remainder is eq:far-group-remainder-3 with the tile shrunk to the pixel
// (dm = nd = 0): (n_r B sum w |s|^4 + n_s rho1 C sum w |s|^3) / 24, second order (k2 sum w
// |s|^2 + k3 sum w |s|^3) / 6, plus the rounding of the terms (eq:pixel-group-remainder).
// Needs Node, Bounds, run_bound (light_bounds.glsl), far_kernel (far_field.glsl),
// far_bounds.glsl, shade_light, the `nodes` and `all_lights` buffers, pc.roots_*, and
// LOOP_LIMIT (the host's plan::DeviceLimits: 0 where the driver has none).

#ifndef PIXEL_CUT_GLSL
#define PIXEL_CUT_GLSL

// The nodes still to look at where a walk stops are the chain node, node.walk, ...: at most
// (TREE_BRANCH - 1) per level below the roots plus the roots (a million lights: 5 levels,
// 43), which the last dispatch drops with their bounds.
const uint PIXEL_CHAIN = 64u;
// pixel_remainder's pieces of [rho0, rho1]: up to 8, each rho1 / rho0 <= 1.3 (the last takes
// the rest, up to a ratio of 8.2 covered at 1.3).
const uint PIXEL_PIECES = 8u;
const float PIXEL_PIECE_RATIO = 1.3;
// Loop passes the walk may run in one dispatch: llvmpipe stops every loop of an invocation's
// vector after 65,535 passes in all (docs/many-lights.md, "The driver's loop limit"; the
// host's LOOP_LIMIT), less a margin for the shader's other loops; where the walk is not over
// by then, it goes on in the next dispatch (up to PIXEL_WALK_DISPATCHES), and the last drops
// what is left with its bound (sound, and it shows in the bound). No limit where LOOP_LIMIT
// is 0 (a GPU): one dispatch.
#if LOOP_LIMIT == 0
const uint PIXEL_PASSES = 0xF0000000u;
#else
const uint PIXEL_PASSES = uint(LOOP_LIMIT) - min(3534u, uint(LOOP_LIMIT) / 2u);
#endif
// What one look may pass through besides the walk's own loop, where the driver does not unroll
// a loop (a large body is not unrolled, and counts; at 100,000 lights an uncounted look ran
// the walk past the limit, its lights silently unevaluated: 83 pixels past their bound): the
// remainder's pieces (PIXEL_PIECES + 1), its channels and the value's (3 + 1 each), the
// boxes' axes (2 x (3 + 1)), and with `pow = "squaring"` (POW_MODE 1) the squarings (33, and
// the exit) of the node's specular bound; a leaf adds its lights' loop (RUN + 1) and their
// powers.
#if POW_MODE == 1
const uint PIXEL_POW = 34u;
#else
const uint PIXEL_POW = 0u;
#endif
const uint PIXEL_LOOK = 2u + PIXEL_POW + (PIXEL_PIECES + 1u) + 16u;
const uint PIXEL_LEAF_PASSES = (RUN + 1u) + RUN * 2u * PIXEL_POW;
// A node may spend up to PIXEL_GREED times its fair share w / pending of what is left: one that
// goes spends only part of its allowance, so the fair share starves the early nodes (4x took
// 13-21% fewer lights per pixel than 1x on four scenes, 8x the same as 4x, 16x and 64x more:
// docs/many-lights.md, "Per-pixel cut"). Any factor keeps the budget: an allowance never
// exceeds what is left.
const float PIXEL_GREED = 4.0;
// What the walk does with the node it looks at.
const uint PIXEL_OPEN = 0u;    // the walk goes on to its first child
const uint PIXEL_DROP = 1u;    // left out, at the midpoint of [0, U]
const uint PIXEL_GROUP = 2u;   // its diffuse field as one group (eq:pixel-group)
const uint PIXEL_LEAF = 3u;    // a leaf's lights, each exactly

float max3(vec3 x) {
    return max(max(x.x, x.y), x.z);
}

// This pixel as a box of one point for the node bounds: its point, normal and material.
Bounds pixel_bounds(vec3 p, vec3 n, Material m) {
    Bounds t;
    t.bmin = p;
    t.bmax = p;
    t.nmin = n;
    t.nmax = n;
    t.ka = m.ka.rgb;
    t.kd = m.kd.rgb;
    t.ks = m.ks_shininess.rgb;
    t.ka_min = t.ka;
    t.kd_min = t.kd;
    t.nd = 0.0;
    t.dm = 0.0;
    t.shininess = m.ks_shininess.w;
    t.shininess_max = t.shininess;
    t.cubic_below = 0.0;
    t.wx = t.wy = t.wz = t.wh = vec4(0.0);   // one point: its box is already tight
    specular_cones(t);
    return t;
}

// n . (node N's diffuse field at p) per channel of L_d (eq:pixel-group), to third order or
// (`third` false) second.
vec3 group_value(Node N, vec3 p, vec3 n, bool third) {
    vec3 r = N.centre_flags.xyz - p;
    float h, g1, g2, g3;
    far_kernel(length(r), N.att.x, N.att.y, N.att.z, h, g1, g2, g3);
    float nr = dot(n, r);
    vec3 value;
    for (uint ch = 0u; ch < 3u; ++ch) {
        vec4 a = N.m2[2u * ch], b = N.m2[2u * ch + 1u];   // xx yy zz xy | xz yz
        vec3 m2r = vec3(a.x * r.x + a.w * r.y + b.x * r.z, a.w * r.x + a.y * r.y + b.y * r.z,
                        b.x * r.x + b.y * r.y + a.z * r.z);
        vec3 S1 = N.s1[ch].xyz;
        float f = h * (N.abs_w[ch].w * nr + dot(n, S1))                         // eq:pixel-group
                + g1 * (nr * dot(r, S1) + dot(n, m2r) + 0.5 * nr * (a.x + a.y + a.z))
                + 0.5 * g2 * nr * dot(r, m2r);
        if (third) {
            // xxx yyy zzz xxy | xxz xyy yyz xzz | yzz xyz
            vec4 c0 = N.m3[3u * ch], c1 = N.m3[3u * ch + 1u], c2 = N.m3[3u * ch + 2u];
            float xx = r.x * r.x, yy = r.y * r.y, zz = r.z * r.z;
            float xy2 = 2.0 * r.x * r.y, xz2 = 2.0 * r.x * r.z, yz2 = 2.0 * r.y * r.z;
            vec3 q = vec3(c0.x * xx + c1.y * yy + c1.w * zz + c0.w * xy2 + c1.x * xz2 + c2.y * yz2,
                          c0.w * xx + c0.y * yy + c2.x * zz + c1.y * xy2 + c2.y * xz2 + c1.z * yz2,
                          c1.x * xx + c1.z * yy + c0.z * zz + c2.y * xy2 + c1.w * xz2 + c2.x * yz2);
            vec3 tr = vec3(c0.x + c1.y + c1.w, c0.w + c0.y + c2.x, c1.x + c1.z + c0.z);
            f += 0.5 * g1 * dot(n, tr) + 0.5 * g2 * (dot(n, q) + nr * dot(r, tr))
               + g3 * nr * dot(r, q) / 6.0;
        }
        value[ch] = f;
    }
    return value;
}

// Whether node N may go as a group at this pixel (t: pixel_bounds), and if so, per channel
// of L_d, what that costs to second order (R2) and to third (R3): eq:pixel-group-remainder.
// As for a tile (cull_far.glsl's node_remainder, whose tile here is one point: dm = nd = 0):
// point lights without a range sharing one attenuation (the host's flag), the node's box no
// nearer than rho0 > 0 and no farther than 1e4, and every light in front of the pixel's
// tangent plane (so max(0, n . l) never clamps).
bool pixel_remainder(Node N, Bounds t, out vec3 R2, out vec3 R3) {
    R2 = vec3(F32_MAX);
    R3 = vec3(F32_MAX);
    if (N.centre_flags.w != 1.0) return false;
    vec3 lo = N.run.box_min.xyz, hi = N.run.box_max_la.xyz, p = t.c;
    float slack = box_slack(lo, hi, t);
    float rho0, rho1;
    dir_and_length(max(max(p - hi, lo - p), vec3(0.0)), rho0);
    rho0 = rho0 * (1.0 - 1e-5) - slack;
    dir_and_length(max(abs(hi - p), abs(lo - p)), rho1);
    rho1 = rho1 * (1.0 + 1e-5) + slack;
    if (!(rho0 > 0.0) || !(rho1 < 1e4)) return false;
    // n . (y - p) over the node's two boxes, the tighter of each end
    float ilo, ihi, vmag;
    node_dot(N, p, t, ilo, ihi, vmag);
    if (!(ilo > 1e-4 * vmag + 2.0 * slack)) return false;
    float nr = max(abs(ilo), abs(ihi)) * (1.0 + 1e-5) + 1e-5 * vmag;
    // |n . s| over the offsets s in the node's boxes about Y
    vec3 Y = N.centre_flags.xyz;
    float ns = node_abs_ns(N, t, slack);
    float a = N.att.x, b = N.att.y, c = N.att.z;
    if (!((a * rho0 + b) * rho0 + c > 2.0 * ATTENUATION_FLOOR)) return false;
    // The derivatives' factors, each the largest over [rho0, rho1] taken piecewise over
    // PIXEL_PIECES geometric pieces (the last takes what is left): a bound over the whole
    // range takes each magnitude at the end that makes it largest (g at rho0 times powers of
    // rho1), which for a node near the pixel (rho1 / rho0 ~ 5) overstates the remainder by
    // ~rho1^4 / rho0^4; over a piece, by at most PIXEL_PIECE_RATIO^4.
    float k2 = 0.0, k3 = 0.0, B = 0.0, rC = 0.0, g1 = 0.0;
    float lo_k = rho0;
    for (uint k = 0u; k < PIXEL_PIECES; ++k) {   // (unrolled)
        if (lo_k < rho1) {
            float hi_k = k + 1u == PIXEL_PIECES ? rho1 : min(lo_k * PIXEL_PIECE_RATIO, rho1);
            float m1, m2, m3;
            far_magnitudes(lo_k, a, b, c, m1, m2, m3);
            m1 *= 1.0 + 1e-4;
            m2 *= 1.0 + 1e-4;
            m3 *= 1.0 + 1e-4;
            float Bk, Ck, e3k;
            far_quartic(lo_k, hi_k, a, b, c, Bk, Ck, e3k);
            float hs = hi_k * hi_k;
            k2 = max(k2, 3.0 * m1 + 3.0 * m2 * hs);
            k3 = max(k3, hi_k * (3.0 * m2 + m3 * hi_k));
            B = max(B, Bk);
            rC = max(rC, hi_k * Ck);
            if (k == 0u) g1 = m1;
            lo_k = hi_k;
        }
    }
    float r1s = rho1 * rho1;
    k2 *= ns;                                                 // eq:pixel-group-remainder
    k3 *= nr;
    float q4 = nr * B, q3 = ns * rC;
    // The terms' sizes where they are computed (rho_c = |Y - p|), for their f32 rounding
    // (term_sizes); and r's own rounding (slack) through |J| anywhere in the range.
    float rc = max(length(Y - p) * (1.0 - 1e-5), rho0);
    float vc, mj, mh, mk;
    term_sizes(rc, a, b, c, vc, mj, mh, mk);
    float j_any = 1.0 / (rho0 * ((a * rho0 + b) * rho0 + c)) + g1 * r1s;
    const float rel = 2e-5;   // a group's few dozen operations, and its sum into the pixel's
    bool third = finite_f32(q4 + q3 + mk);
    vec3 r2, r3 = vec3(F32_MAX);
    for (uint ch = 0u; ch < 3u; ++ch) {
        vec4 m = N.abs_w[ch];   // sum w |s|, w |s|^2, w |s|^3, w
        float m4 = N.m3[3u * ch + 2u].z;   // sum w |s|^4
        float size = m.w * vc + mj * m.x + 0.5 * mh * m.y;
        float edge = m.w * j_any * slack;
        r2[ch] = ((k2 * m.y + k3 * m.z) / 6.0 + size * rel + edge) * (1.0 + 1e-4)
               * SABOTAGE_REMAINDER;
        if (third) {
            r3[ch] = ((q4 * m4 + q3 * m.z) / 24.0 + (size + mk * m.z / 6.0) * rel + edge)
                   * (1.0 + 1e-4) * SABOTAGE_REMAINDER;
        }
    }
    if (finite_f32(r2.x + r2.y + r2.z)) R2 = r2;
    if (finite_f32(r3.x + r3.y + r3.z)) R3 = r3;
    return true;
}

// One pixel's walk between dispatches (lighting_culled.comp's `walks`; gpu::layout's
// GpuPixelWalk): everything the walk carries, so that the next dispatch goes on where
// this one stopped. The walk has no stack: the nodes still to look at are `node` and what
// follows it in depth-first order (Node.walk), so where it stands is one index.
struct PixelWalk {
    vec4 sum_spent;       // rgb: what the pixel has summed so far (its ambient term
                          // included); a: the budget spent
    vec4 bound_pending;   // rgb: the bound certified so far; a: `pending`
    uvec4 state;          // x: the next node (WALK_END: the walk is over); y: lights
                          // evaluated; z: groups taken; w: 1 once a node that could not be
                          // bounded was left out (the bound is then infinite)
};

// Node N's weight w at this pixel (t: pixel_bounds): its lights' summed intensities under the
// material, summed over the channels, so that a node's weight is its children's together
// (the walk opens a node without looking at its children; `pending` stays what it was).
float node_weight(Run R, Bounds t) {
    return dot(t.ka, R.sum_a_ls.rgb) + dot(t.kd, R.sum_d_cos.rgb) + dot(t.ks, R.sum_s.rgb);
}

// A new walk from the roots: the pixel's sum starts at `start` (its ambient term).
PixelWalk pixel_walk_start(Bounds t, vec3 start) {
    PixelWalk w;
    float pending = 0.0;
    for (uint k = 0u; k < TREE_BRANCH; ++k) {   // (constant bounds: unrolled)
        if (k < pc.roots_count) pending += node_weight(nodes[pc.roots_first + k].run, t);
    }
    w.sum_spent = vec4(start, 0.0);
    w.bound_pending = vec4(vec3(0.0), pending);
    w.state = uvec4(pc.roots_count > 0u ? pc.roots_first : WALK_END, 0u, 0u, 0u);
    return w;
}

// Half of node R's bound at this pixel per channel (all of it: `drop`, what dropping it at its
// midpoint adds; its ambient and specular parts: `rest`, what a group drops beside its diffuse
// field); false where it cannot be bounded (a member without a position: it must be opened).
bool pixel_drop(Run R, Bounds t, out vec3 drop, out vec3 rest) {
    float one;
    vec3 A, D, S;
    if (!run_bound(R, t, one, A, D, S)) {
        drop = vec3(-1.0);
        rest = vec3(0.0);
        return false;
    }
    rest = 0.5 * (t.ka * A + t.ks * S);
    drop = rest + 0.5 * t.kd * D;
    return true;
}

// What the loop passes of the pass that ends the walk must leave for dropping what is left:
// the chain of nodes after the one it stopped at (PIXEL_CHAIN), one bound each.
const uint PIXEL_FINAL = (PIXEL_CHAIN + 1u) * PIXEL_LOOK;

// Walk on from where `w` stands, to within `budget` (largest channel), as far as this
// dispatch's loop passes go (PIXEL_PASSES); `last`: no dispatch follows, so what is left is
// dropped with its bound. Returns whether it was (the walk was cut short).
bool pixel_walk(vec3 p, vec3 n, vec3 v, Material m, Bounds t, float budget, bool last,
                inout PixelWalk w) {
    uint node = w.state.x, lights = w.state.y, groups = w.state.z;
    vec3 sum = w.sum_spent.rgb, bound = w.bound_pending.rgb;
    float spent = w.sum_spent.a, pending = w.bound_pending.a;
    bool unbounded = w.state.w != 0u;
    uint reserve = last ? PIXEL_FINAL : 0u;
    // `passes`: the loop passes this invocation's vector has run (every lane of it counts the
    // same: a leaf's loop runs once for the vector where any lane opens a leaf, and every lane
    // still walking reaches the subgroupAny below in every pass).
    uint passes = 0u;
    while (node != WALK_END && passes + PIXEL_LOOK + PIXEL_LEAF_PASSES + reserve <= PIXEL_PASSES) {
        passes += PIXEL_LOOK;
        Node N = nodes[node];
        float wt = node_weight(N.run, t);
        float share = pending > 0.0 ? min(wt / pending, 1.0) : 0.0;
        float allow = max(budget - spent, 0.0) * min(PIXEL_GREED * share, 1.0);
        vec3 drop, rest;
        bool bounded = pixel_drop(N.run, t, drop, rest);
        float u = max3(drop);
        uint action = PIXEL_OPEN;
        vec3 cost = drop;
        bool third = false;
        vec3 R2, R3;
        if (bounded && u <= allow) {   // (a node that adds exactly 0 goes here too)
            action = PIXEL_DROP;
        } else if (bounded && pixel_remainder(N, t, R2, R3)) {
            vec3 c2 = t.kd * R2 + rest, c3 = t.kd * R3 + rest;
            third = max3(c3) < max3(c2);
            cost = third ? c3 : c2;
            if (max3(cost) <= allow) action = PIXEL_GROUP;
        }
        if (action == PIXEL_OPEN && N.links.y == 0u) action = PIXEL_LEAF;
        if (subgroupAny(action == PIXEL_LEAF)) passes += PIXEL_LEAF_PASSES;
        if (action == PIXEL_DROP) {   // at its midpoint
            sum += drop;
            bound += drop;
            spent += u;
        } else if (action == PIXEL_GROUP) {   // one group at this pixel
            sum += t.kd * group_value(N, p, n, third) + rest;
            bound += cost;
            spent += max3(cost);
            ++groups;
        } else if (action == PIXEL_LEAF) {   // its lights, exactly
            for (uint i = N.links.z; i < N.links.z + N.links.w; ++i) {
                Light L = all_lights[i];
                if (uint(L.position_type.w) == LIGHT_AMBIENT) continue;   // in frame.ambient
                sum += shade_light(L, m, p, n, v);
                ++lights;
            }
        }
        if (action == PIXEL_OPEN) {
            node = N.links.x;   // its first child; its weight is its children's
        } else {
            pending = max(pending - wt, 0.0);
            node = N.walk.x;
        }
    }
    bool cut_short = last && node != WALK_END;
    if (cut_short) {
        // Past the last dispatch's loop passes: what is left goes at its midpoint.
        for (uint k = 0u; k < PIXEL_CHAIN && node != WALK_END; ++k) {
            Node N = nodes[node];
            vec3 drop, rest;
            if (pixel_drop(N.run, t, drop, rest)) {
                sum += drop;
                bound += drop;
            } else {
                unbounded = true;
            }
            node = N.walk.x;
        }
        unbounded = unbounded || node != WALK_END;   // (no tree is that deep)
        node = WALK_END;
    }
    w.sum_spent = vec4(sum, spent);
    w.bound_pending = vec4(bound, pending);
    w.state = uvec4(node, lights, groups, unbounded ? 1u : 0u);
    return cut_short;
}

#endif
