// cull_far.glsl: the far field's certified parts of cull.comp (level 2, FAR_FIELD): the
// remainder of a far light's expansion (eq:far-remainder), the reduction of a tile's far
// terms; with LIGHT_TREE a node's group remainder (eq:far-group-remainder), which the light
// cut (cull_cut.glsl) weighs. The expansion is far_field.glsl's, the kernel's magnitudes
// far_bounds.glsl's. Included by cull.comp after cull_bounds.glsl.

#if FAR_FIELD && CULL_LEVEL == 2
// Whether light L may join this tile's far field, and if so R, per channel of L_d, the bound
// of what that costs at any pixel of the tile (the lighting pass multiplies it by k_d): the
// expansion's remainder (far_field.glsl, eq:far-remainder) plus the rounding of its f32
// accumulation (partial sums of at most lights / WG + 1 + WG terms), of its evaluation and of
// p - p0. Eligible: a point light without a range, no nearer than rho0 > 0 and no farther than
// 1e4 from the tile's box, in front of every tangent plane of the tile (n . (y - p) > 0 at
// every pixel, so max(0, n . l) never clamps).
//
// A light joins to second order (F, J, H) or to third (with K), whichever costs less, except
// that where the second order's bound is below t.cubic_below (a 1/8 of the tile's limit
// shared among its candidates) it stays at second order: K costs 45 more accumulations per
// light, and a distant light's second-order remainder is already negligible. `cubic`: it
// joins with K.
bool far_remainder(Light L, Bounds t, out vec3 R, out bool cubic) {
    R = vec3(0.0);
    cubic = false;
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
    float delta = t.dm * (1.0 + 1e-5) + 2.0 * slack_c;
    float nr = max(abs(nlo.x + nlo.y + nlo.z), abs(nhi.x + nhi.y + nhi.z)) * (1.0 + 1e-5)
             + nd + 1e-5 * length(vc);
    float d2 = delta * delta, d3 = d2 * delta;
    float r0s = rho0 * rho0, r1s = rho1 * rho1;

    // Second order: the third derivative of n . F along delta = p - c (src/far_field.rs,
    // group_remainder with one light), bounded with the tile's own largest |n . delta| (nd)
    // and |delta| (dm), |n . r| <= |n . (y - c)| + nd over the box of normals,
    // |r . delta| <= rho1 dm, and the two opposite-signed n . r terms together:
    // |delta|^3 (n.r) sigma rho (3 g2 - C rho^2 sigma^2), C = |g2'| / rho, |sigma| <= 1, at
    // most rho1 max(sigma* (K1 - K2 sigma*^2), C(rho0) rho1^2 - 3 g2(rho1)) with
    // K1 = 3 g2(rho0), K2 = C(rho1) rho0^2.
    float k1 = 3.0 * g2, k2 = g3f / rho1 * r0s;
    float sigma = k2 > 0.0 ? min(sqrt(k1 / (3.0 * k2)), 1.0) : 1.0;
    float joint = max(max(sigma * (k1 - k2 * sigma * sigma), g3 * u * r1s - 3.0 * g2f),
                      0.0) * (1.0 + 1e-4);
    float third = 3.0 * g1 * nd * d2 + 3.0 * g2 * nd * r1s * d2 + nr * rho1 * joint * d3;  // eq:far-remainder
    // The Taylor polynomial's terms, for the rounding: |F| <= att, |J| <= h + |g1| rho^2,
    // |H| <= 3 |g1| rho + |g2| rho^3 (and with K, |K| <= 3 |g1| + 6 |g2| rho^2 + |g3| rho^4).
    float m1 = u * v + g1 * r1s;
    float m2 = 3.0 * g1 * rho1 + g2 * r1s * rho1;
    // The additions a term's rounding passes through: its block (FAR_BLOCK), the blocks of
    // an invocation's at most counts / WG + 1 lights, the tree's groups, the workgroup's WG.
    float terms = float(FAR_BLOCK + (frame.counts.x / WG + 1u) / FAR_BLOCK + 2u + WG);
    float per_add = 2e-5 + terms * 6e-8;
    float base = (v + m1 * delta + 0.5 * m2 * d2) * per_add + m1 * box_slack(t.c, t.c, t);
    float k = (third / 6.0 + base) * (1.0 + 1e-4);
    float ld = max(max(L.diffuse_a.r, L.diffuse_a.g), L.diffuse_a.b);
    float kdm = max(max(t.kd.x, t.kd.y), t.kd.z);
    if (k * ld * kdm >= t.cubic_below) {
        // Third order: the fourth derivative of n . F along delta (src/far_field.rs,
        // remainder_parts_4), far_quartic's B and C with e = delta.
        float B, C, e3;
        far_quartic(rho0, rho1, a, b, c, B, C, e3);
        float fourth = nr * d3 * delta * B + nd * d3 * rho1 * C;  // eq:far-remainder-3
        float m3 = 3.0 * g1 + 6.0 * g2 * r1s + e3 * r1s * r1s;
        // (K's sums are not blocked: their chain is an invocation's lights and the WG sums)
        float k_add = 2e-5 + float(frame.counts.x / WG + 1u + WG) * 6e-8;
        float k3 = (fourth / 24.0 + base + m3 * d3 / 6.0 * k_add) * (1.0 + 1e-4);
        if (finite_f32(k3) && k3 < k) {
            k = k3;
            cubic = true;
        }
    }
    k *= SABOTAGE_REMAINDER;   // 1 in every real frame (cull_shared.glsl)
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
        for (uint k = 0u; k < FAR_TERMS_2; ++k) s_part[k * WG + tid] = acc.c[ch][k];
        barrier();
        if (tid < FAR_TERMS) {
            float sum = 0.0;
            if (tid < FAR_TERMS_2) {
                for (uint k = 0u; k < WG; ++k) sum += s_part[tid * WG + k];
            }
            s_far[ch * FAR_TERMS + tid] = sum;   // (K's 0 until reduce_far_k)
        }
        barrier();
    }
}

