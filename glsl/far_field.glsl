// far_field.glsl: the far field of a culling tile as a third-order local expansion, shared by
// cull.comp (which accumulates it from the tile's far lights and bounds its remainder) and
// lighting.comp (which evaluates it per pixel). docs/many-lights.md, "Far field".
//
// For a point light at y with diffuse intensity w, in front of every tangent plane of the
// tile (so max(0, n.l) never clamps), the diffuse term at a surface point p with unit normal
// n is k_d w n . F(r), r = y - p, F(r) = r h(|r|), h(rho) = att(rho) / rho = 1 / q(rho),
// q = a rho^3 + b rho^2 + c rho (the seed's 1 / (a d^2 + b d + c); eq:falloff). F is a
// gradient field, so its derivatives are symmetric tensors; with u = r / rho,
//
//   dF_a/dr_j            = h delta_aj + g1 r_a r_j                              (J, 6 terms)
//   d2F_a/dr_j dr_k      = g1 (delta_aj r_k + delta_ak r_j + delta_jk r_a)
//                          + g2 r_a r_j r_k                                      (H, 10 terms)
//   d3F_a/dr_j dr_k dr_l = g1 (delta_aj delta_kl + delta_ak delta_jl + delta_al delta_jk)
//                          + g2 (delta_aj r_k r_l + ..., 6 terms) + g3 r_a r_j r_k r_l
//                                                                                (K, 15 terms)
//   g1 = h' / rho,  g2 = g1' / rho,  g3 = g2' / rho.
//
// About the tile's centre p0 (r0 = y - p0, p = p0 + delta), summed over the far lights per
// channel: T(p) = F0 - J delta + 1/2 H[delta, delta] - 1/6 K[delta, delta, delta]
// (eq:far-expansion), and a pixel adds k_d n . T(p). A light joins with its K terms (third
// order) or without (second), whichever bound is smaller (cull_far.glsl's far_remainder): the
// remainder is a 24th of the fourth derivative of n . F along delta at a point of the segment
// from p0 to p (inside the tile's box, so rho in [rho0, rho1]), or a sixth of the third
// (eq:far-remainder-3, eq:far-remainder; src/far_field.rs, remainder, remainder_2). With the
// third order a tile on the bench's floor keeps 0.74x the lights per pixel (Phong;
// docs/measurements.md, "What bounds the certified rows"). The K terms sum apart (FarK).
//
// A group of lights (a node of the light hierarchy, gpu/tree.rs) joins the same expansion to
// second or third order, through its weight and its moments about its centroid: the fast
// multipole method's multipole-to-local step (far_group_channel, at eq:far-group;
// far_group_channel_3, at eq:far-group-3), with its own remainder.

#ifndef FAR_FIELD_GLSL
#define FAR_FIELD_GLSL

// FAR_TERMS (34: per channel F0 (3), J (xx yy zz xy xz yz), H (10), K (15)) and FAR_VEC4S (28:
// per record (p0, far lights), then 3 x 34 coefficients, then the specular midpoints of the
// lights the tile left out with their sum's rounding; cull_lists.glsl) are the host's
// (gpu::layout::glsl_defines). H's terms: xxx yyy zzz xxy xxz xyy yyz xzz yzz xyz; K's: xxxx
// yyyy zzzz xxxy xxxz xyyy yyyz xzzz yzzz xxyy xxzz yyzz xxyz xyyz xyzz.
const uint FAR_TERMS_2 = 19u;   // the terms up to H: what a group of lights adds

// The second-order part (F, J, H) of an expansion being summed; the third-order K terms sum
// apart (FarK), so that the accumulators a light passes through stay small (with all 34 terms
// in one blocked sum the culling pass took 2.8x as long on lavapipe).
struct FarAcc {
    float c[3][FAR_TERMS_2];
};

FarAcc far_zero() {
    FarAcc a;
    for (uint ch = 0u; ch < 3u; ++ch) {
        for (uint k = 0u; k < FAR_TERMS_2; ++k) a.c[ch][k] = 0.0;
    }
    return a;
}

// A blocked sum of expansions: lights join `block`, which joins `total` every FAR_BLOCK
// lights, so that a term's f32 rounding passes through at most FAR_BLOCK + n / FAR_BLOCK
// additions instead of n (cull.comp's far_remainder and node_remainder charge that chain). At a
// million lights, n = 15,625 per invocation: 250 additions instead of 15,625, which would
// otherwise take about half of a 1/256 budget on a plane of lights (docs/measurements.md,
// "What bounds the million-light certified frame"). Costs a second set of accumulators.
const uint FAR_BLOCK = 128u;

