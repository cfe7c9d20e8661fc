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
#include "real.glsl"        // the arithmetic type (LIGHT_REAL) and its limits
#if LIGHT_REAL == 64
#include "math64.glsl"      // log and exp in double
#endif
#include "powers.glsl"      // pow_real, spec_pow, pow_pos
#include "vectors.glsl"     // dir_and_length, normalize_or_zero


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
#ifndef BRACKET_SCALED
#define BRACKET_SCALED 0  // 1: shade_light scales each term by the falloff first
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

// The folded constants as expressions of a light L (the plan's ATT_*: every point and spot
// light shares a, b, c, or its range: a compile-time constant instead of a per-light load).
#if ATTENUATION_FOLDED && ATT_DISTANCE
#define FALLOFF_DENOMINATOR(L, d) ((real(ATT_A) * d + real(ATT_B)) * d + real(ATT_C))
#elif ATTENUATION_FOLDED
#define FALLOFF_DENOMINATOR(L, d) real(ATT_C)
#else
#define FALLOFF_DENOMINATOR(L, d) ((real(L.diffuse_a.w) * d + real(L.specular_b.w)) * d + real(LIGHT_C(L)))
#endif
#if RANGE_FOLDED
#define RANGE_OF(L) real(ATT_RANGE)
#else
#define RANGE_OF(L) real(LIGHT_RANGE(L))
#endif

// The light types the plan keeps: a type it leaves out is a branch the compiler removes.
const bool POSITIONAL = HAS_POINT != 0 || HAS_SPOT != 0;

// An ambient light contributes k_a L_a alone.
rvec3 ambient_light(LIGHT_T L, rvec3 ka) {
    return ka * rvec3(LIGHT_LA(L));                      // seed: R_a = k_a  // eq:ambient-light
}

// The unit vector from p towards a point or spot light, and its falloff `att`: seed
// 1 / (a d^2 + b d + c), written (a d + b) d + c, times the range window where lights have one.
rvec3 towards_light(LIGHT_T L, rvec3 p, out real att) {
    real d;
    rvec3 l = dir_and_length(rvec3(L.position_type.xyz) - p, d);
    real q = FALLOFF_DENOMINATOR(L, d);
    att = real(1) / max(q, ATTENUATION_FLOOR);  // eq:falloff
    if (HAS_RANGE != 0) {
        att *= range_window(d, RANGE_OF(L));
    }
    return l;
}

// A spot light's cone and falloff: (l0 . -l)^e inside the cone (l0 . -l >= cos theta), else 0.
real spot_factor(LIGHT_T L, rvec3 l) {
    real cos_phi = dot(rvec3(LIGHT_SPOT_AXIS(L)), -l);  // seed: cos(phi) = l0 . l  // eq:spot-cone
    return cos_phi >= real(LIGHT_COS(L))
         ? pow_pos(cos_phi, real(LIGHT_EXPONENT(L))) : real(0);  // eq:spot-falloff
}

// The specular factor: max(0, r.v)^alpha (Phong) or max(0, n.h)^alpha (Blinn-Phong), and 0
// where l.n <= 0 (no highlight from a light behind the surface).
real specular_factor(MATERIAL_T m, rvec3 n, rvec3 l, rvec3 v, real nl) {
    real rv;
    real rv_arg;
    if (BLINN_SQUARED != 0) {
        // seed: h = (l+v)/|l+v|, n.h > 0 iff n.s > 0; spec_pow takes (n.h)^2 = (n.s)^2 / s.s
        rvec3 s2 = scaled_for_dot(l + v);  // eq:blinn-squared
        real ns = dot(n, s2);
        rv = ns;
        rv_arg = ns * ns / max(dot(s2, s2), TINY);
    } else if (SPECULAR_BLINN != 0) {
        rv = dot(n, normalize_or_zero(l + v));                    // seed: h = (l+v)/|l+v|  // eq:blinn
        rv_arg = rv;
    } else {
        rv = dot(real(2) * nl * n - l, v);                        // seed: r = 2(l.n)n - l  // eq:reflection
        rv_arg = rv;
    }
    return (nl > real(0) && rv > real(0)) ? spec_pow(rv_arg, m) : real(0);  // eq:specular-pow
}

// Contribution of light L to the surface point p (view space) with unit normal n, seen along
// the unit vector v towards the viewer.
rvec3 shade_light(LIGHT_T L, MATERIAL_T m, rvec3 p, rvec3 n, rvec3 v) {
    uint type = uint(L.position_type.w);
    rvec3 ka = rvec3(m.ka.rgb);
    if (HAS_AMBIENT_LIGHTS != 0 && type == LIGHT_AMBIENT) {
        return ambient_light(L, ka);
    }
    rvec3 l;                                                      // unit vector to the light
    real att = real(1);
    real spot = real(1);
    if (HAS_DIRECTIONAL != 0 && (!POSITIONAL || type == LIGHT_DIRECTIONAL)) {
        l = -rvec3(LIGHT_DIRECTION(L));                           // no position, no falloff  // eq:directional
    } else if (POSITIONAL) {
        l = towards_light(L, p, att);
        if (HAS_SPOT != 0 && (HAS_POINT == 0 || type == LIGHT_SPOT)) {
            spot = spot_factor(L, l);
        }
    }
    real nl = dot(n, l);                                          // seed: l . n (Lambert)  // eq:lambert-cos
    rvec3 I = AMBIENT_TERM != 0 ? ka * LIGHT_LA_OF(L) : rvec3(0); // k_a L_a  // eq:light-ambient-term
    // precise: the driver may not move a folded intensity (a constant) next to k_d or k_s,
    // where 1e30 x 1e30 would overflow before the small factor (measured: the stress cases).
    precise rvec3 kd_nl = rvec3(m.kd.rgb) * max(nl, real(0));  // eq:lambert
    I += kd_nl * LIGHT_LD_OF(L);                                  // k_d max(0, l.n) L_d
    precise rvec3 ks_spec = rvec3(0);
    if (SPECULAR_TERM != 0) {
        real spec = specular_factor(m, n, l, v, nl);
        ks_spec = rvec3(m.ks_shininess.rgb) * spec;  // eq:specular
        I += ks_spec * LIGHT_LS_OF(L);                            // k_s max(0, r.v)^alpha L_s
    }
    real s = att * spot;
    if (!(s > real(0))) return rvec3(0);                          // never 0 * Inf
    if (BRACKET_SCALED == 0) {
        return s * I;
    }
    // The plan found a light whose bracket can near the arithmetic's largest value (three
    // terms near 3e38 overflow the sum although its product with a small falloff, s = 1e-3,
    // is representable): scale each term by s first. Two more products per light, so only
    // where a scene needs it (plan::Plan::bracket_max).
    precise rvec3 scaled = (s * kd_nl) * LIGHT_LD_OF(L);
    if (AMBIENT_TERM != 0) {
        scaled += (s * ka) * LIGHT_LA_OF(L);
    }
    if (SPECULAR_TERM != 0) {
        scaled += (s * ks_spec) * LIGHT_LS_OF(L);
    }
    return scaled;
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
