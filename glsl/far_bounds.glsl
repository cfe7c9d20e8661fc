// far_bounds.glsl: bounds of the far-field kernel's derivatives (far_field.glsl's header)
// over a range of distances [rho0, rho1], from which the remainders of an expansion are
// bounded: a tile's (cull_far.glsl: eq:far-remainder, eq:far-group-remainder) and one
// pixel's (pixel_cut.glsl). Each is a product of ratios that stay finite below rho = 1e4.

#ifndef FAR_BOUNDS_GLSL
#define FAR_BOUNDS_GLSL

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

// N4 / rho^8 at u = 1 / rho: g4 = g3' / rho = N4 / (rho^9 p^5) (sympy; src/far_field.rs,
// n3_n4), a polynomial in u with coefficients >= 0.
float far_n4(float u, float a, float b, float c) {
    float a2 = a * a, b2 = b * b, c2 = c * c;
    return (((((((105.0 * c2 * c2 * u + 525.0 * b * c2 * c) * u
                 + (540.0 * a * c2 * c + 1035.0 * b2 * c2)) * u
                + (2175.0 * a * b * c2 + 975.0 * b2 * b * c)) * u
               + (1134.0 * a2 * c2 + 3198.0 * a * b2 * c + 384.0 * b2 * b2)) * u
              + (3495.0 * a2 * b * c + 1815.0 * a * b2 * b)) * u
             + (1260.0 * a2 * a * c + 3315.0 * a2 * b2)) * u
            + 2805.0 * a2 * a * b) * u + 945.0 * a2 * a2;
}

// |g2|, |g3| and |g4| at rho (each falls with rho; src/far_field.rs, kernel_magnitudes_4),
// for the third-order expansion's remainder.
void far_magnitudes_4(float rho, float a, float b, float c, out float m2, out float m3,
                      out float m4) {
    float u = 1.0 / rho;
    float v = 1.0 / ((a * rho + b) * rho + c);
    float n2 = ((15.0 * a * a * rho + 21.0 * a * b) * rho + (10.0 * a * c + 8.0 * b * b)) *
                   rho * rho + (9.0 * b * c * rho + 3.0 * c * c);
    float v2 = v * v;
    m2 = n2 * v2 * (u * u * u * u * u) * v;
    m3 = far_n3(u, a, b, c) * u * v2 * v2;
    m4 = far_n4(u, a, b, c) * u * v2 * v2 * v;
}