// The K terms likewise, into their places after H in s_far.
void reduce_far_k(FarK acc) {
    uint tid = gl_LocalInvocationIndex;
    for (uint ch = 0u; ch < 3u; ++ch) {
        for (uint k = 0u; k < 15u; ++k) s_part[k * WG + tid] = acc.c[ch][k];
        barrier();
        if (tid < 15u) {
            float sum = 0.0;
            for (uint k = 0u; k < WG; ++k) sum += s_part[tid * WG + k];
            s_far[ch * FAR_TERMS + FAR_TERMS_2 + tid] = sum;
        }
        barrier();
    }
}
#endif

#if LIGHT_TREE && CULL_LEVEL == 2
#if FAR_FIELD
// Whether hierarchy node N may join this tile's far field as a group, and if so, per channel
// of L_d, the bound of what that costs at any pixel (the lighting pass multiplies it by k_d),
// to second order (R2) and to third (R3; F32_MAX where it does not hold): the group
// expansion's remainder (eq:far-group-remainder, eq:far-group-remainder-3; src/far_field.rs,
// group_remainder, group_remainder_3) plus the rounding of its f32 terms, accumulation and
// evaluation. As for one light (far_remainder): point lights without a range, one
// attenuation (the host's flag), the node's box no nearer than rho0 > 0 and no farther than
// 1e4 from the tile's box, and in front of every tangent plane of the tile. Per light, with
// e = s - delta (s = y - Y, delta = p - c), |e| <= |s| + dm and ne >= |n . e| (ns + nd):
//   second order, the third derivative of n . F along e:
//     |e|^2 ne (3 |g1| + 3 |g2| rho1^2) + |e|^3 nr rho1 (3 |g2| + |g2'| rho1),
//   third order, the fourth (far_quartic): |e|^4 nr B + |e|^3 ne rho1 C,
// summed through the node's moments of |s|; for a `leaf` also (index 1) each light expanded
// about its own position instead (s = 0), its lights joining one by one (index 0: the
// group). The distances, the front test and the kernel's bounds are shared by both.
bool node_remainder(Node N, Bounds t, bool leaf, out vec3 R2[2], out vec3 R3[2]) {
    for (uint mode = 0u; mode < 2u; ++mode) {
        R2[mode] = vec3(F32_MAX);
        R3[mode] = vec3(F32_MAX);
    }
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
    float ilo, ihi, vmag;
    node_dot(N, t.c, t, ilo, ihi, vmag);
    float margin = 1e-4 * (vmag + nd) + 2.0 * slack;
    if (!(ilo - nd > margin)) return false;
    float nr = max(abs(ilo), abs(ihi)) * (1.0 + 1e-5) + nd + 1e-5 * vmag;
    // |n . s| over the normals and the offsets s in the node's box about Y
    vec3 Y = N.centre_flags.xyz;
    float ns = node_abs_ns(N, t, slack);
    float a = N.att.x, b = N.att.y, c = N.att.z;
    float p0 = (a * rho0 + b) * rho0 + c;
    if (!(p0 > 2.0 * ATTENUATION_FLOOR)) return false;
    float u = 1.0 / rho0, v = 1.0 / p0;
    float g1, g2, g3;
    far_magnitudes(rho0, a, b, c, g1, g2, g3);
    g1 *= 1.0 + 1e-4;
    g2 *= 1.0 + 1e-4;
    g3 *= 1.0 + 1e-4;
    float B, C, e3;
    far_quartic(rho0, rho1, a, b, c, B, C, e3);
    float dm = t.dm * (1.0 + 1e-5) + 2.0 * slack_c;
    float r1s = rho1 * rho1;
    float k3 = nr * rho1 * (3.0 * g2 + g3 * rho1);
    float q4 = nr * B;
    // |F|, |J|, |H|, |K| where the terms are computed (for their rounding): |F| <= att,
    // |J| <= h + |g1| rho^2, |H| <= 3 |g1| rho + |g2| rho^3, |K| <= 3 |g1| + 6 |g2| rho^2 +
    // |g3| rho^4. A group's are computed once, at its centre (rho_c = |Y - c|: there, not
    // the worst over [rho0, rho1]). A leaf's lights each at their own r in the range: h and
    // |g1| rho^2 = q' / (rho p^2) fall with rho for the whole family (the sign of the
    // derivative is that of -(b rho p + p^2 + 2 rho^2 p'^2)), so at rho0; the rest at rho0
    // with rho1's powers.
    float rc = max(length(Y - t.c) * (1.0 - 1e-5), rho0);   // (Y in the node's box, c in
    float vc, gj, gh, gk;                                      // the tile's)
    term_sizes(rc, a, b, c, vc, gj, gh, gk);
    // The additions a term's rounding passes through (FarSum): its block, the blocks of what
    // one invocation takes of the cut, the sum with the flat lights', the workgroup's WG. One
    // invocation takes at most wave_cap() / WG + 1 nodes of a cut (descend_tree's last loop),
    // each one group or a leaf's RUN lights (counting every light and node instead, as for a
    // depth-first walk that may take any part of the tree, charged 5e-4 of every group's
    // terms at a million lights: about the whole of the tree's share of a 1/256 budget, so
    // that no cut fitted). The K terms W K (FarK) are not blocked: a leaf's lights sum apart
    // (RUN additions) and join the invocation's sum once, each of its nodes one addition,
    // then the workgroup's WG and the flat lights' sum.
    uint taken = min(frame.counts.x + uint(nodes.length()), (wave_cap() / WG + 1u) * RUN);
    float rel = 2e-5 + float(FAR_BLOCK + taken / FAR_BLOCK + 2u + WG) * 6e-8;
    float rel_k = 2e-5 + float(wave_cap() / WG + 1u + RUN + 2u + WG) * 6e-8;
    float d2 = dm * dm, d3 = d2 * dm;
    float j_any = u * v + g1 * r1s;   // |J| anywhere in the range (p - p0's rounding)
    // Mode 0: the group; mode 1 (a leaf): each light expanded about its own r0
    // (far_accumulate), s = 0 for each. (A constant count, so that the loop unrolls and
    // R2, R3 keep constant indices: llvmpipe puts a dynamically indexed array in memory.)
    for (uint mode = 0u; mode < 2u; ++mode) {
        if (mode == 1u && !leaf) break;
        bool members = mode == 1u;
        float ne = members ? nd : ns + nd;
        float k2 = (3.0 * g1 + 3.0 * g2 * r1s) * ne;          // eq:far-group-remainder
        float q3 = ne * rho1 * C;                             // eq:far-group-remainder-3
        float vt = members ? v : vc;
        float mj = members ? u * v + g1 * rho0 * rho0 : gj;
        float mh = members ? 3.0 * g1 * rho0 + g2 * r1s * rho1 : gh;
        float mk = members ? 3.0 * g1 + 6.0 * g2 * r1s + e3 * r1s * r1s : gk;
        bool third = finite_f32(q4 + q3 + mk);
        vec3 r2, r3 = vec3(F32_MAX);
        for (uint ch = 0u; ch < 3u; ++ch) {
            vec4 m = N.abs_w[ch];   // sum w |s|, w |s|^2, w |s|^3, w
            float m4 = N.m3[3u * ch + 2u].z;   // sum w |s|^4
            if (members) {
                m.xyz = vec3(0.0);
                m4 = 0.0;
            }
            float e2 = m.y + 2.0 * dm * m.x + d2 * m.w;
            float e3s = m.z + 3.0 * dm * m.y + 3.0 * d2 * m.x + d3 * m.w;
            float e4 = m4 + 4.0 * dm * m.z + 6.0 * d2 * m.y + 4.0 * d3 * m.x + d3 * dm * m.w;
            // the terms' sizes: W (|F| + |J| dm + |H| dm^2 / 2) plus the moments' corrections
            // |J| |S1| + |H| (|M2| / 2 + |S1| dm), |S1| <= sum w |s|, |M2| <= sum w |s|^2; to
            // third order K's corrections |K| (|S1| dm^2 / 2 + |M2| dm / 2 + |M3| / 6) join
            // those (blocked), and W K, |K| W dm^3 / 6, sums apart (FarK)
            float size = m.w * (vt + mj * dm + 0.5 * mh * d2) + mj * m.x
                       + mh * (0.5 * m.y + m.x * dm);
            float size3 = (size + mk * (3.0 * m.x * d2 + 3.0 * m.y * dm + m.z) / 6.0) * rel
                        + mk * m.w * d3 / 6.0 * rel_k;
            float edge = m.w * j_any * slack_c;
            float rem2 = (k2 * e2 + k3 * e3s) / 6.0;
            float rem3 = (q4 * e4 + q3 * e3s) / 24.0;
            r2[ch] = (rem2 + size * rel + edge) * (1.0 + 1e-4) * SABOTAGE_REMAINDER;
            if (third) {
                r3[ch] = (rem3 + size3 + edge) * (1.0 + 1e-4) * SABOTAGE_REMAINDER;
            }
        }
        if (finite_f32(r2.x + r2.y + r2.z)) R2[mode] = r2;
        if (finite_f32(r3.x + r3.y + r3.z)) R3[mode] = r3;
    }
    return true;
}
#endif

