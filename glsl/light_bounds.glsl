// light_bounds.glsl: what one light, or one run or node of lights, can add at most (and at
// least) anywhere in a box of surface points (a culling tile or cluster, or one pixel: the
// per-pixel cut, pixel_cut.glsl): the bound of cull.comp's header,
//   att(d_min) * spot_max * (k_a L_a + k_d lambert_max L_d + k_s spec_max L_s),
// its specular cones, range windows and spot cones, and the lower bound a relative budget
// spends. Needs Light, Run (cull_records.glsl) and lighting.glsl; declares Bounds.

#ifndef LIGHT_BOUNDS_GLSL
#define LIGHT_BOUNDS_GLSL

// Lab-only sabotage (Knobs::lab, tests/sabotage.rs): factors below 1 on the far field's
// remainders and on the specular bound, and above 1 on the specular factor's lower bound, make
// the certificate unsound on purpose, to show that `check` catches it. Every real frame leaves
// them undefined: 1.
#ifndef SABOTAGE_REMAINDER
#define SABOTAGE_REMAINDER 1.0
#endif
#ifndef SABOTAGE_SPECULAR
#define SABOTAGE_SPECULAR 1.0
#endif
#ifndef SABOTAGE_SPECULAR_FLOOR
#define SABOTAGE_SPECULAR_FLOOR 1.0
#endif

// The surface points a bound holds for: a box of points and normals, the brightest and
// dimmest materials, and the cones specular_max reads.
struct Bounds {
    vec3 bmin, bmax, nmin, nmax, ka, kd, ks;
    vec3 ka_min, kd_min;    // the dimmest material's (for lower bounds)
    float nd, dm;           // far field: largest |n . (p - c)| and |p - c| over the pixels
    float shininess;        // the smallest of the tile's materials
    float shininess_max;    // and the largest (the specular factor's lower bound)
    // Far field: a light whose second-order cost is below this stays at second order
    // (far_remainder): an eighth of the tile's limit over its candidates.
    float cubic_below;
    // Cones for the specular bound: the points' bounding sphere (centre c, radius rb), the
    // directions to the viewer (axis v0, half-angle thv) and the normals (n0, thn).
    vec3 c, v0, n0;
    float rb, thv, thn;
    // The tile's wedge (eq:wedge-distance): four unit plane normals through the eye, one per
    // column (wx, wy, wz hold their x, y and z), and wh the largest m . p over the tile's
    // pixels, so every point lies in m . p <= wh. All zero where there is no wedge (a pixel's
    // bounds, or a frame without pixel rays): then it adds nothing.
    vec4 wx, wy, wz, wh;
};

const float PI = 3.14159265;

// The cones of `t` for specular_max (once per tile).
void specular_cones(inout Bounds t) {
    t.c = 0.5 * (t.bmin + t.bmax);
    float mag = max(max(max(abs(t.bmin.x), abs(t.bmin.y)), abs(t.bmin.z)),
                    max(max(abs(t.bmax.x), abs(t.bmax.y)), abs(t.bmax.z)));
    t.rb = 0.5 * length(t.bmax - t.bmin) + 8.0 * 1.1920929e-7 * mag;
    float dc;
    t.v0 = dir_and_length(-t.c, dc);
    t.thv = dc > t.rb ? asin(min(t.rb / dc, 1.0)) : PI;
    // unit normals n in the box: n . n0 >= cN . n0 - |n - cN| >= cN . n0 - (half diagonal)
    vec3 cn = 0.5 * (t.nmin + t.nmax);
    float lc;
    t.n0 = dir_and_length(cn, lc);
    float cos_n = lc - 0.5 * length(t.nmax - t.nmin);
    t.thn = cos_n > 0.0 ? acos(min(cos_n, 1.0)) : PI;
}