// The fourth derivative's factors over rho in [rho0, rho1] (src/far_field.rs,
// quartic_factors): with r . e = sigma rho |e|, the fourth derivative of n . F along e is
// (n.r) |e|^4 B + (n.e) |e|^3 rho C, B = 3 g2 + 6 g3 rho^2 sigma^2 + g4 rho^4 sigma^4,
// C = sigma (12 g2 + 4 g3 rho^2 sigma^2) (g3 = g2' / rho, g4 = g3' / rho; g3 < 0 < g2, g4),
// each bounded as a whole over sigma in [-1, 1]; and |g3| at rho0 (e3), rounded up.
//
// That bound keeps the terms' cancellation but takes each magnitude at the end of the range
// that makes it largest, which costs far more than the cancellation saves where rho1 / rho0
// is not near 1 (a node's box against a tile's: at 1.5 about 13x). So each is also bounded
// termwise, |B| <= 3 |g2| + 6 |g3| rho^2 + |g4| rho^4 and |C| <= 12 |g2| + 4 |g3| rho^2, at
// rho0, where every term falls with rho on [rho0, oo) (src/far_field.rs,
// quartic_factors_termwise, quartic_bounds): |g2| always; |g3| rho^2 = n3(u) rho / p^4 and
// |g4| rho^4 = n4(u) rho^3 / p^5 (p = a rho^2 + b rho + c; n3, n4 polynomials in u = 1 / rho
// with coefficients >= 0) fall where 7 a rho^2 + 3 b rho - c > 0 and 7 a rho^2 + 2 b rho
// - 3 c > 0 (the second implies the first, and both hold from rho0 on once they hold there).
// The smaller of the two bounds is taken.
void far_quartic(float rho0, float rho1, float a, float b, float c, out float B, out float C,
                 out float e3) {
    float e2, e4, f2, f3, f4;   // |g2|, |g3|, |g4| at rho0 (largest), rho1 (smallest)
    far_magnitudes_4(rho0, a, b, c, e2, e3, e4);
    far_magnitudes_4(rho1, a, b, c, f2, f3, f4);
    e2 *= 1.0 + 1e-4;
    e3 *= 1.0 + 1e-4;
    e4 *= 1.0 + 1e-4;
    f2 *= 1.0 - 1e-4;
    f3 *= 1.0 - 1e-4;
    f4 *= 1.0 - 1e-4;
    float r0s = rho0 * rho0, r1s = rho1 * rho1;
    float q0 = 3.0 * e2, q1 = 6.0 * f3 * r0s, q2 = e4 * r1s * r1s;
    float positive = max(q0, q0 - q1 + q2);
    float s0 = 3.0 * f2, s1 = 6.0 * e3 * r1s, s2 = f4 * r0s * r0s;
    float x = s2 > 0.0 ? min(s1 / (2.0 * s2), 1.0) : 1.0;
    float negative = s1 * x - s0 - s2 * x * x;
    // (the cancellations' rounding: 1e-6 of the terms)
    B = max(max(positive, negative), 0.0) * (1.0 + 1e-4)
      + 1e-6 * (q0 + q1 + q2 + s0 + s1 + s2);
    float c1 = 12.0 * e2, c2 = 4.0 * f3 * r0s;
    float sg = c2 > 0.0 ? min(sqrt(c1 / (3.0 * c2)), 1.0) : 1.0;
    C = max(max(sg * (c1 - c2 * sg * sg), 4.0 * e3 * r1s - 12.0 * f2), 0.0) * (1.0 + 1e-4)
      + 1e-6 * (c1 + c2 + 4.0 * e3 * r1s + 12.0 * f2);
    float falls = (7.0 * a * rho0 + 2.0 * b) * rho0 - 3.0 * c;
    if (falls > 1e-4 * ((7.0 * a * rho0 + 2.0 * b) * rho0 + 3.0 * c)) {
        B = min(B, (3.0 * e2 + 6.0 * e3 * r0s + e4 * r0s * r0s) * (1.0 + 1e-4));
        C = min(C, (12.0 * e2 + 4.0 * e3 * r0s) * (1.0 + 1e-4));
    }
}

// Bounds of a group's terms where they are computed, at distance rc from the expansion centre
// (for their f32 rounding): |F| <= att (vc), |J| <= h + |g1| rc^2 (mj), |H| <= 3 |g1| rc +
// |g2| rc^3 (mh), |K| <= 3 |g1| + 6 |g2| rc^2 + |g2'| rc^4 (mk), each rounded up.
void term_sizes(float rc, float a, float b, float c, out float vc, out float mj, out float mh,
                out float mk) {
    float c1, c2, c3, unused2, c4, unused4;
    far_magnitudes(rc, a, b, c, c1, c2, c3);
    far_magnitudes_4(rc, a, b, c, unused2, c4, unused4);   // c4: |g3| = |g2'| / rho at rc
    float rcs = rc * rc;
    vc = (1.0 / ((a * rc + b) * rc + c)) * (1.0 + 1e-4);
    mj = (vc / rc + c1 * rcs) * (1.0 + 1e-4);
    mh = (3.0 * c1 * rc + c2 * rcs * rc) * (1.0 + 1e-4);
    mk = (3.0 * c1 + 6.0 * c2 * rcs + c4 * rcs * rcs) * (1.0 + 1e-4);
}

#endif
