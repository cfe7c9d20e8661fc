// gbuffer.frag: writes one G-buffer texel per covered pixel (no lighting here).
//
// Phong shading needs the interpolated normal renormalized per fragment (seed: "Interpolating
// Normals"); flat and Gouraud surfaces carry their finished colour from the vertex stage.
// Attachments, by slot (their formats, per the positions, normals and hdr knobs, and sizes
// are one table: src/gpu/formats.rs, printed in docs/architecture.md; encodings in
// gbuffer.glsl):
//   0 position  view-space position, w = 1 (or the view depth -z)
//   1 normal    view-space unit normal (or its octahedral code)
//   2 ids       object id + 1, primitive id (material and shading model are the object's:
//               gbuffer.glsl's load_ids reads them from its record)
//   3 color     vertex-lit colour (flat, Gouraud), 0 for Phong (only with VERTEX_LIGHTING: the
//               plan leaves it out otherwise). With DIRECT_OUTPUT (nothing lit per fragment: no
//               lighting pass runs) attachment 3 is the output image itself, cleared to the
//               background, and gets the finished colour (output_value, the `hdr` format)

#version 450
#extension GL_GOOGLE_include_directive : require

#include "lighting.glsl"
#define GBUFFER_WRITE
#include "gbuffer.glsl"

layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;  // times w with LINEAR_INTERPOLATION (see gbuffer.vert)
#if VERTEX_LIGHTING   // the colour and its w only where something is vertex-lit
layout(location = 2) in vec3 in_color;   // likewise
layout(location = 3) in float in_w;
#endif

layout(push_constant) uniform Push {
    uint object_index;
    uint object_id;
    uint material;
    uint shading;
} pc;

#if POSITIONS_DEPTH
layout(location = 0) out float g_position;
#else
layout(location = 0) out vec4 g_position;
#endif
#if NORMALS_OCT != 0
layout(location = 1) out uint g_normal;
#else
layout(location = 1) out vec4 g_normal;
#endif
layout(location = 2) out uvec2 g_ids;
#if VERTEX_LIGHTING || DIRECT_OUTPUT   // the plan: some object is flat or Gouraud
layout(location = 3) out vec4 g_color;
#endif

void main() {
#if POSITIONS_DEPTH
    g_position = -in_position.z;
#else
    g_position = vec4(in_position, 1.0);
#endif
    // Dividing by w is only needed for the colour; normalize() removes any scale from the normal.
    vec3 n = normalize_or_zero(in_normal);
#if NORMALS_OCT != 0
    g_normal = pack_normal(n);
#else
    g_normal = vec4(n, 0.0);
#endif
    g_ids = uvec2(pc.object_id, uint(gl_PrimitiveID));
#if DIRECT_OUTPUT && VERTEX_LIGHTING
    g_color = output_value(in_color / in_w);   // every drawn object is flat or Gouraud
#elif DIRECT_OUTPUT
    g_color = output_value(vec3(0.0));         // no object at all: never runs
#elif VERTEX_LIGHTING
    g_color = vec4(pc.shading == SHADING_PHONG ? vec3(0.0) : in_color / in_w, 1.0);
#endif
}