// The specular cones at a light anywhere in the sphere (P, rp), for the factor max(0, r.v)^alpha
// (Phong) or max(0, n.h)^alpha (Blinn-Phong) over the tile: the angle at the cones' axes
// (Phong angle(r0, v0), Blinn-Phong angle(n0, h0)) and `dev`, how far the light's direction
// moves it (Phong thl, Blinn-Phong dh), to which the tile's normals and views add. The
// direction to the light lies within thl = asin((rb + rp) / |P - c|) of l0 = (P - c) / |P - c|.
// Phong: reflecting l about n moves r by at most thl when l moves by thl and by 2 thn when n
// moves by thn, so angle(r, v) is within thl + 2 thn + thv of angle(r0, v0). Blinn-Phong:
// h = (l + v) / |l + v| with |l + v| >= 2 cos(gmax / 2), gmax the largest angle between l and
// v, and |l + v - (l0 + v0)| <= thl + thv, so h lies within dh = asin((thl + thv) / (2 cos(gmax
// / 2))) of h0, and angle(n, h) within thn + dh of angle(n0, h0). False where no cone helps.
// (specular_cap and specular_floor add 2e-3 rad for the rounding of acos, asin and the lighting
// pass.)
bool specular_axis(vec3 P, float rp, Bounds t, out float axis, out float dev) {
    axis = 0.0;
    dev = PI;
    float dist;
    vec3 l0 = dir_and_length(P - t.c, dist);
    float rr = t.rb + rp;
    if (!(dist > rr) || t.thv >= PI || t.thn >= PI) return false;
    float thl = asin(min(rr / dist, 1.0));
#if SPECULAR_BLINN
    float gmax = acos(clamp(dot(l0, t.v0), -1.0, 1.0)) + thl + t.thv + 2e-3;
    if (gmax >= PI) return false;
    vec3 h0 = normalize_or_zero(l0 + t.v0);
    dev = asin(min((thl + t.thv) / (2.0 * cos(0.5 * gmax)), 1.0));
    axis = acos(clamp(dot(t.n0, h0), -1.0, 1.0));
#else
    vec3 r0 = reflect(-l0, t.n0);   // 2 (n0 . l0) n0 - l0
    dev = thl;
    axis = acos(clamp(dot(r0, t.v0), -1.0, 1.0));
#endif
    return true;
}

// An upper bound of the specular factor at every point of the tile, for a light anywhere in
// the sphere (P, rp): the cosine of the smallest angle the cones allow (specular_axis), plus
// 1e-4 for the rounding, to the tile's smallest shininess. 1 where no cone helps.
float specular_cap(vec3 P, float rp, Bounds t) {
    float axis, dev;
    if (!specular_axis(P, rp, t, axis, dev)) return 1.0;
#if SPECULAR_BLINN
    float angle = axis - t.thn - dev - 2e-3;
#else
    float angle = axis - dev - 2.0 * t.thn - t.thv - 2e-3;
#endif
    if (!(angle > 0.0)) return 1.0;
    if (angle >= 0.5 * PI) return 0.0;
    return pow_pos(min(cos(angle) + 1e-4, 1.0), t.shininess);
}

// A lower bound of the same factor at every point of the tile, for a light at P: the cosine of
// the largest angle the cones allow, less 1e-4 for the rounding, to the tile's largest
// shininess. 0 where the angle may reach 90 degrees. (Whether the light is in front of every
// surface, which the highlight needs, is the caller's.)
float specular_floor(vec3 P, Bounds t) {
    float axis, dev;
    if (!specular_axis(P, 0.0, t, axis, dev)) return 0.0;
#if SPECULAR_BLINN
    float angle = axis + t.thn + dev + 2e-3;
#else
    float angle = axis + dev + 2.0 * t.thn + t.thv + 2e-3;
#endif
    if (!(angle < 0.5 * PI)) return 0.0;   // eq:specular-floor
    return min(pow_pos(max(cos(angle) - 1e-4, 0.0), t.shininess_max) * (1.0 - 1e-4)
               * SABOTAGE_SPECULAR_FLOOR, 1.0);
}

// specular_cap, scaled by SABOTAGE_SPECULAR (1 in every real frame; a lab test shrinks it to
// show the checker catches an unsound specular bound: tests/sabotage.rs).
float specular_max(vec3 P, float rp, Bounds t) {
    return specular_cap(P, rp, t) * SABOTAGE_SPECULAR;
}

// An upper bound of the range window W(d') = clamp(1 - (d'/R)^4, 0, 1)^2 over d' >= d (W
// falls with d'): exactly 0 where d >= R (1 + 1e-5), since the lighting pass then computes
// d' / R >= 1 (d already has the slack of P - p taken off); else W at d (1 - 1e-4), with a
// relative and an absolute margin for the rounding of 1 - x^4 near x = 1. 1 without a range.
float window_max(float d, float range) {
    if (!(range > 0.0)) return 1.0;
    if (d >= range * (1.0 + 1e-5)) return 0.0;
    return min(range_window(d * (1.0 - 1e-4), range) * (1.0 + 1e-4) + 1e-6, 1.0);
}