struct FarSum {
    FarAcc total;
    FarAcc block;
    uint n;
};

FarSum far_sum_zero() {
    FarSum s;
    s.total = far_zero();
    s.block = far_zero();
    s.n = 0u;
    return s;
}

// total += block; block = 0.
void far_fold(inout FarSum s) {
    for (uint ch = 0u; ch < 3u; ++ch) {
        for (uint k = 0u; k < FAR_TERMS_2; ++k) {
            s.total.c[ch][k] += s.block.c[ch][k];
            s.block.c[ch][k] = 0.0;
        }
    }
    s.n = 0u;
}

// The sum so far.
FarAcc far_sum_result(FarSum s) {
    far_fold(s);
    return s.total;
}

// N3 / rho^6 at u = 1 / rho: g3 = -N3 / (rho^7 p^4), p = a rho^2 + b rho + c (sympy;
// src/far_field.rs, n3_n4), a polynomial in u with coefficients >= 0.
float far_n3(float u, float a, float b, float c) {
    return (((((15.0 * c * c * c * u + 60.0 * b * c * c) * u
               + (63.0 * a * c * c + 87.0 * b * b * c)) * u
              + (192.0 * a * b * c + 48.0 * b * b * b)) * u
             + (105.0 * a * a * c + 177.0 * a * b * b)) * u
            + 228.0 * a * a * b) * u + 105.0 * a * a * a;
}

// h, g1, g2 and g3 at rho > 0 for coefficients (a, b, c), written as products of bounded ratios
// so that nothing overflows for rho up to the far field's limit (1e4).
void far_kernel(float rho, float a, float b, float c, out float h, out float g1, out float g2,
                out float g3) {
    float u = 1.0 / rho;
    float p = (a * rho + b) * rho + c;   // a rho^2 + b rho + c
    float v = 1.0 / p;
    h = u * v;
    float s1 = ((3.0 * a * rho + 2.0 * b) * rho + c) * v;        // q' / p
    g1 = -s1 * (u * u * u) * v;
    float n2 = ((15.0 * a * a * rho + 21.0 * a * b) * rho + (10.0 * a * c + 8.0 * b * b)) *
                   rho * rho + (9.0 * b * c * rho + 3.0 * c * c);
    g2 = n2 * v * v * (u * u * u * u * u) * v;
    g3 = -far_n3(u, a, b, c) * u * (v * v) * (v * v);
}

// The expansion terms of a unit point light at r = y - p0: F, J and H there (the header).
void far_terms(vec3 r, float a, float b, float c, out float G[FAR_TERMS_2]) {
    float rho = length(r);
    float h, g1, g2, g3;
    far_kernel(rho, a, b, c, h, g1, g2, g3);
    float x = r.x, y = r.y, z = r.z;
    G[0] = x * h;
    G[1] = y * h;
    G[2] = z * h;
    G[3] = h + g1 * x * x;
    G[4] = h + g1 * y * y;
    G[5] = h + g1 * z * z;
    G[6] = g1 * x * y;
    G[7] = g1 * x * z;
    G[8] = g1 * y * z;
    G[9] = 3.0 * g1 * x + g2 * x * x * x;
    G[10] = 3.0 * g1 * y + g2 * y * y * y;
    G[11] = 3.0 * g1 * z + g2 * z * z * z;
    G[12] = g1 * y + g2 * x * x * y;
    G[13] = g1 * z + g2 * x * x * z;
    G[14] = g1 * x + g2 * x * y * y;
    G[15] = g1 * z + g2 * y * y * z;
    G[16] = g1 * x + g2 * x * z * z;
    G[17] = g1 * y + g2 * y * z * z;
    G[18] = g2 * x * y * z;
}

