// powers.glsl: x^e as the `pow` knob computes it (pow_real), the specular term's power
// (spec_pow, with the host's choices for a folded shininess), and the guarded pow_pos
// (x^e is 0 for x <= 0: lavapipe's pow(0, 0) is 0, other drivers' 1; neither is relied on).
// Needs real.glsl (and math64.glsl for LIGHT_REAL 64).

#ifndef POWERS_GLSL
#define POWERS_GLSL

// How x^e is computed (the `pow` knob): 0 GLSL pow, 1 repeated squaring, 2 exp2(e log2 x),
// 3 auto (squaring for a folded integer shininess, GLSL pow elsewhere: spec_pow).
#ifndef POW_MODE
#define POW_MODE 0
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

#endif
