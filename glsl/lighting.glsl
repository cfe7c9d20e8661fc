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
//          times W(d) = clamp(1 - (d/R)^4, 0, 1)^2 for a light with a range R (opt-in, not
//          the seed's: the window Unreal, Frostbite and Filament use; exactly 0 from d = R)
//   spot = (l0 . -l)^e  inside the cone (l0 . -l >= cos theta), 0 outside;  spot lights, else 1
//   Phong:        r = 2 (l.n) n - l,        specular term max(0, r.v)^alpha
//   Blinn-Phong:  h = (l + v) / |l + v|,    specular term max(0, n.h)^alpha
//
// An ambient light contributes k_a L_a alone. Guards (same in lighting.rs): x^e is 0 for x <= 0
// (lavapipe's pow(0,0) is 0, other drivers' 1); normalizing a zero vector gives zero, not NaN;
// specular needs l.n > 0 so lights behind the surface make no highlight. Lengths rescale by a
// power of two before squaring where needed (dir_and_length): length() squares first and
// overflows above ~1.8e19, underflows below ~1e-19. (a d + b) d + c is 0, not NaN, for a = 0
// and huge d.
//
// Needs SPECULAR_BLINN and the LIGHT_* codes from the host; POW_MODE, LIGHT_REAL and the plan's
// defines (src/plan/frame_plan.rs: light types, folded constants, BLINN_SQUARED) are optional, see below.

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
// How x^e is computed (the `pow` knob): 0 GLSL pow, 1 repeated squaring, 2 exp2(e log2 x),
// 3 auto (squaring for a folded integer shininess, GLSL pow elsewhere: spec_pow).
#ifndef POW_MODE
#define POW_MODE 0
#endif

const float F32_MAX = 3.4028235e38;
#if LIGHT_REAL == 16
// f16: smallest normal and largest finite value (1e-30 and 1e30 do not exist there).
const real ATTENUATION_FLOOR = real(6.104e-5);
const real TINY = real(6.104e-5);
const real REAL_MAX = real(65504.0);
const real SCALE_ABOVE = real(64.0), SCALE_DOWN = real(0.0009765625);   // 2^-10
const real SCALE_BELOW = real(0.0625), SCALE_UP = real(128.0);          // 2^7
const real UNDO_DOWN = real(1024.0), UNDO_UP = real(0.0078125);        // 2^10, 2^-7
#elif LIGHT_REAL == 64
const real ATTENUATION_FLOOR = real(1e-30);
const real TINY = 1e-300lf;
const real REAL_MAX = 1.7976931348623157e308lf;
const real SCALE_ABOVE = 1e150lf, SCALE_DOWN = 2.409919865102884e-181lf;  // 2^-600
const real SCALE_BELOW = 1e-150lf, SCALE_UP = 4.149515568880993e180lf;    // 2^600
const real UNDO_DOWN = SCALE_UP, UNDO_UP = SCALE_DOWN;
#else
const real ATTENUATION_FLOOR = real(1e-30);
const real TINY = real(1.1754944e-38);                              // smallest normal
const real REAL_MAX = real(F32_MAX);
const real SCALE_ABOVE = 1e18, SCALE_DOWN = 7.888609052210118e-31;  // 2^-100
const real SCALE_BELOW = 1e-18, SCALE_UP = 1.2676506002282294e30;   // 2^100
const real UNDO_DOWN = SCALE_UP, UNDO_UP = SCALE_DOWN;              // the inverse scales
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

// How spec_pow raises the specular term, decided on the host (plan/defines.rs,
// spec_pow_defines): BLINN_SQUARED 1 where the plan folded an even integer shininess computed
// by squaring, so that with s = l + v, (n.h)^alpha = ((n.s)^2 / s.s)^(alpha/2): one square
// root and one division fewer per light (shade_light), and spec_pow raises its argument to
// alpha/2. SPEC_POW_CHAIN, where the folded shininess is an integer squared by the `pow`
// knob, is that exponent's repeated squaring as straight-line code: b is x^(2^k) at bit k,
// r the product of the bits set (at most 32 products).
#ifndef BLINN_SQUARED
#define BLINN_SQUARED 0
#endif

// x^alpha of the specular term (x^(alpha/2) with BLINN_SQUARED): the host's unrolled
// squaring, else the plan's folded shininess (SHININESS), else the material's.
real spec_pow(real x, MATERIAL_T m) {
#if defined(SPEC_POW_CHAIN)
    real r = real(1);
    real b = x;
    SPEC_POW_CHAIN
    return r;
#elif defined(SHININESS)
    return pow_real(x, real(SHININESS));
#else
    return pow_real(x, real(m.ks_shininess.w));
#endif
}

real pow_pos(real x, real e) {
    return x > real(0) ? pow_real(x, e) : real(0);
}