// K, the third derivative of F, of a unit point light at r = y - p0 (the header; its 15 terms
// in FAR_TERMS_2's order after H).
void far_terms_k(vec3 r, float a, float b, float c, out float K[15]) {
    float rho = length(r);
    float h, g1, g2, g3;
    far_kernel(rho, a, b, c, h, g1, g2, g3);
    float x = r.x, y = r.y, z = r.z;
    float xx = x * x, yy = y * y, zz = z * z;
    K[0] = 3.0 * g1 + 6.0 * g2 * xx + g3 * xx * xx;                 // xxxx
    K[1] = 3.0 * g1 + 6.0 * g2 * yy + g3 * yy * yy;                 // yyyy
    K[2] = 3.0 * g1 + 6.0 * g2 * zz + g3 * zz * zz;                 // zzzz
    K[3] = (3.0 * g2 + g3 * xx) * x * y;                            // xxxy
    K[4] = (3.0 * g2 + g3 * xx) * x * z;                            // xxxz
    K[5] = (3.0 * g2 + g3 * yy) * x * y;                            // xyyy
    K[6] = (3.0 * g2 + g3 * yy) * y * z;                            // yyyz
    K[7] = (3.0 * g2 + g3 * zz) * x * z;                            // xzzz
    K[8] = (3.0 * g2 + g3 * zz) * y * z;                            // yzzz
    K[9] = g1 + g2 * (xx + yy) + g3 * xx * yy;                      // xxyy
    K[10] = g1 + g2 * (xx + zz) + g3 * xx * zz;                      // xxzz
    K[11] = g1 + g2 * (yy + zz) + g3 * yy * zz;                      // yyzz
    K[12] = (g2 + g3 * xx) * y * z;                                  // xxyz
    K[13] = (g2 + g3 * yy) * x * z;                                  // xyyz
    K[14] = (g2 + g3 * zz) * x * y;                                  // xyzz
}

// The K terms of an expansion being summed, per channel (not blocked: their rounding is
// charged with the whole chain of additions, cull_far.glsl's far_remainder).
struct FarK {
    float c[3][15];
};

FarK far_k_zero() {
    FarK k;
    for (uint ch = 0u; ch < 3u; ++ch) {
        for (uint i = 0u; i < 15u; ++i) k.c[ch][i] = 0.0;
    }
    return k;
}

// Add the K terms `part` to `acc` (a leaf's lights summed apart first: one addition each in
// acc's chain instead of RUN).
void far_k_add(FarK part, inout FarK acc) {
    for (uint ch = 0u; ch < 3u; ++ch) {
        for (uint i = 0u; i < 15u; ++i) acc.c[ch][i] += part.c[ch][i];
    }
}

// Add light L's K terms to the expansion about p0 (a light joining to third order).
void far_k_accumulate(Light L, vec3 p0, inout FarK acc) {
    float K[15];
    far_terms_k(L.position_type.xyz - p0, L.diffuse_a.w, L.specular_b.w, LIGHT_C(L), K);
    vec3 w = L.diffuse_a.rgb;
    for (uint i = 0u; i < 15u; ++i) {
        acc.c[0][i] += w.r * K[i];
        acc.c[1][i] += w.g * K[i];
        acc.c[2][i] += w.b * K[i];
    }
}

// Add light L (a point light at y) to the expansion about p0 (its F, J, H; K apart).
void far_accumulate(Light L, vec3 p0, inout FarAcc acc) {
    float G[FAR_TERMS_2];
    far_terms(L.position_type.xyz - p0, L.diffuse_a.w, L.specular_b.w, LIGHT_C(L), G);
    vec3 w = L.diffuse_a.rgb;
    for (uint k = 0u; k < FAR_TERMS_2; ++k) {
        acc.c[0][k] += w.r * G[k];
        acc.c[1][k] += w.g * G[k];
        acc.c[2][k] += w.b * G[k];
    }
}

// far_accumulate into a blocked sum.
void far_sum_light(Light L, vec3 p0, inout FarSum s) {
    far_accumulate(L, p0, s.block);
    s.n += 1u;
    if (s.n == FAR_BLOCK) far_fold(s);
}

// Indices of J_aj and H_ajk among the terms (both symmetric).
const uint FAR_J[9] = uint[9](3u, 6u, 7u, 6u, 4u, 8u, 7u, 8u, 5u);
const uint FAR_H[27] = uint[27](9u, 12u, 13u, 12u, 14u, 18u, 13u, 18u, 16u,
                                12u, 14u, 18u, 14u, 10u, 15u, 18u, 15u, 17u,
                                13u, 18u, 16u, 18u, 15u, 17u, 16u, 17u, 11u);

// Add a group of lights (a hierarchy node) with weight W, first moment S1 and second moment
// M2 of the offsets s = y - Y about its centre Y, in one channel, to the expansion about p0
// (eq:far-group; src/far_field.rs, group_terms): the second-order Taylor polynomial of
// sum_i w_i F(r0 + s_i - delta) in e_i = s_i - delta is the local expansion with
//   F0 = W F + J S1 + 1/2 H : M2,   J' = W J + H S1,   H' = W H   (F, J, H at r0 = Y - p0).
void far_group_channel(float G[FAR_TERMS_2], float W, vec3 S1, float M2[6],
                       inout float C[FAR_TERMS_2]) {
    // M2 in J's order (xx yy zz xy xz yz): M2[FAR_J[3j + k] - 3]
    for (uint a = 0u; a < 3u; ++a) {
        float f = W * G[a];
        for (uint j = 0u; j < 3u; ++j) {
            f += G[FAR_J[3u * a + j]] * S1[j];
            for (uint k = 0u; k < 3u; ++k) {
                f += 0.5 * G[FAR_H[9u * a + 3u * j + k]] * M2[FAR_J[3u * j + k] - 3u];  // eq:far-group
            }
        }
        C[a] += f;
    }
    for (uint a = 0u; a < 3u; ++a) {
        for (uint j = a; j < 3u; ++j) {
            float v = W * G[FAR_J[3u * a + j]];
            for (uint k = 0u; k < 3u; ++k) v += G[FAR_H[9u * a + 3u * j + k]] * S1[k];
            C[FAR_J[3u * a + j]] += v;
        }
    }
    for (uint k = 9u; k < FAR_TERMS_2; ++k) C[k] += W * G[k];
}