// The range of light L's window (0: none), as the lighting pass reads it.
float light_range(Light L) {
#if !HAS_RANGE
    return 0.0;
#elif RANGE_FOLDED
    return float(ATT_RANGE);
#else
    return LIGHT_RANGE(L);
#endif
}

// A lower bound of the distance from any point of the box [lo, hi] to the tile's points from
// its wedge: the points lie in the four half-spaces m . p <= wh, so none is nearer than
// min over the box of m . x - wh to it (eq:wedge-distance). Beside a deep tile off the
// screen's centre the view-space box is far wider than the thin pyramid of pixel rays that
// holds the points, which is what this recovers. The margin covers the f32 rounding of both
// dot products and of the normals' length (a few ulps of the magnitudes; 1e-5 of them).
// 0 without a wedge. Written without a loop: the driver counts loop passes (cull_shared.glsl).
float wedge_gap(vec3 lo, vec3 hi, Bounds t) {
    vec4 near = min(t.wx * lo.x, t.wx * hi.x) + min(t.wy * lo.y, t.wy * hi.y)
              + min(t.wz * lo.z, t.wz * hi.z);
    vec3 q = max(max(abs(lo), abs(hi)), max(abs(t.bmin), abs(t.bmax)));
    vec4 mag = abs(t.wx) * q.x + abs(t.wy) * q.y + abs(t.wz) * q.z + abs(t.wh);
    vec4 gap = (near - t.wh) * (1.0 - 1e-5) - 1e-5 * mag;
    float g = max(max(gap.x, gap.y), max(gap.z, gap.w));
    return g > 0.0 ? g : 0.0;   // NaN (an overflowed product) adds nothing, on any driver
}

// The distance terms of a light anywhere in the box [lo, hi] (a point: lo = hi) over the
// tile, with attenuation coefficients at most those of every such light (abc = a, b, c) and
// a range at least theirs (0: some has none):
// att(d_min), the diffuse factor's bound lambert_max, and whether the light lies behind every
// surface of the tile (max over the boxes of n . (P - p) < 0, by interval products, for unit
// normals l . n = n . (P - p) / |P - p| <= that / d_min). `slack` covers the rounding of
// P - p in the lighting pass.
void box_terms(vec3 lo, vec3 hi, float slack, vec3 abc, float range, Bounds t, out float att,
               out float lambert, out bool behind) {
    vec3 gap = max(max(t.bmin - hi, lo - t.bmax), vec3(0.0));
    float d;
    dir_and_length(gap, d);
    // the points lie in the box and in the wedge: no nearer than either says
    d = max(max(d, wedge_gap(lo, hi, t)) - slack, 0.0);  // eq:wedge-distance
    att = 1.0 / max((abc.x * d + abc.y) * d + abc.z, ATTENUATION_FLOOR);
    att *= (1.0 + 1e-5) * window_max(d, range);
    vec3 plo = lo - t.bmax, phi = hi - t.bmin;   // P - p over both boxes
    vec3 m = max(max(t.nmin * plo, t.nmin * phi), max(t.nmax * plo, t.nmax * phi));
    float upper = m.x + m.y + m.z;
    vec3 nmag = max(abs(t.nmin), abs(t.nmax));
    vec3 tmag = max(abs(plo), abs(phi));
    float margin = 1e-4 * dot(nmag, tmag);
    behind = upper < -margin;
    lambert = d > 0.0 ? clamp((max(upper, 0.0) + margin) / d, 0.0, 1.0) : 1.0;
}

// The rounding slack of P - p for lights in [lo, hi] against the tile's box.
float box_slack(vec3 lo, vec3 hi, Bounds t) {
    vec3 mag = max(max(abs(lo), abs(hi)), max(abs(t.bmin), abs(t.bmax)));
    return 8.0 * 1.1920929e-7 * max(max(mag.x, mag.y), mag.z);
}

// The cosine of the smallest angle between a spot axis (within `spread` of `axis`) and the
// direction from a light within the sphere around `apex` to a tile point, the two spheres'
// radii summing to rr: 1 where the spheres overlap. 1e-3 rad covers acos/asin rounding.
float cone_cos_max(vec3 apex, float rr, vec3 axis, float spread, Bounds t) {
    float dist;
    vec3 w = dir_and_length(t.c - apex, dist);
    if (!(dist > rr)) return 1.0;
    float angle = acos(clamp(dot(axis, w), -1.0, 1.0));
    return cos(max(angle - asin(clamp(rr / dist, 0.0, 1.0)) - spread - 1e-3, 0.0));
}

