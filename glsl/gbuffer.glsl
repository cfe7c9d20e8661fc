// gbuffer.glsl: how positions and normals are stored in the G-buffer and read back, per the
// `positions` and `normals` knobs (src/settings.rs; formats in src/gpu/formats.rs).
//
//   POSITIONS_DEPTH 0: position attachment RGBA32F, the interpolated view-space point.
//   POSITIONS_DEPTH 1: R32F, the view depth d = -z; the point is rebuilt on the ray through
//                      the pixel centre: p = d (ax (x + 1/2) + bx, ay (y + 1/2) + by, -1), with
//                      frame.unproject = (ax, bx, ay, by) built on the host in f64 from the
//                      projection. Error: the rounding of d and of the ray (a few f32 ulps).
//   NORMALS_OCT 0:  normal attachment RGBA32F.
//   NORMALS_OCT 16: octahedral map (Meyer et al. 2010, "On floating-point normal vectors"):
//                   the unit sphere onto the square |u| + |v| <= 1 folded to [-1, 1]^2, each
//                   coordinate rounded to a 16-bit snorm, both in one R32UI texel.
//   NORMALS_OCT 8:  the same with 8-bit snorms in an R16UI texel.
//   The zero normal (a degenerate triangle) has its own code, -1 - 1/32767 (resp. 1/127) on
//   both axes, which packSnorm never produces: it decodes to zero, as the f32 layout stores it.
//
//   ids: RG32UI, object id + 1 (0: no surface) and primitive id. The material and the shading
//        model are the object's (its record in the objects buffer), so no pixel stores them.
//
// The includer declares the Frame block as `frame` before including this file (for
// `unproject`), and binds the position, normal and ids images and the objects buffer at
// G_POSITION_BINDING, G_NORMAL_BINDING, G_IDS_BINDING and G_OBJECTS_BINDING (gbuffer.frag
// includes it for the encoders only, with GBUFFER_WRITE).

#ifndef GBUFFER_GLSL
#define GBUFFER_GLSL

#ifndef POSITIONS_DEPTH
#define POSITIONS_DEPTH 0
#endif
#ifndef NORMALS_OCT
#define NORMALS_OCT 0
#endif

vec2 sign_not_zero(vec2 v) {
    return vec2(v.x >= 0.0 ? 1.0 : -1.0, v.y >= 0.0 ? 1.0 : -1.0);
}

// A unit vector onto the octahedral square [-1, 1]^2.
vec2 oct_encode(vec3 n) {
    vec2 p = n.xy / (abs(n.x) + abs(n.y) + abs(n.z));
    return n.z >= 0.0 ? p : (1.0 - abs(p.yx)) * sign_not_zero(p);
}

// Back from the square to a unit vector.
vec3 oct_decode(vec2 e) {
    vec3 v = vec3(e, 1.0 - abs(e.x) - abs(e.y));
    if (v.z < 0.0) v.xy = (1.0 - abs(v.yx)) * sign_not_zero(v.xy);
    return normalize(v);
}

#if NORMALS_OCT == 16
const uint OCT_ZERO = 0x80008000u;   // both 16-bit fields -32768
#elif NORMALS_OCT == 8
const uint OCT_ZERO = 0x8080u;       // both 8-bit fields -128
#endif

#if NORMALS_OCT != 0
uint pack_normal(vec3 n) {
    if (!(abs(n.x) + abs(n.y) + abs(n.z) > 0.0)) return OCT_ZERO;
#if NORMALS_OCT == 16
    return packSnorm2x16(oct_encode(n));
#else
    return packSnorm4x8(vec4(oct_encode(n), 0.0, 0.0)) & 0xffffu;
#endif
}

vec3 unpack_normal(uint c) {
    if (c == OCT_ZERO) return vec3(0.0);
#if NORMALS_OCT == 16
    return oct_decode(unpackSnorm2x16(c));
#else
    return oct_decode(unpackSnorm4x8(c).xy);
#endif
}
#endif

#ifndef GBUFFER_WRITE
#if POSITIONS_DEPTH
layout(set = 0, binding = G_POSITION_BINDING, r32f) uniform readonly image2D g_position;
#else
layout(set = 0, binding = G_POSITION_BINDING, rgba32f) uniform readonly image2D g_position;
#endif
#if NORMALS_OCT == 16
layout(set = 0, binding = G_NORMAL_BINDING, r32ui) uniform readonly uimage2D g_normal;
#elif NORMALS_OCT == 8
layout(set = 0, binding = G_NORMAL_BINDING, r16ui) uniform readonly uimage2D g_normal;
#else
layout(set = 0, binding = G_NORMAL_BINDING, rgba32f) uniform readonly image2D g_normal;
#endif

// The view-space point the G-buffer holds at pixel px.
vec3 load_position(ivec2 px) {
#if POSITIONS_DEPTH
    float d = imageLoad(g_position, px).x;
    vec2 c = vec2(px) + 0.5;
    vec4 u = frame.unproject;
    return d * vec3(u.x * c.x + u.y, u.z * c.y + u.w, -1.0);
#else
    return imageLoad(g_position, px).xyz;
#endif
}

// The view-space normal at pixel px (unit, or zero for a degenerate triangle).
vec3 load_normal(ivec2 px) {
#if NORMALS_OCT != 0
    return unpack_normal(imageLoad(g_normal, px).x);
#else
    return imageLoad(g_normal, px).xyz;
#endif
}

layout(set = 0, binding = G_IDS_BINDING, rg32ui) uniform readonly uimage2D g_ids;
layout(set = 0, binding = G_OBJECTS_BINDING, std430) readonly buffer GObjects {
    Object g_objects[];
};

// The ids at pixel px as (object id + 1, primitive id, material, SHADING_*): the last two from
// the object's record; all 0 where no surface was drawn.
uvec4 load_ids(ivec2 px) {
    uvec2 id = imageLoad(g_ids, px).xy;
    uvec4 info = g_objects[max(id.x, 1u) - 1u].info;   // in bounds even for id 0
    return id.x != 0u ? uvec4(id, info.x, info.y) : uvec4(0u);
}
#endif

#endif
