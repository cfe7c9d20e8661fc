// lighting.glsl: the classic local lighting model, one light at a time.
//
// Every shader that lights anything includes this file (lighting.comp per fragment for Phong
// shading, gbuffer.vert per vertex for Gouraud and per face for flat shading), and
// src/lighting.rs implements the same formula in f64 as the reference. In view space (viewer at
// the origin, v = normalize(-p)), for one light:
//
//   I = att * spot * ( k_a L_a  +  k_d max(0, l.n) L_d  +  [l.n > 0] k_s max(0, r.v)^alpha L_s )
//
//   att  = 1 / max((a d + b) d + c, ATTENUATION_FLOOR)          point and spot lights, else 1
//   spot = (l0 . -l)^e  inside the cone (l0 . -l >= cos theta), 0 outside;  spot lights, else 1
//   Phong:        r = 2 (l.n) n - l,        specular term max(0, r.v)^alpha
//   Blinn-Phong:  h = (l + v) / |l + v|,    specular term max(0, n.h)^alpha
//
// An ambient light contributes k_a L_a alone. Guards (same in lighting.rs): x^e is 0 for x <= 0
// (lavapipe's pow(0,0) is 0, other drivers' 1); normalizing a zero vector gives zero, not NaN;
// specular needs l.n > 0 so lights behind the surface make no highlight. Lengths divide by the
// largest component before squaring (dir_and_length): length() squares first and overflows
// above ~1.8e19, underflows below ~1e-19. (a d + b) d + c is 0, not NaN, for a = 0 and huge d.
//
// Needs SPECULAR_BLINN (0 or 1) and the LIGHT_* codes defined by the host; POW_MODE and
// LIGHT_REAL as described below.

#ifndef LIGHTING_GLSL
#define LIGHTING_GLSL

#include "common.glsl"

// The arithmetic type of shade_light: f32 unless the includer sets LIGHT_REAL to 64 or 16
// (lighting.comp, from the `precision` knob; it also enables the extension). `real` and
// `rvec3` are that type; LIGHT_T is the light record it reads (Light64 holds f64 values).
#ifndef LIGHT_REAL
#define LIGHT_REAL 32
#endif
#if LIGHT_REAL == 64
#define real double
#define rvec3 dvec3
#define LIGHT_T Light64
#define MATERIAL_T Material64
#elif LIGHT_REAL == 16
#define real float16_t
#define rvec3 f16vec3
#define LIGHT_T Light
#define MATERIAL_T Material
#else
#define real float
#define rvec3 vec3
#define LIGHT_T Light
#define MATERIAL_T Material
#endif
// How x^e is computed (the `pow` knob): 0 GLSL pow, 1 repeated squaring, 2 exp2(e log2 x).
#ifndef POW_MODE
#define POW_MODE 0
#endif

const float F32_MAX = 3.4028235e38;
#if LIGHT_REAL == 16
// f16: smallest normal and largest finite value (1e-30 and 1e30 do not exist there).
const real ATTENUATION_FLOOR = real(6.104e-5);
const real TINY = real(6.104e-5);
const real HUGE = real(6.0e4);
const real REAL_MAX = real(65504.0);
#else
const real ATTENUATION_FLOOR = real(1e-30);
const real TINY = real(1e-30);
const real HUGE = real(1e30);
const real REAL_MAX = real(F32_MAX);
#endif

#if LIGHT_REAL == 64
// GLSL has no double pow, exp or log: these are accurate to a few f64 ulps on the range the
// lighting model uses (x in (0, 1], e >= 0, so e log x <= 0).
const double LN2_HI = 6.93147180369123816490e-01lf;   // ln 2 split so k LN2_HI is exact
const double LN2_LO = 1.90821492927058770002e-10lf;

// log x = k ln 2 + log m, m in [sqrt(1/2), sqrt 2); log m = 2 atanh(s), s = (m-1)/(m+1),
// |s| <= 0.1716, by its series to s^23 (the next term is below 1e-18 relative).
double log_d(double x) {
    int k;
    double m = frexp(x, k);
    if (m < 0.70710678118654752lf) {
        m *= 2.0lf;
        k -= 1;
    }
    double s = (m - 1.0lf) / (m + 1.0lf);
    double s2 = s * s;
    double t = 1.0lf / 23.0lf;
    for (int j = 21; j >= 1; j -= 2) t = t * s2 + 1.0lf / double(j);
    return 2.0lf * s * t + double(k) * LN2_HI + double(k) * LN2_LO;
}

// exp y = 2^k e^r, |r| <= ln2 / 2, e^r by its Taylor series to r^17.
double exp_d(double y) {
    if (y < -745.0lf) return 0.0lf;
    if (y > 709.0lf) return 1.7976931348623157e308lf;
    double k = floor(y / (LN2_HI + LN2_LO) + 0.5lf);
    double r = (y - k * LN2_HI) - k * LN2_LO;
    double t = 1.0lf;
    for (int j = 17; j >= 1; --j) t = 1.0lf + t * r / double(j);
    return ldexp(t, int(k));
}
#endif