// The bound of light L over the tile (per channel: ambient, diffuse, specular parts) and
// whether it must be kept whatever it contributes (directional). Margins cover f32 rounding
// of the lighting pass, so an "exactly 0" is never wrong.
bool light_bound(Light L, Bounds t, out vec3 A, out vec3 D, out vec3 S) {
    uint type = uint(L.position_type.w);
    A = vec3(0.0);
    D = vec3(0.0);
    S = vec3(0.0);
    if (type == LIGHT_DIRECTIONAL) {
        return true;
    }
    vec3 P = L.position_type.xyz;
    float slack = box_slack(P, P, t);
    float att, lambert;
    bool behind;
    box_terms(P, P, slack, vec3(L.diffuse_a.w, L.specular_b.w, LIGHT_C(L)), light_range(L), t,
              att, lambert, behind);
    float spot = 1.0;
    if (type == LIGHT_SPOT) {
        float rr = 0.5 * length(t.bmax - t.bmin) + slack;
        float cos_max = cone_cos_max(P, rr, LIGHT_SPOT_AXIS(L), 0.0, t);
        spot = cos_max >= LIGHT_COS(L) - 1e-4 ? pow_pos(min(cos_max + 1e-4, 1.0),
                                                        LIGHT_EXPONENT(L)) : 0.0;
    }
    float s = att * spot;
    if (!(s > 0.0)) {
        return false;
    }
    s = min(s, F32_MAX);
    A = s * LIGHT_LA(L);
    if (!behind) {
        D = (s * lambert) * L.diffuse_a.rgb;
        S = (s * specular_max(P, 0.0, t)) * L.specular_b.rgb;
    }
    return false;
}

// A lower bound of light L's specular part over the tile, per channel as light_bound's S
// (att * factor * L_s): for a point light without a range in front of every surface of the
// tile (n . (P - p) > 0 over both boxes, so that every pixel has its highlight term), its
// falloff at the tile's farthest point times specular_floor; 0 for any other light. With
// light_bound's S it makes the interval whose midpoint a left-out light is shaded at
// (cull_lists.glsl, verdict_order).
vec3 specular_lower(Light L, Bounds t) {
    vec3 abc = vec3(L.diffuse_a.w, L.specular_b.w, LIGHT_C(L));
    if (uint(L.position_type.w) != LIGHT_POINT || light_range(L) > 0.0 || !(abc.x >= 0.0)
        || !(abc.y >= 0.0)) {
        return vec3(0.0);
    }
    vec3 P = L.position_type.xyz;
    float slack = box_slack(P, P, t);
    vec3 plo = P - t.bmax, phi = P - t.bmin;   // P - p over the tile's box
    vec3 m = min(min(t.nmin * plo, t.nmin * phi), min(t.nmax * plo, t.nmax * phi));
    vec3 nmag = max(abs(t.nmin), abs(t.nmax));
    vec3 tmag = max(abs(plo), abs(phi));
    if (!(m.x + m.y + m.z > 1e-4 * dot(nmag, tmag) + 2.0 * slack)) return vec3(0.0);
    float d = length(tmag) + slack;   // the farthest pixel
    float att = (1.0 - 1e-5) / max((abc.x * d + abc.y) * d + abc.z, ATTENUATION_FLOOR);
    return (att * specular_floor(P, t)) * L.specular_b.rgb;
}

// The bound of a whole run R over the tile (exactly 0 where every member is a spot whose cone
// misses the tile): light_bound with the light anywhere in R's box,
// R's smallest attenuation coefficients and spot factor 1 (>= any spot's). `one`: the scalar
// bound of its brightest member (largest intensities), which is >= each member's own bound, so
// `one < cutoff` drops exactly the lights the cutoff would drop one by one. A, D, S: the parts
// of the sum over its members (from the summed intensities), which add to the dropped bounds.
// False where R cannot be bounded (a member without position, or an overflow).
bool finite_f32(float x);

