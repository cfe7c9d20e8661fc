// gbuffer.vert: the raster pass's vertex stage.
//
// Transforms positions by the model-view matrix and normals by its inverse transpose (seed:
// "Transforming Normals", N = (M^-1)^T, built on the host in f64), renormalizing the result.
// For flat and Gouraud objects it also evaluates the lighting model here (seed: "Shading
// Models"): at the vertex with the vertex normal (Gouraud), or at the face centroid with the
// face normal (flat; every vertex of a flat face carries the same centroid and normal, so all
// three produce the same colour). Phong objects are lit later, per fragment, in lighting.comp.
//
// Needs LINEAR_INTERPOLATION (0: perspective-correct, 1: linear in screen space) and
// SPECULAR_BLINN from the host.

#version 450
#extension GL_GOOGLE_include_directive : require

#include "common.glsl"
#include "lighting.glsl"

layout(location = 0) in vec3 in_position;     // model space
layout(location = 1) in vec3 in_normal;       // model space, unit
#if SHADE_POINTS   // the plan: some vertex-lit object has a light that depends on the point
layout(location = 2) in vec3 in_shade_point;  // model space: where vertex lighting is evaluated
#endif

// binding 0: projection, background, light count
layout(set = 0, binding = 0, std140) uniform FrameBlock { Frame frame; };
// binding 1: per-object matrices and ids, indexed by the push constant
layout(set = 0, binding = 1, std430) readonly buffer Objects { Object objects[]; };
// binding 2: all materials
layout(set = 0, binding = 2, std430) readonly buffer Materials { Material materials[]; };
// binding 3: all lights in view space (vertex lighting walks the whole list)
layout(set = 0, binding = 3, std430) readonly buffer Lights { Light lights[]; };

layout(push_constant) uniform Push {
    uint object_index;
    uint object_id;    // object index + 1
    uint material;
    uint shading;
} pc;

// With LINEAR_INTERPOLATION, normal and colour are sent premultiplied by clip w, and w itself
// alongside: the perspective-correct interpolant of (a w) divided by that of w is exactly the
// screen-linear interpolant of a. (lavapipe's `noperspective` gave NaN at frustum-clipped
// corners; this identity needs only `smooth` varyings.)
layout(location = 0) out vec3 out_position;   // view space
layout(location = 1) out vec3 out_normal;     // view space
#if VERTEX_LIGHTING   // the plan: some object is flat or Gouraud
layout(location = 2) out vec3 out_color;      // vertex lighting result
layout(location = 3) out float out_w;         // clip w (LINEAR_INTERPOLATION), else 1
#endif

void main() {
    Object o = objects[pc.object_index];
    vec4 p = o.model_view * vec4(in_position, 1.0);
    mat3 normal_matrix = mat3(o.normal_matrix[0].xyz, o.normal_matrix[1].xyz, o.normal_matrix[2].xyz);
    vec3 n = normalize_or_zero(normal_matrix * in_normal);  // eq:normal-transform

    vec3 color = vec3(0.0);
#if VERTEX_LIGHTING   // the plan: some object is flat or Gouraud
    if (pc.shading != SHADING_PHONG) {
#if SHADE_POINTS
        vec3 ps = (o.model_view * vec4(in_shade_point, 1.0)).xyz;
#else
        vec3 ps = vec3(0.0);   // no light of this scene reads the point
#endif
        vec3 v = normalize_or_zero(-ps);
        Material m = materials[pc.material];
        for (uint i = 0u; i < frame.counts.x; ++i) {
            color += shade_light(lights[i], m, ps, n, v);  // eq:light-sum-vertex
        }
        color = saturate_f32(color);  // finite: interpolating finite colours makes no NaN
    }
#endif

    gl_Position = frame.projection * p;
#if LINEAR_INTERPOLATION
    float w = gl_Position.w;
#else
    float w = 1.0;
#endif
    out_position = p.xyz;
    out_normal = n * w;
#if VERTEX_LIGHTING
    out_color = color * w;
    out_w = w;
#endif
}