// Index among K's 15 terms of K_ajkl (symmetric), by how many x (5 nx) and y it holds.
const uint FAR_KI[25] = uint[25](2u, 8u, 11u, 6u, 1u, 7u, 14u, 13u, 5u, 0u, 10u, 12u, 9u, 0u,
                                 0u, 4u, 3u, 0u, 0u, 0u, 0u, 0u, 0u, 0u, 0u);
uint far_k_index(uint a, uint j, uint k, uint l) {
    uint nx = uint(a == 0u) + uint(j == 0u) + uint(k == 0u) + uint(l == 0u);
    uint ny = uint(a == 1u) + uint(j == 1u) + uint(k == 1u) + uint(l == 1u);
    return FAR_KI[5u * nx + ny];
}

// What a group's third moments add, in one channel (eq:far-group-3; src/far_field.rs,
// group_terms_3): the third-order Taylor polynomial of sum_i w_i F(r0 + s_i - delta) in
// e_i = s_i - delta adds to far_group_channel's expansion
//   F0 += 1/6 K : M3,   J' += 1/2 K : M2,   H' += K S1,   K' = W K   (K at r0 = Y - p0).
// (Each group once per tile: the loops are over constant indices, unrolled.)
void far_group_channel_3(float K[15], float W, vec3 S1, float M2[6], float M3[10],
                         inout float C[FAR_TERMS_2], inout float CK[15]) {
    for (uint a = 0u; a < 3u; ++a) {
        float f = 0.0;
        for (uint j = 0u; j < 3u; ++j) {
            for (uint k = 0u; k < 3u; ++k) {
                for (uint l = 0u; l < 3u; ++l) {
                    f += K[far_k_index(a, j, k, l)] * M3[FAR_H[9u * j + 3u * k + l] - 9u];
                }
            }
        }
        C[a] += f / 6.0;   // eq:far-group-3
    }
    for (uint a = 0u; a < 3u; ++a) {
        for (uint j = a; j < 3u; ++j) {
            float v = 0.0;
            for (uint k = 0u; k < 3u; ++k) {
                for (uint l = 0u; l < 3u; ++l) {
                    v += K[far_k_index(a, j, k, l)] * M2[FAR_J[3u * k + l] - 3u];
                }
            }
            C[FAR_J[3u * a + j]] += 0.5 * v;
            for (uint k = j; k < 3u; ++k) {
                float h = 0.0;
                for (uint l = 0u; l < 3u; ++l) h += K[far_k_index(a, j, k, l)] * S1[l];
                C[FAR_H[9u * a + 3u * j + k]] += h;
            }
        }
    }
    for (uint i = 0u; i < 15u; ++i) CK[i] += W * K[i];
}

// Add node N as a group (eq:far-group) into the blocked sum s, and with `third` to third
// order (eq:far-group-3): its K terms into kacc.
void far_sum_group(Node N, vec3 p0, bool third, inout FarSum s, inout FarK kacc) {
    vec3 r0 = N.centre_flags.xyz - p0;
    float G[FAR_TERMS_2], K[15];
    far_terms(r0, N.att.x, N.att.y, N.att.z, G);
    if (third) far_terms_k(r0, N.att.x, N.att.y, N.att.z, K);
    for (uint ch = 0u; ch < 3u; ++ch) {
        vec4 m0 = N.m2[2u * ch], m1 = N.m2[2u * ch + 1u];
        float M2[6] = float[6](m0.x, m0.y, m0.z, m0.w, m1.x, m1.y);
        float C[FAR_TERMS_2] = s.block.c[ch];
        far_group_channel(G, N.abs_w[ch].w, N.s1[ch].xyz, M2, C);
        if (third) {
            vec4 t0 = N.m3[3u * ch], t1 = N.m3[3u * ch + 1u], t2 = N.m3[3u * ch + 2u];
            float M3[10] = float[10](t0.x, t0.y, t0.z, t0.w, t1.x, t1.y, t1.z, t1.w, t2.x,
                                     t2.y);
            float CK[15] = kacc.c[ch];
            far_group_channel_3(K, N.abs_w[ch].w, N.s1[ch].xyz, M2, M3, C, CK);
            kacc.c[ch] = CK;
        }
        s.block.c[ch] = C;
    }
    s.n += 1u;
    if (s.n == FAR_BLOCK) far_fold(s);
}