bool run_bound(Run R, Bounds t, out float one, out vec3 A, out vec3 D, out vec3 S) {
    A = vec3(0.0);
    D = vec3(0.0);
    S = vec3(0.0);
    one = 0.0;
    if (R.box_min.w != 0.0) return false;
    vec3 rmin = R.box_min.xyz, rmax = R.box_max_la.xyz;
    float slack = box_slack(rmin, rmax, t);
    vec3 centre = 0.5 * (rmin + rmax);
    float radius = 0.5 * length(rmax - rmin) + slack;
    // Every member a spot whose cone misses the tile: the run adds exactly 0. Each member's
    // axis lies within the spread of the run's axis, so each member's cone misses where the
    // run's widest one does at the smallest angle that allows (light_bound's test).
    if (R.spot_axis_spread.w < PI) {
        float rr = 0.5 * length(t.bmax - t.bmin) + radius + slack;
        float cos_max = cone_cos_max(centre, rr, R.spot_axis_spread.xyz, R.spot_axis_spread.w, t);
        if (cos_max < R.sum_d_cos.w - 1e-4) return true;   // one = 0, A = D = S = 0
    }
    float att, lambert;
    bool behind;
    box_terms(rmin, rmax, slack, R.att_ld.xyz, R.range_pad.x, t, att, lambert, behind);
    float spec = specular_max(centre, radius, t);
    float dl = behind ? 0.0 : att * lambert, sl = behind ? 0.0 : att * spec;
    vec3 ka = t.ka, kd = t.kd, ks = t.ks;
    float kam = max(max(ka.x, ka.y), ka.z), kdm = max(max(kd.x, kd.y), kd.z);
    float ksm = max(max(ks.x, ks.y), ks.z);
    one = kam * att * R.box_max_la.w + kdm * dl * R.att_ld.w + ksm * sl * R.sum_a_ls.w;
    A = min(att * R.sum_a_ls.rgb, vec3(F32_MAX));
    D = min(dl * R.sum_d_cos.rgb, vec3(F32_MAX));
    S = min(sl * R.sum_s.rgb, vec3(F32_MAX));
    float total = max(max(A.x, A.y), A.z) + max(max(D.x, D.y), D.z) + max(max(S.x, S.y), S.z);
    return finite_f32(one) && finite_f32(total * (kam + kdm + ksm));
}

bool finite_f32(float x) {
    return (floatBitsToUint(x) & 0x7f800000u) != 0x7f800000u;  // bits: NaN-safe on lavapipe
}

// The distance from P to the farthest point of the tile's box.
float farthest(vec3 P, Bounds t) {
    float d;
    dir_and_length(max(abs(P - t.bmin), abs(P - t.bmax)), d);
    return d;
}

float scalar_bound(vec3 A, vec3 D, vec3 S, Bounds t) {
    vec3 b = t.ka * A + t.kd * D + t.ks * S;
    return max(max(b.x, b.y), b.z);
}

// A lower bound of light L's exact contribution at every lit point of the tile (per channel,
// the tile's dimmest material): where light_bound takes the nearest point of the box, this
// takes the farthest, d_max (att, and a range window, fall with d), and the smallest n . l
// over the boxes of points and normals (interval products: n . (P - p) >= lo > 0 gives
// l . n >= lo / d_max). A spot light counts 0 (its cone may miss), a directional one
// k_a L_a + k_d min(n . l) L_d, an ambient one nothing (frame.ambient is added once). Margins
// cover f32 rounding downwards. The relative budget spends R times the sum of these.
vec3 light_lower(Light L, Bounds t) {
    uint type = uint(L.position_type.w);
    if (type == LIGHT_AMBIENT || type == LIGHT_SPOT) return vec3(0.0);
    vec3 la = LIGHT_LA(L), ld = L.diffuse_a.rgb;
    if (type == LIGHT_DIRECTIONAL) {
        vec3 l = -LIGHT_DIRECTION(L);
        vec3 m = min(t.nmin * l, t.nmax * l);
        float nl = m.x + m.y + m.z - 1e-5;
        return (t.ka_min * la + t.kd_min * ld * max(nl, 0.0)) * (1.0 - 1e-4);
    }
    vec3 P = L.position_type.xyz;
    float slack = box_slack(P, P, t);
    float d_max = farthest(P, t) * (1.0 + 1e-5) + slack;
    float q = (L.diffuse_a.w * d_max + L.specular_b.w) * d_max + LIGHT_C(L);
    float att = 1.0 / max(q, ATTENUATION_FLOOR);
    float range = light_range(L);
    if (range > 0.0) {
        att *= max(range_window(d_max * (1.0 + 1e-4), range) * (1.0 - 1e-4) - 1e-6, 0.0);
    }
    vec3 plo = P - t.bmax, phi = P - t.bmin;   // P - p over the box
    vec3 m = min(min(t.nmin * plo, t.nmin * phi), min(t.nmax * plo, t.nmax * phi));
    vec3 nmag = max(abs(t.nmin), abs(t.nmax));
    vec3 tmag = max(abs(plo), abs(phi));
    float lo = m.x + m.y + m.z - 1e-4 * dot(nmag, tmag);
    float lambert = lo > 0.0 && d_max > 0.0 ? min(lo / d_max, 1.0) : 0.0;
    vec3 r = att * (t.ka_min * la + t.kd_min * ld * lambert) * (1.0 - 1e-4);
    return finite_f32(r.x + r.y + r.z) ? r : vec3(0.0);
}

