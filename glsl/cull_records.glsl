// cull_records.glsl: the records the culling pass reads and writes (the many-lights part):
// runs of lights, light-tree nodes and tile records. Mirrors src/gpu/layout.rs (GpuRun,
// GpuNode, GpuTile), where each struct's size and offsets are asserted at compile time.

#ifndef CULL_RECORDS_GLSL
#define CULL_RECORDS_GLSL

// RUN consecutive lights (of the light buffer, or of a super tile's list) bounded together by
// the culling pass: every field bounds every member (gpu/layout.rs, GpuRun).
struct Run {
    vec4 box_min;           // xyz: smallest position; w: 1 if a member has no position
    vec4 box_max_la;        // xyz: largest position; w: largest L_a (any channel)
    vec4 att_ld;            // xyz: smallest attenuation a, b, c; w: largest L_d
    vec4 sum_a_ls;          // rgb: sum of L_a (rounded up); w: largest L_s
    vec4 sum_d_cos;         // rgb: sum of L_d; w: smallest cos(theta) (-1: a point light)
    vec4 sum_s;             // rgb: sum of L_s
    vec4 spot_axis_spread;  // xyz: axis of the spot axes; w: largest angle to one (pi: none)
    vec4 range_pad;         // x: largest range R of the members (0: a member has none)
};

// A node of the light hierarchy (gpu/tree.rs, GpuNode): the Run bound of every light below it
// and, where centre_flags.w is 1, the moments of their diffuse intensities about the centroid
// Y, per channel, from which a tile adds the node to its far field (far_field.glsl).
struct Node {
    Run run;
    vec4 centre_flags;      // xyz: Y; w: 1 if the far field may take the node
    vec4 att;               // xyz: the a, b, c every light below shares
    uvec4 links;            // x: first child; y: children (0: a leaf); z: first light; w: lights
    vec4 s1[3];             // per channel: sum w s (s = y - Y)
    vec4 m2[6];             // per channel, two each: sum w s s^T as xx yy zz xy | xz yz
    vec4 abs_w[3];          // per channel: sum w |s|, w |s|^2, w |s|^3, sum w (rounded up)
    vec4 m3[9];             // per channel, three each: sum w s s s as xxx yyy zzz xxy |
                            // xxz xyy yyz xzz | yzz xyz, sum w |s|^4 (rounded up), 0
    vec4 obb[4];            // the lights' oriented box: axes a_k (xyz) with half extents
                            // h_k (w), then the centre o (xyz)
    uvec4 walk;             // x: the node after this one and its subtree, depth first
                            // (WALK_END after the last root; pixel_cut.glsl); yzw: 0
};

// One tile (or one depth slice of a tile: a cluster) of the culling pass's output.
struct Tile {
    uvec4 list;             // x: first index in the light lists; y: count; z: TILE_* flags;
                            // w: lights tested
    vec4 box_min;           // xyz: view-space box of the lit surface points; w: nearest depth
    vec4 box_max;           // xyz: its other corner; w: farthest depth (the tile's, for slices)
    vec4 dropped_a;         // rgb: sum over dropped lights of the bound of att * spot * L_a
    vec4 dropped_d;         // rgb: the same for L_d (diffuse factor bounded by 1); w: the
                            // certified lower bound of its pixels' values (relative budget)
    vec4 dropped_s;         // rgb: the same for L_s (specular factor bounded by 1)
};

#endif