#endif

#if FAR_FIELD && CULL_LEVEL == 2
// The tile's far-field record: the sum of the invocations' expansions (acc; and with the
// hierarchy the groups' it took, s_tree_far), written with the expansion centre and the count
// of what it holds (my_far lights per invocation, tree_nodes nodes), and last the specular
// midpoints of what it left out (sm per invocation, summed rounded down: xyz; w the relative
// rounding of that sum, which the lighting adds to the bound). Every invocation must call it.
void write_far_record(uint tid, uint out_index, Bounds t, FarSum acc, FarK kacc, uint my_far,
                      uint tree_nodes, vec3 sm, uint candidates) {
    // (s_total: read here, before the barriers of the reductions below)
    workgroup_sums(sm, vec3(0.0), vec3(0.0), candidates, false);
    vec4 spec = vec4(s_total[0], s_total[1], s_total[2],
                     2.0 * float(candidates / WG + 1u + WG) * 6e-8);
    if (tid == 0u) s_far_count = 0u;
    reduce_far(far_sum_result(acc));
    reduce_far_k(kacc);
#if LIGHT_TREE
    for (uint k = tid; k < 3u * FAR_TERMS; k += WG) s_far[k] += s_tree_far[k];
    if (tid == 0u) s_far_count = tree_nodes;
    barrier();
#endif
    atomicAdd(s_far_count, my_far);
    barrier();
    uint rec = (out_index - pc.out_base) * FAR_VEC4S;
    for (uint k = tid; k < FAR_VEC4S; k += WG) {
        vec4 v = vec4(0.0);
        if (k == 0u) {
            v = vec4(t.c, float(s_far_count));
        } else if (k == FAR_VEC4S - 1u) {
            v = spec;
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
