// surface64.glsl: the visible surface of a pixel rebuilt in f64 from its triangle, for
// `precision = "f64"` (src/settings.rs), exactly as the CPU reference does (src/reference.rs).
//
// The G-buffer's ids say which triangle the rasterizer saw at the pixel. Its three vertices
// go to clip space with the f64 matrix c_i = (P MV) v_i; for the pixel centre's NDC point
// (x, y) the perspective-correct barycentrics solve sum b_i (c_i.x - x c_i.w) = 0,
// sum b_i (c_i.y - y c_i.w) = 0, sum b_i = 1, i.e. b = A x E / sum(A x E) with
// A_i = c_i.x - x c_i.w and E_i = c_i.y - y c_i.w (then clamped at 0, as the reference does).
// The point is sum b_i (MV v_i); the normal interpolates the unit view-space vertex normals
// with b (or, for interpolation = "linear", the screen-linear weights b_i w_i / sum b_j w_j)
// and is renormalized. Vertex-lit (flat, Gouraud) pixels get the same weights for their three
// vertex colours, which the lighting pass evaluates in f64 at the vertices' shade points.
// Nothing here is rounded to f32: the f32 G-buffer never enters the f64 lighting.
//
// Needs GL_ARB_gpu_shader_fp64, the FrameBlock as `frame`, and LINEAR_INTERPOLATION.

#ifndef SURFACE64_GLSL
#define SURFACE64_GLSL

// Light64 and Material64 are in common.glsl (shade_light reads them).

struct Object64 {           // GpuObject64
    dmat4 model_view;
    dmat4 clip;             // projection * model_view
    dvec4 normal_matrix[3];
    uvec4 info;             // x: first index; y: vertex offset
    uvec4 pad;
};

struct Vertex64 {           // GpuVertex64, model space
    dvec4 position;
    dvec4 normal;
    dvec4 shade_point;
};

layout(set = 0, binding = 25, std430) readonly buffer Objects64 { Object64 objects64[]; };
layout(set = 0, binding = 26, std430) readonly buffer Vertices64 { Vertex64 vertices64[]; };
layout(set = 0, binding = 27, std430) readonly buffer Indices { uint indices[]; };
layout(set = 0, binding = 28, std430) readonly buffer Lights64 { Light64 lights64[]; };
layout(set = 0, binding = 29, std430) readonly buffer Materials64 { Material64 materials64[]; };

// The triangle behind a pixel, in view space.
struct Surface64 {
    dvec3 p;                // the point the pixel centre sees
    dvec3 n;                // its interpolated unit normal
    dvec3 weights;          // the vertices' interpolation weights
    dvec3 shade_point[3];   // where each vertex is lit (vertex-lit objects)
    dvec3 vertex_normal[3]; // each vertex's unit normal
};

// ids as the G-buffer holds them: object id + 1, primitive id.
Surface64 surface64(uvec4 ids, ivec2 px) {
    Object64 o = objects64[ids.x - 1u];
    dmat3 nm = dmat3(o.normal_matrix[0].xyz, o.normal_matrix[1].xyz, o.normal_matrix[2].xyz);
    dvec2 ndc = (dvec2(px) + 0.5lf) / dvec2(frame.counts.yz) * 2.0lf - 1.0lf;
    Surface64 s;
    dvec4 c[3];
    dvec3 vp[3];
    for (int i = 0; i < 3; ++i) {
        uint k = indices[o.info.x + 3u * ids.y + uint(i)] + o.info.y;
        Vertex64 v = vertices64[k];
        c[i] = o.clip * dvec4(v.position.xyz, 1.0lf);
        vp[i] = (o.model_view * dvec4(v.position.xyz, 1.0lf)).xyz;
        s.shade_point[i] = (o.model_view * dvec4(v.shade_point.xyz, 1.0lf)).xyz;
        s.vertex_normal[i] = normalize_or_zero(nm * v.normal.xyz);
    }
    dvec3 a = dvec3(c[0].x - ndc.x * c[0].w, c[1].x - ndc.x * c[1].w, c[2].x - ndc.x * c[2].w);
    dvec3 e = dvec3(c[0].y - ndc.y * c[0].w, c[1].y - ndc.y * c[1].w, c[2].y - ndc.y * c[2].w);
    dvec3 cr = cross(a, e);
    double sum = cr.x + cr.y + cr.z;
    // The rasterizer covered the pixel; an edge-on triangle (sum 0) takes its centroid.
    dvec3 b = sum != 0.0lf ? max(cr / sum, dvec3(0.0lf)) : dvec3(1.0lf / 3.0lf);
#if LINEAR_INTERPOLATION
    dvec3 q = b * dvec3(c[0].w, c[1].w, c[2].w);
    s.weights = q / (q.x + q.y + q.z);
#else
    s.weights = b;
#endif
    s.p = b.x * vp[0] + b.y * vp[1] + b.z * vp[2];
    s.n = normalize_or_zero(s.weights.x * s.vertex_normal[0] + s.weights.y * s.vertex_normal[1]
                            + s.weights.z * s.vertex_normal[2]);
    return s;
}

#endif
