//! Robust vector arithmetic shared by the scene, the host geometry and the CPU shading model:
//! lengths and normalizations that neither overflow nor underflow, and the face normal. A
//! leaf: it imports nothing from the crate.

use glam::DVec3;

/// Unnormalized face normal `(p1 - p0) x (p2 - p0)`; its length is twice the face area.
/// Counter-clockwise faces (seen from outside) give an outward normal.
pub fn face_normal(p0: DVec3, p1: DVec3, p2: DVec3) -> DVec3 {
    (p1 - p0).cross(p2 - p0)
}

/// `(v / |v|, |v|)` computed by dividing by the largest component first, so `|v|` neither
/// overflows nor underflows; `(0, 0)` for the zero vector (and for NaN), as in GLSL.
pub fn dir_and_length(v: DVec3) -> (DVec3, f64) {
    let m = v.abs().max_element();
    // max_element skips NaN: a vector with a NaN counts as no direction, as in GLSL.
    if !v.is_finite() || m == 0.0 {
        return (DVec3::ZERO, 0.0);
    }
    let u = v / m;
    let len = u.length();
    (u / len, m * len)
}

/// `v / |v|`, or zero for the zero vector (never NaN), as in GLSL.
pub fn normalize_or_zero(v: DVec3) -> DVec3 {
    dir_and_length(v).0
}

/// `v / |v|` without overflow or underflow in `|v|`: divides by the largest component first, so
/// `[1e-320, 0, 0]` and `[1e300, 1e300, 0]` normalize as well as `[1, 0, 0]`. `None` for a zero
/// or non-finite vector.
pub fn unit_or_none(v: DVec3) -> Option<DVec3> {
    let (u, len) = dir_and_length(v);
    (len > 0.0).then_some(u)
}
