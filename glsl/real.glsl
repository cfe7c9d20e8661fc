// real.glsl: the arithmetic type the lighting model runs in, and the limits of that type the
// model's guards use (the floor of the falloff's denominator, the smallest normal, the largest
// finite value, and the power-of-two scales of vectors.glsl). f32 unless the includer sets
// LIGHT_REAL to 16 or 64 (the `precision` knob; the includer also enables the extension).

#ifndef REAL_GLSL
#define REAL_GLSL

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

#endif