// The power of two (exact) that keeps dot(v, v) a normal number: 1 where the largest component
// of v is within [SCALE_BELOW, SCALE_ABOVE]. `undo` is its inverse, exactly.
real length_scale(rvec3 v, out real undo) {
    real m = max(max(abs(v.x), abs(v.y)), abs(v.z));
    bool above = m > SCALE_ABOVE, below = m < SCALE_BELOW;
    undo = above ? UNDO_DOWN : (below ? UNDO_UP : real(1));
    return above ? SCALE_DOWN : (below ? SCALE_UP : real(1));
}

// v / |v| and |v| without overflow or underflow; (0, 0) for the zero vector: v scaled by
// length_scale, then one inverse square root gives both. Selects, no branch: on lavapipe a
// branch to a rescaling path cost more than the arithmetic (1024 point lights: 1,119-1,139 ms
// with the branch, 941-956 without), and undoing the scale by its exact inverse rather than a
// division (the same bits: both round the same real number) saved about 5% (869-877 ms
// against 910-934; docs/plans.md).
rvec3 dir_and_length(rvec3 v, out real len) {
    real undo;
    rvec3 u = v * length_scale(v, undo);
    real dd = dot(u, u);
    real inv = inversesqrt(max(dd, TINY));                      // v = 0: u * inv = 0
    len = min(dd * inv * undo, REAL_MAX);
    return u * inv;
}

// v scaled as dir_and_length scales it: dot(u, u) neither overflows nor underflows, and u has
// v's direction exactly.
rvec3 scaled_for_dot(rvec3 v) {
    real undo;
    return v * length_scale(v, undo);
}

rvec3 normalize_or_zero(rvec3 v) {
    real len;
    return dir_and_length(v, len);
}

// The intensities every positional and directional light shares (the plan's LIGHT_*_SHARED:
// compile-time constants instead of per-light loads); ambient lights keep their own L_a.
#ifdef LIGHT_LA_SHARED
#define LIGHT_LA_OF(L) rvec3(LIGHT_LA_SHARED)
#else
#define LIGHT_LA_OF(L) rvec3(LIGHT_LA(L))
#endif
#ifdef LIGHT_LD_SHARED
#define LIGHT_LD_OF(L) rvec3(LIGHT_LD_SHARED)
#else
#define LIGHT_LD_OF(L) rvec3((L).diffuse_a.rgb)
#endif
#ifdef LIGHT_LS_SHARED
#define LIGHT_LS_OF(L) rvec3(LIGHT_LS_SHARED)
#else
#define LIGHT_LS_OF(L) rvec3((L).specular_b.rgb)
#endif

// What the frame's plan (src/plan/frame_plan.rs) leaves out; all 1 (everything in) unless the host says.
#ifndef HAS_AMBIENT_LIGHTS
#define HAS_AMBIENT_LIGHTS 1
#define HAS_POINT 1
#define HAS_SPOT 1
#define HAS_DIRECTIONAL 1
#define AMBIENT_TERM 1
#define SPECULAR_TERM 1
#define ATTENUATION_FOLDED 0
#define HAS_RANGE 1
#define RANGE_FOLDED 0
#define VERTEX_LIGHTING 1
#define SHADE_POINTS 1
#endif
#ifndef DIRECT_OUTPUT
#define DIRECT_OUTPUT 0   // 1: no lighting pass; the raster pass writes the output (gbuffer.frag)
#endif

// The range window W(d) = clamp(1 - (d/R)^4, 0, 1)^2 (1 where R = 0: no range). lighting.rs's
// range_window is the same in f64.
real range_window(real d, real R) {
    if (!(R > real(0))) return real(1);
    real x = d / R;
    if (!(x < real(1))) return real(0);   // also d = inf (and NaN)
    real x2 = x * x;
    real w = real(1) - x2 * x2;  // eq:range-window
    return w * w;
}

