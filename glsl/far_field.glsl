// far_field.glsl: the far field of a culling tile as a second-order local expansion, shared by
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
//   g1 = h' / rho,  g2 = g1' / rho.
//
// About the tile's centre p0 (r0 = y - p0, p = p0 + delta), summed over the far lights per
// channel: T(p) = F0 - J delta + 1/2 H[delta, delta] (eq:far-expansion), and a pixel adds
// k_d n . T(p). The remainder of one light is at most w M3 |delta|^3 / 6 with
//
//   M3 = 3 |g1| + 6 |g2| rho^2 + |g2'| rho^3   (the third derivative's terms, each bounded by
//                                               the product of its factors' norms)
//
// taken over the segment from p0 to p (inside the tile's box, so rho in [rho0, rho1]):
// |g1|, |g2| and |g2'| are sums of terms C rho^k / (rho^m q^n) with k <= m (sympy, in the
// docs), each falling with rho, so their values at rho0 bound them; rho^2 and rho^3 are taken
// at rho1 (eq:far-remainder).
//
// A group of lights (a node of the light hierarchy, gpu/tree.rs) joins the same expansion
// through its weight and its first and second moments about its centroid: the fast multipole
// method's multipole-to-local step (far_group_channel, at eq:far-group).

#ifndef FAR_FIELD_GLSL
#define FAR_FIELD_GLSL

// FAR_TERMS (19: per channel F0 (3), J (xx yy zz xy xz yz), H (10)) and FAR_VEC4S (16: per
// record (p0, far lights), then 3 x 19 coefficients) are the host's (gpu::layout::glsl_defines).
// H's terms: xxx yyy zzz xxy xxz xyy yyz xzz yzz xyz

struct FarAcc {
    float c[3][FAR_TERMS];
};

FarAcc far_zero() {
    FarAcc a;
    for (uint ch = 0u; ch < 3u; ++ch) {
        for (uint k = 0u; k < FAR_TERMS; ++k) a.c[ch][k] = 0.0;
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
        for (uint k = 0u; k < FAR_TERMS; ++k) {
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

// h, g1 and g2 at rho > 0 for coefficients (a, b, c), written as products of bounded ratios
// so that nothing overflows for rho up to the far field's limit (1e4).
void far_kernel(float rho, float a, float b, float c, out float h, out float g1, out float g2) {
    float u = 1.0 / rho;
    float p = (a * rho + b) * rho + c;   // a rho^2 + b rho + c
    float v = 1.0 / p;
    h = u * v;
    float s1 = ((3.0 * a * rho + 2.0 * b) * rho + c) * v;        // q' / p
    g1 = -s1 * (u * u * u) * v;
    float n2 = ((15.0 * a * a * rho + 21.0 * a * b) * rho + (10.0 * a * c + 8.0 * b * b)) *
                   rho * rho + (9.0 * b * c * rho + 3.0 * c * c);
    g2 = n2 * v * v * (u * u * u * u * u) * v;
}

// The expansion terms of a unit point light at r = y - p0: F, J and H there (the header).
void far_terms(vec3 r, float a, float b, float c, out float G[FAR_TERMS]) {
    float rho = length(r);
    float h, g1, g2;
    far_kernel(rho, a, b, c, h, g1, g2);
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

// Add light L (a point light at y) to the expansion about p0.
void far_accumulate(Light L, vec3 p0, inout FarAcc acc) {
    float G[FAR_TERMS];
    far_terms(L.position_type.xyz - p0, L.diffuse_a.w, L.specular_b.w, LIGHT_C(L), G);
    vec3 w = L.diffuse_a.rgb;
    for (uint k = 0u; k < FAR_TERMS; ++k) {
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
void far_group_channel(float G[FAR_TERMS], float W, vec3 S1, float M2[6],
                       inout float C[FAR_TERMS]) {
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
    for (uint k = 9u; k < FAR_TERMS; ++k) C[k] += W * G[k];
}

void far_accumulate_group(Node N, vec3 p0, inout FarAcc acc) {
    float G[FAR_TERMS];
    far_terms(N.centre_flags.xyz - p0, N.att.x, N.att.y, N.att.z, G);
    for (uint ch = 0u; ch < 3u; ++ch) {
        vec4 m0 = N.m2[2u * ch], m1 = N.m2[2u * ch + 1u];
        float M2[6] = float[6](m0.x, m0.y, m0.z, m0.w, m1.x, m1.y);
        float C[FAR_TERMS] = acc.c[ch];
        far_group_channel(G, N.abs_w[ch].w, N.s1[ch].xyz, M2, C);
        acc.c[ch] = C;
    }
}

// far_accumulate_group into a blocked sum.
void far_sum_group(Node N, vec3 p0, inout FarSum s) {
    far_accumulate_group(N, p0, s.block);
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
    return n.x * tx + n.y * ty + n.z * tz;
}

#endif
