// vectors.glsl: lengths and unit vectors without overflow or underflow in the type of
// real.glsl (length() squares first: in f32 it overflows above ~1.8e19 and underflows below
// ~1e-19), and normalize that gives zero, not NaN, for the zero vector.

#ifndef VECTORS_GLSL
#define VECTORS_GLSL

// The power of two (exact) that keeps dot(v, v) a normal number: 1 where the largest component
// of v is within [SCALE_BELOW, SCALE_ABOVE]. `undo` is its inverse, exactly.
real length_scale(rvec3 v, out real undo) {
    real m = max(max(abs(v.x), abs(v.y)), abs(v.z));
    bool above = m > SCALE_ABOVE, below = m < SCALE_BELOW;
    undo = above ? UNDO_DOWN : (below ? UNDO_UP : real(1));
    return above ? SCALE_DOWN : (below ? SCALE_UP : real(1));
}

// v / |v| and |v| without overflow or underflow; (0, 0) for the zero vector: v scaled by
// length_scale, then one inverse square root gives both. Selects, no branch: on lavapipe a
// branch to a rescaling path cost more than the arithmetic (1024 point lights: 1,119-1,139 ms
// with the branch, 941-956 without), and undoing the scale by its exact inverse rather than a
// division (the same bits: both round the same real number) saved about 5% (869-877 ms
// against 910-934; docs/plans.md).
rvec3 dir_and_length(rvec3 v, out real len) {
    real undo;
    rvec3 u = v * length_scale(v, undo);
    real dd = dot(u, u);
    real inv = inversesqrt(max(dd, TINY));                      // v = 0: u * inv = 0
    len = min(dd * inv * undo, REAL_MAX);
    return u * inv;
}

// v scaled as dir_and_length scales it: dot(u, u) neither overflows nor underflows, and u has
// v's direction exactly.
rvec3 scaled_for_dot(rvec3 v) {
    real undo;
    return v * length_scale(v, undo);
}

rvec3 normalize_or_zero(rvec3 v) {
    real len;
    return dir_and_length(v, len);
}

#endif
