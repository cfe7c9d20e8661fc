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
// Needs SPECULAR_BLINN (0 or 1) and the LIGHT_* codes defined by the host.

#ifndef LIGHTING_GLSL
#define LIGHTING_GLSL

#include "common.glsl"

const float ATTENUATION_FLOOR = 1e-30;
const float F32_MAX = 3.4028235e38;

float pow_pos(float x, float e) {
    return x > 0.0 ? pow(x, e) : 0.0;
}

// v / |v| and |v| without overflow or underflow; (0, 0) for the zero vector. The plain
// formula is exact enough wherever dot(v, v) is a normal f32 well inside its range; elsewhere
// divide by the largest component before squaring. (The branch is uniform across
// neighbouring pixels, so it costs next to nothing.)
vec3 dir_and_length(vec3 v, out float len) {
    float dd = dot(v, v);
    if (dd > 1e-30 && dd < 1e30) {
        len = sqrt(dd);
        return v / len;
    }
    float m = max(max(abs(v.x), abs(v.y)), abs(v.z));
    if (!(m > 0.0)) {
        len = 0.0;
        return vec3(0.0);
    }
    vec3 u = v / m;
    float lu = length(u);                                         // in [1, sqrt 3]
    len = min(m * lu, 3.4028235e38);                              // finite, so 0 * len is 0
    return u / lu;
}

vec3 normalize_or_zero(vec3 v) {
    float len;
    return dir_and_length(v, len);
}

// Contribution of light L to the surface point p (view space) with unit normal n, seen along
// the unit vector v towards the viewer.
vec3 shade_light(Light L, Material m, vec3 p, vec3 n, vec3 v) {
    uint type = uint(L.position_type.w);
    if (type == LIGHT_AMBIENT) {
        return m.ka.rgb * L.ambient_exponent.rgb;                 // seed: R_a = k_a
    }
    vec3 l;                                                       // unit vector to the light
    float att = 1.0;
    float spot = 1.0;
    if (type == LIGHT_DIRECTIONAL) {
        l = -L.direction_cos.xyz;                                 // no position, no falloff
    } else {
        float d;
        l = dir_and_length(L.position_type.xyz - p, d);
        // seed: 1 / (a d^2 + b d + c), as (a d + b) d + c
        att = 1.0 / max((L.diffuse_a.w * d + L.specular_b.w) * d + L.c_pad.x, ATTENUATION_FLOOR);
        if (type == LIGHT_SPOT) {
            float cos_phi = dot(L.direction_cos.xyz, -l);         // seed: cos(phi) = l0 . l
            spot = cos_phi >= L.direction_cos.w ? pow_pos(cos_phi, L.ambient_exponent.w) : 0.0;
        }
    }
    float nl = dot(n, l);                                         // seed: l . n (Lambert)
#if SPECULAR_BLINN
    float rv = dot(n, normalize_or_zero(l + v));                  // seed: h = (l+v)/|l+v|
#else
    float rv = dot(2.0 * nl * n - l, v);                          // seed: r = 2(l.n)n - l
#endif
    float spec = (nl > 0.0 && rv > 0.0) ? pow(rv, m.ks_shininess.w) : 0.0;
    vec3 I = m.ka.rgb * L.ambient_exponent.rgb                    // k_a L_a
           + m.kd.rgb * max(nl, 0.0) * L.diffuse_a.rgb            // k_d max(0, l.n) L_d
           + m.ks_shininess.rgb * spec * L.specular_b.rgb;        // k_s max(0, r.v)^alpha L_s
    float s = att * spot;
    return s > 0.0 ? s * I : vec3(0.0);                          // never 0 * Inf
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
