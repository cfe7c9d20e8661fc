// common.glsl: the data layouts every shader shares.
//
// Mirrors src/gpu/layout.rs, where each struct's size and offsets are asserted at compile time.
// Every member is a vec4/mat4/uvec4, so std140 and std430 agree. The LIGHT_* and SHADING_*
// codes arrive as #defines generated from the Rust constants, so the two cannot drift apart.

#ifndef COMMON_GLSL
#define COMMON_GLSL

// The light record: 96 bytes (GpuLight), or, where the plan has no spot light (LIGHT_COMPACT,
// src/plan/frame_plan.rs), 64 bytes without the cone (GpuLightCompact): a directional light's direction
// takes the position's place and c the ambient's w. Shaders read the fields that differ
// through the LIGHT_* accessors below, never by name.
#ifndef LIGHT_COMPACT
#define LIGHT_COMPACT 0
#endif
#if LIGHT_COMPACT
struct Light {
    vec4 position_type;     // xyz: view-space position (point), or the unit direction the
                            //      light travels (directional); w: LIGHT_* code
    vec4 ambient_c;         // rgb: L_a (ambient intensity); w: attenuation c (constant term)
    vec4 diffuse_a;         // rgb: L_d; w: attenuation a (d^2 term)
    vec4 specular_b;        // rgb: L_s; w: attenuation b (d term)
};
#define LIGHT_DIRECTION(L) ((L).position_type.xyz)
#define LIGHT_LA(L) ((L).ambient_c.rgb)
#define LIGHT_C(L) ((L).ambient_c.w)
// No spot light exists in this layout: the cone reads are never reached for one.
#define LIGHT_SPOT_AXIS(L) vec3(0.0)
#define LIGHT_COS(L) (-1.0)
#define LIGHT_EXPONENT(L) 0.0
// No per-light range either (the plan folds a shared one into ATT_RANGE).
#define LIGHT_RANGE(L) 0.0
#else
struct Light {
    vec4 position_type;     // xyz: view-space position (point, spot); w: LIGHT_* code
    vec4 direction_cos;     // xyz: unit direction the light travels (l0 for spots); w: cos(theta)
    vec4 ambient_exponent;  // rgb: L_a (ambient intensity); w: spot exponent
    vec4 diffuse_a;         // rgb: L_d; w: attenuation a (d^2 term)
    vec4 specular_b;        // rgb: L_s; w: attenuation b (d term)
    vec4 c_pad;             // x: attenuation c (constant term); y: range R (0: no window)
};
#define LIGHT_DIRECTION(L) ((L).direction_cos.xyz)
#define LIGHT_LA(L) ((L).ambient_exponent.rgb)
#define LIGHT_C(L) ((L).c_pad.x)
#define LIGHT_SPOT_AXIS(L) ((L).direction_cos.xyz)
#define LIGHT_COS(L) ((L).direction_cos.w)
#define LIGHT_EXPONENT(L) ((L).ambient_exponent.w)
#define LIGHT_RANGE(L) ((L).c_pad.y)
#endif

struct Material {
    vec4 ka;                // rgb: k_a
    vec4 kd;                // rgb: k_d
    vec4 ks_shininess;      // rgb: k_s; w: shininess alpha
};

#ifdef LIGHT_REAL
#if LIGHT_REAL == 64
// Light and Material in f64, for precision = "f64" (gpu/layout.rs: GpuLight64, GpuMaterial64;
// always the 96-byte layout: the plan never makes f64 records compact).
struct Light64 {
    dvec4 position_type;
    dvec4 direction_cos;
    dvec4 ambient_exponent;
    dvec4 diffuse_a;
    dvec4 specular_b;
    dvec4 c_pad;
};

struct Material64 {
    dvec4 ka;
    dvec4 kd;
    dvec4 ks_shininess;
};
#endif
#endif

struct Object {
    mat4 model_view;        // model -> view, built in f64 on the host
    vec4 normal_matrix[3];  // columns of the inverse transpose of model_view's 3x3
    uvec4 info;             // x: material; y: SHADING_*; z: object id + 1
};

struct Frame {
    mat4 projection;        // view -> clip (Vulkan: depth 0..1, y down)
    vec4 background;        // rgb: colour of uncovered pixels
    uvec4 counts;           // x: light count; y: width; z: height
    vec4 ambient;           // rgb: sum of the ambient lights' intensities (culled lighting)
    vec4 unproject;         // the pixel rays of positions = "depth" (gbuffer.glsl)
};

// The culling pass's records (runs, light-tree nodes, tiles) are in cull_records.glsl, the
// many-lights part's.

#endif