// n . (y - q) over node N's oriented box (gpu/tree.rs, oriented_box) and the box of
// normals, as [lo, hi] (interval products: n . (o - q) + sum_k t_k n . a_k, |t_k| <= h_k);
// `mag`, the size of what was summed (for the rounding margins).
void obb_dot(Node N, vec3 q, Bounds t, out float lo, out float hi, out float mag) {
    vec3 d = N.obb[3].xyz - q;
    vec3 m0 = min(t.nmin * d, t.nmax * d), m1 = max(t.nmin * d, t.nmax * d);
    lo = m0.x + m0.y + m0.z;
    hi = m1.x + m1.y + m1.z;
    mag = length(d);
    for (uint k = 0u; k < 3u; ++k) {
        vec3 a = N.obb[k].xyz;
        vec3 p0 = min(t.nmin * a, t.nmax * a), p1 = max(t.nmin * a, t.nmax * a);
        float r = max(abs(p0.x + p0.y + p0.z), abs(p1.x + p1.y + p1.z)) * N.obb[k].w;
        lo -= r;
        hi += r;
        mag += N.obb[k].w;
    }
}

// n . (y - q) over both of node N's boxes (its run's, along the view's axes, and the oriented
// one, obb_dot's) and the box of normals, as [lo, hi]: the tighter end of each. A slab of
// lights over a floor seen at an angle has a view-space box that reaches through the floor,
// and without the second box the far field could take almost no leaf of the bench's plane
// (docs/many-lights.md). `mag`, the size of what was summed (for the rounding margins).
void node_dot(Node N, vec3 q, Bounds t, out float lo, out float hi, out float mag) {
    vec3 vlo = N.run.box_min.xyz - q, vhi = N.run.box_max_la.xyz - q;
    vec3 m0 = min(min(t.nmin * vlo, t.nmin * vhi), min(t.nmax * vlo, t.nmax * vhi));
    vec3 m1 = max(max(t.nmin * vlo, t.nmin * vhi), max(t.nmax * vlo, t.nmax * vhi));
    lo = m0.x + m0.y + m0.z;
    hi = m1.x + m1.y + m1.z;
    mag = length(max(abs(vlo), abs(vhi)));
    float olo, ohi, omag;
    obb_dot(N, q, t, olo, ohi, omag);
    lo = max(lo, olo);
    hi = min(hi, ohi);
    mag = max(mag, omag);
}

// |n . s| over the box of normals and the offsets s = y - Y of node N's lights about its
// centre Y: the smaller of the bounds over its two boxes, rounded up, plus `slack`.
float node_abs_ns(Node N, Bounds t, float slack) {
    vec3 Y = N.centre_flags.xyz;
    vec3 slo = N.run.box_min.xyz - Y, shi = N.run.box_max_la.xyz - Y;
    vec3 s0 = min(min(t.nmin * slo, t.nmin * shi), min(t.nmax * slo, t.nmax * shi));
    vec3 s1 = max(max(t.nmin * slo, t.nmin * shi), max(t.nmax * slo, t.nmax * shi));
    float ns = max(abs(s0.x + s0.y + s0.z), abs(s1.x + s1.y + s1.z)) * (1.0 + 1e-5)
             + 1e-5 * length(max(abs(slo), abs(shi))) + slack;
    float olo, ohi, omag;
    obb_dot(N, Y, t, olo, ohi, omag);
    return min(ns, max(abs(olo), abs(ohi)) * (1.0 + 1e-5) + 1e-5 * omag + slack);
}

#endif