// n . T(p0 + d) for one channel: the FAR_TERMS coefficients of C from `base`.
float far_dot(float C[3u * FAR_TERMS], uint base, vec3 d, vec3 n) {
    float f0 = C[base], f1 = C[base + 1u], f2 = C[base + 2u];
    float jxx = C[base + 3u], jyy = C[base + 4u], jzz = C[base + 5u];
    float jxy = C[base + 6u], jxz = C[base + 7u], jyz = C[base + 8u];
    float hxxx = C[base + 9u], hyyy = C[base + 10u], hzzz = C[base + 11u];
    float hxxy = C[base + 12u], hxxz = C[base + 13u], hxyy = C[base + 14u];
    float hyyz = C[base + 15u], hxzz = C[base + 16u], hyzz = C[base + 17u];
    float hxyz = C[base + 18u];
    float dx = d.x, dy = d.y, dz = d.z;

    // T_a = F0_a - sum_j J_aj d_j + 1/2 sum_jk H_ajk d_j d_k
    float tx = f0 - (jxx * dx + jxy * dy + jxz * dz)  // eq:far-expansion
             + 0.5 * (hxxx * dx * dx + hxyy * dy * dy + hxzz * dz * dz)
             + (hxxy * dx * dy + hxxz * dx * dz + hxyz * dy * dz);
    float ty = f1 - (jxy * dx + jyy * dy + jyz * dz)
             + 0.5 * (hxxy * dx * dx + hyyy * dy * dy + hyzz * dz * dz)
             + (hxyy * dx * dy + hxyz * dx * dz + hyyz * dy * dz);
    float tz = f2 - (jxz * dx + jyz * dy + jzz * dz)
             + 0.5 * (hxxz * dx * dx + hyyz * dy * dy + hzzz * dz * dz)
             + (hxyz * dx * dy + hxzz * dx * dz + hyzz * dy * dz);
    // K[n, d, d, d] = sum over a, j, k, l of K_ajkl n_a d_j d_k d_l: each of K's 15 terms
    // times, for each axis of it put on n, the orderings of the other three on d
    uint k0 = base + FAR_TERMS_2;
    float nx = n.x, ny = n.y, nz = n.z;
    float cubic = C[k0] * nx * dx * dx * dx + C[k0 + 1u] * ny * dy * dy * dy
                + C[k0 + 2u] * nz * dz * dz * dz
                + C[k0 + 3u] * (3.0 * nx * dx * dx * dy + ny * dx * dx * dx)        // xxxy
                + C[k0 + 4u] * (3.0 * nx * dx * dx * dz + nz * dx * dx * dx)        // xxxz
                + C[k0 + 5u] * (nx * dy * dy * dy + 3.0 * ny * dx * dy * dy)        // xyyy
                + C[k0 + 6u] * (3.0 * ny * dy * dy * dz + nz * dy * dy * dy)        // yyyz
                + C[k0 + 7u] * (nx * dz * dz * dz + 3.0 * nz * dx * dz * dz)        // xzzz
                + C[k0 + 8u] * (ny * dz * dz * dz + 3.0 * nz * dy * dz * dz)        // yzzz
                + 3.0 * (C[k0 + 9u] * (nx * dx * dy * dy + ny * dx * dx * dy)       // xxyy
                         + C[k0 + 10u] * (nx * dx * dz * dz + nz * dx * dx * dz)    // xxzz
                         + C[k0 + 11u] * (ny * dy * dz * dz + nz * dy * dy * dz)    // yyzz
                         + C[k0 + 12u] * (2.0 * nx * dx * dy * dz + ny * dx * dx * dz
                                          + nz * dx * dx * dy)                      // xxyz
                         + C[k0 + 13u] * (nx * dy * dy * dz + 2.0 * ny * dx * dy * dz
                                          + nz * dx * dy * dy)                      // xyyz
                         + C[k0 + 14u] * (nx * dy * dz * dz + ny * dx * dz * dz
                                          + 2.0 * nz * dx * dy * dz));              // xyzz
    return n.x * tx + n.y * ty + n.z * tz - cubic / 6.0;
}

#endif