// x^e for x > 0 and e >= 0, as the `pow` knob says.
real pow_real(real x, real e) {
#if POW_MODE == 1
    // Repeated squaring for the integer part (exact for integer e up to the roundings of
    // ~2 log2(e) products), times x^fract(e) for the rest.
    real i = floor(e);
    real f = e - i;
    real r = real(1);
    real b = x;
    for (uint n = uint(min(float(i), 4294967040.0)); n != 0u; n >>= 1) {
        if ((n & 1u) != 0u) r *= b;
        b *= b;
    }
#if LIGHT_REAL == 64
    return f > 0.0lf ? r * exp_d(f * log_d(x)) : r;
#else
    return f > real(0) ? r * pow(x, f) : r;
#endif
#elif LIGHT_REAL == 64
    return exp_d(e * log_d(x));
#elif POW_MODE == 2
    return exp2(e * log2(x));
#else
    return pow(x, e);
#endif
}

real pow_pos(real x, real e) {
    return x > real(0) ? pow_real(x, e) : real(0);
}

// v / |v| and |v| without overflow or underflow; (0, 0) for the zero vector. The plain
// formula is exact enough wherever dot(v, v) is a normal f32 well inside its range; elsewhere
// divide by the largest component before squaring. (The branch is uniform across
// neighbouring pixels, so it costs next to nothing.)
rvec3 dir_and_length(rvec3 v, out real len) {
    real dd = dot(v, v);
    if (dd > TINY && dd < HUGE) {
        len = sqrt(dd);
        return v / len;
    }
    real m = max(max(abs(v.x), abs(v.y)), abs(v.z));
    if (!(m > real(0))) {
        len = real(0);
        return rvec3(0);
    }
    rvec3 u = v / m;
    real lu = length(u);                                          // in [1, sqrt 3]
    len = min(m * lu, REAL_MAX);                                  // finite, so 0 * len is 0
    return u / lu;
}

rvec3 normalize_or_zero(rvec3 v) {
    real len;
    return dir_and_length(v, len);
}

// Contribution of light L to the surface point p (view space) with unit normal n, seen along
// the unit vector v towards the viewer.
rvec3 shade_light(LIGHT_T L, MATERIAL_T m, rvec3 p, rvec3 n, rvec3 v) {
    uint type = uint(L.position_type.w);
    rvec3 ka = rvec3(m.ka.rgb);
    if (type == LIGHT_AMBIENT) {
        return ka * rvec3(L.ambient_exponent.rgb);                // seed: R_a = k_a
    }
    rvec3 l;                                                      // unit vector to the light
    real att = real(1);
    real spot = real(1);
    if (type == LIGHT_DIRECTIONAL) {
        l = -rvec3(L.direction_cos.xyz);                          // no position, no falloff
    } else {
        real d;
        l = dir_and_length(rvec3(L.position_type.xyz) - p, d);
        // seed: 1 / (a d^2 + b d + c), as (a d + b) d + c
        real q = (real(L.diffuse_a.w) * d + real(L.specular_b.w)) * d + real(L.c_pad.x);
        att = real(1) / max(q, ATTENUATION_FLOOR);
        if (type == LIGHT_SPOT) {
            real cos_phi = dot(rvec3(L.direction_cos.xyz), -l);  // seed: cos(phi) = l0 . l
            spot = cos_phi >= real(L.direction_cos.w)
                 ? pow_pos(cos_phi, real(L.ambient_exponent.w)) : real(0);
        }
    }
    real nl = dot(n, l);                                          // seed: l . n (Lambert)
#if SPECULAR_BLINN
    real rv = dot(n, normalize_or_zero(l + v));                   // seed: h = (l+v)/|l+v|
#else
    real rv = dot(real(2) * nl * n - l, v);                       // seed: r = 2(l.n)n - l
#endif
    real spec = (nl > real(0) && rv > real(0)) ? pow_real(rv, real(m.ks_shininess.w)) : real(0);
    rvec3 I = ka * rvec3(L.ambient_exponent.rgb)                  // k_a L_a
            + rvec3(m.kd.rgb) * max(nl, real(0)) * rvec3(L.diffuse_a.rgb)  // k_d max(0, l.n) L_d
            + rvec3(m.ks_shininess.rgb) * spec * rvec3(L.specular_b.rgb); // k_s max(0, r.v)^alpha L_s
    real s = att * spot;
    return s > real(0) ? s * I : rvec3(0);                        // never 0 * Inf
}

// Radiance beyond f32 (Inf) is written as F32_MAX, and the host counts such pixels
// (saturated); so is a NaN, which only overflowed products can make. No NaN is ever written.
// The test looks at the bits (exponent all ones): without SignedZeroInfNanPreserve the
// compiler may assume no Inf or NaN exists and drop a float comparison (it did, on lavapipe).
vec3 saturate_f32(vec3 c) {
    uvec3 exponent = floatBitsToUint(c) & 0x7f800000u;
    return mix(c, vec3(F32_MAX), equal(exponent, uvec3(0x7f800000u)));
}

#endif