// Contribution of light L to the surface point p (view space) with unit normal n, seen along
// the unit vector v towards the viewer. Only the light types the plan keeps are compiled in.
rvec3 shade_light(LIGHT_T L, MATERIAL_T m, rvec3 p, rvec3 n, rvec3 v) {
    uint type = uint(L.position_type.w);
    rvec3 ka = rvec3(m.ka.rgb);
#if HAS_AMBIENT_LIGHTS
    if (type == LIGHT_AMBIENT) {
        return ka * rvec3(LIGHT_LA(L));                      // seed: R_a = k_a  // eq:ambient-light
    }
#endif
    rvec3 l;                                                      // unit vector to the light
    real att = real(1);
    real spot = real(1);
#if HAS_DIRECTIONAL
#if HAS_POINT || HAS_SPOT
    if (type == LIGHT_DIRECTIONAL)
#endif
    {
        l = -rvec3(LIGHT_DIRECTION(L));                           // no position, no falloff  // eq:directional
    }
#endif
#if HAS_POINT || HAS_SPOT
#if HAS_DIRECTIONAL
    else
#endif
    {
        real d;
        l = dir_and_length(rvec3(L.position_type.xyz) - p, d);
        // seed: 1 / (a d^2 + b d + c), as (a d + b) d + c (folded: the plan's shared a, b, c)
#if ATTENUATION_FOLDED
#if ATT_DISTANCE
        real q = (real(ATT_A) * d + real(ATT_B)) * d + real(ATT_C);
#else
        real q = real(ATT_C);
#endif
#else
        real q = (real(L.diffuse_a.w) * d + real(L.specular_b.w)) * d + real(LIGHT_C(L));
#endif
        att = real(1) / max(q, ATTENUATION_FLOOR);  // eq:falloff
#if HAS_RANGE
#if RANGE_FOLDED
        att *= range_window(d, real(ATT_RANGE));
#else
        att *= range_window(d, real(LIGHT_RANGE(L)));
#endif
#endif
#if HAS_SPOT
#if HAS_POINT
        if (type == LIGHT_SPOT)
#endif
        {
            real cos_phi = dot(rvec3(LIGHT_SPOT_AXIS(L)), -l);  // seed: cos(phi) = l0 . l  // eq:spot-cone
            spot = cos_phi >= real(LIGHT_COS(L))
                 ? pow_pos(cos_phi, real(LIGHT_EXPONENT(L))) : real(0);  // eq:spot-falloff
        }
#endif
    }
#endif
    real nl = dot(n, l);                                          // seed: l . n (Lambert)  // eq:lambert-cos
#if AMBIENT_TERM
    rvec3 I = ka * LIGHT_LA_OF(L);                                // k_a L_a  // eq:light-ambient-term
#else
    rvec3 I = rvec3(0);
#endif
    // precise: the driver may not move a folded intensity (a constant) next to k_d or k_s,
    // where 1e30 x 1e30 would overflow before the small factor (measured: the stress cases).
    precise rvec3 kd_nl = rvec3(m.kd.rgb) * max(nl, real(0));  // eq:lambert
    I += kd_nl * LIGHT_LD_OF(L);                                  // k_d max(0, l.n) L_d
#if SPECULAR_TERM
#if BLINN_SQUARED
    // seed: h = (l+v)/|l+v|, n.h > 0 iff n.s > 0; spec_pow takes (n.h)^2 = (n.s)^2 / s.s
    rvec3 s2 = scaled_for_dot(l + v);  // eq:blinn-squared
    real ns = dot(n, s2);
    real rv = ns;
    real rv_arg = ns * ns / max(dot(s2, s2), TINY);
#elif SPECULAR_BLINN
    real rv = dot(n, normalize_or_zero(l + v));                   // seed: h = (l+v)/|l+v|  // eq:blinn
    real rv_arg = rv;
#else
    real rv = dot(real(2) * nl * n - l, v);                       // seed: r = 2(l.n)n - l  // eq:reflection
    real rv_arg = rv;
#endif
    real spec = (nl > real(0) && rv > real(0)) ? spec_pow(rv_arg, m) : real(0);  // eq:specular-pow
    precise rvec3 ks_spec = rvec3(m.ks_shininess.rgb) * spec;  // eq:specular
    I += ks_spec * LIGHT_LS_OF(L);                                // k_s max(0, r.v)^alpha L_s
#endif
    real s = att * spot;
    if (!(s > real(0))) return rvec3(0);                          // never 0 * Inf
#if BRACKET_SCALED
    // The plan found a light whose bracket can near the arithmetic's largest value (three
    // terms near 3e38 overflow the sum although its product with a small falloff, s = 1e-3,
    // is representable): scale each term by s first. Two more products per light, so only
    // where a scene needs it (plan::Plan::bracket_max).
    precise rvec3 scaled = (s * kd_nl) * LIGHT_LD_OF(L);
#if AMBIENT_TERM
    scaled += (s * ka) * LIGHT_LA_OF(L);
#endif
#if SPECULAR_TERM
    scaled += (s * ks_spec) * LIGHT_LS_OF(L);
#endif
    return scaled;
#else
    return s * I;
#endif
}

// Radiance beyond f32 (Inf) is written as F32_MAX, and the host counts such pixels
// (saturated); so is a NaN, which only overflowed products can make. No NaN is ever written.
// The test looks at the bits (exponent all ones): without SignedZeroInfNanPreserve the
// compiler may assume no Inf or NaN exists and drop a float comparison (it did, on lavapipe).
vec3 saturate_f32(vec3 c) {
    uvec3 exponent = floatBitsToUint(c) & 0x7f800000u;
    return mix(c, vec3(F32_MAX), equal(exponent, uvec3(0x7f800000u)));
}

// What the output image stores (the `hdr` knob, HDR_F16): f32 saturates at F32_MAX
// (saturate_f32), f16 at its 65504 (a conversion would make Inf).
#ifndef HDR_F16
#define HDR_F16 0
#endif
vec4 output_value(vec3 radiance) {
    vec3 c = saturate_f32(radiance);
#if HDR_F16
    c = min(c, vec3(65504.0));
#endif
    return vec4(c, 1.0);
}

#endif
