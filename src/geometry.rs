//! Geometry on the host, in f64: face normals, vertex normals and the camera matrices.

use glam::{DMat3, DMat4, DVec3, DVec4};

use crate::math::{face_normal, unit_or_none};
use crate::scene::{Camera, Mesh, NormalWeighting};

/// Faces below this quality (twice the area over the longest edge squared) do not vote in
/// vertex normals: see [`vertex_normals`].
pub const SLIVER_QUALITY: f64 = 1e-5;

/// Unit vertex normals: the average of the incident faces' normals, weighted per `weighting`.
///
/// - `Unweighted`: each incident face counts once (its unit normal).
/// - `Area`: each face's unit normal times its area (the raw cross product does exactly that).
/// - `Angle`: each face's unit normal times the interior angle it makes at the vertex.
///
/// Faces whose normal is numerically undefined do not vote: those with
/// `|e1 x e2| < SLIVER_QUALITY * l_max^2` (twice the area against the longest edge squared,
/// which is the smallest height over the longest edge). Moving one vertex of such a face by a
/// relative `2^-24` (f32 rounding of the positions the GPU draws) turns its normal by more than
/// about 0.35 degrees, so its direction says nothing; yet angle weighting would give a
/// near-straight sliver a weight of almost pi at the vertex on its long side and tilt a flat
/// fan's normal by 26 degrees. A vertex whose weighted sum vanishes (no usable faces, or faces
/// cancelling) falls back to the normal of its first face with a non-zero cross product, and
/// to +Z if it has none, so no NaN ever reaches the GPU.
pub fn vertex_normals(mesh: &Mesh, weighting: NormalWeighting) -> Vec<DVec3> {
    let mut sum = vec![DVec3::ZERO; mesh.positions.len()];
    let mut fallback = vec![DVec3::ZERO; mesh.positions.len()];
    for t in &mesh.triangles {
        let p = t.map(|i| mesh.positions[i as usize]);
        let n = face_normal(p[0], p[1], p[2]);
        let len = n.length();
        if !(len > 0.0 && len.is_finite()) {
            continue;
        }
        let unit = n / len;
        let l_max = (0..3)
            .map(|k| (p[(k + 1) % 3] - p[k]).length_squared())
            .fold(0.0f64, f64::max);
        let sliver = len < SLIVER_QUALITY * l_max;
        for k in 0..3 {
            let v = t[k] as usize;
            if fallback[v] == DVec3::ZERO {
                fallback[v] = unit;
            }
            if sliver {
                continue;
            }
            let w = match weighting {
                NormalWeighting::Unweighted => 1.0,
                NormalWeighting::Area => 0.5 * len,
                NormalWeighting::Angle => {
                    let a = p[(k + 1) % 3] - p[k];
                    let b = p[(k + 2) % 3] - p[k];
                    // atan2(|a x b|, a . b) is accurate for tiny and near-straight angles alike.
                    a.cross(b).length().atan2(a.dot(b))
                }
            };
            sum[v] += w * unit;
        }
    }
    sum.iter()
        .zip(&fallback)
        .map(|(s, f)| {
            let len = s.length();
            if len > 1e-12 && len.is_finite() {
                *s / len
            } else if *f != DVec3::ZERO {
                *f
            } else {
                DVec3::Z
            }
        })
        .collect()
}

/// The normal matrix of a linear map `m`: the inverse transpose `(M^-1)^T` (seed: "Transforming
/// Normals"), up to a positive scale.
///
/// `(M^-1)^T = cof(M) / det(M)`. Since normals are renormalized after the transform, we use
/// `sign(det) * cof(M)` scaled to unit max-norm: the same directions, with no division by a
/// possibly tiny determinant. The sign matters: for a mirroring `M` (det < 0) it keeps outward
/// normals outward.
pub fn normal_matrix(m: DMat3) -> DMat3 {
    let (c0, c1, c2) = (m.x_axis, m.y_axis, m.z_axis);
    // The columns of cof(M) (= det * M^-T) are pairwise cross products of M's columns.
    let cof = DMat3::from_cols(c1.cross(c2), c2.cross(c0), c0.cross(c1));
    let sign = if m.determinant() < 0.0 { -1.0 } else { 1.0 };
    let scale = cof
        .to_cols_array()
        .iter()
        .fold(0.0f64, |a, x| a.max(x.abs()));
    if scale > 0.0 {
        cof * (sign / scale)
    } else {
        cof
    }
}

/// World-to-view matrix: right-handed, camera at the origin looking down -Z, +Y up.
pub fn view_matrix(c: &Camera) -> DMat4 {
    // Camera basis: forward f, right s = f x up, true up u = s x f; the rows of the rotation
    // are s, u, -f, and the translation moves the eye to the origin.
    // Validation guarantees both exist; the fallbacks only keep a hand-built camera finite.
    let f = unit_or_none(c.target - c.position).unwrap_or(DVec3::NEG_Z);
    let s = unit_or_none(f.cross(c.up)).unwrap_or(DVec3::X);
    let u = s.cross(f);
    DMat4::from_cols(
        DVec4::new(s.x, u.x, -f.x, 0.0),
        DVec4::new(s.y, u.y, -f.y, 0.0),
        DVec4::new(s.z, u.z, -f.z, 0.0),
        DVec4::new(
            -c.position.dot(s),
            -c.position.dot(u),
            c.position.dot(f),
            1.0,
        ),
    )
}

/// Beyond this ratio `far / near` the far plane is dropped (infinite far): f32 depth cannot
/// tell the finite mapping from the infinite one there anyway.
pub const INFINITE_FAR_RATIO: f64 = (1u64 << 24) as f64;

/// View-to-clip matrix for Vulkan, **reversed-Z**: depth 1 at the near plane falling to 0 at
/// the far plane (or towards infinity), with Y flipped so that +Y (up) lands at the top row of
/// the image (Vulkan's framebuffer Y points down).
///
/// Reversed-Z with a float depth buffer spends f32's exponent range where perspective
/// compresses depth, so `near = 1e-6, far = 1e6` resolves a floor under objects that a
/// conventional [0, 1] mapping z-fights on. Depth is `near (far + z) / ((far - near) (-z))`,
/// or `near / -z` when `far / near >= INFINITE_FAR_RATIO` (then nothing is clipped by `far`).
pub fn projection_matrix(c: &Camera, width: u32, height: u32) -> DMat4 {
    let aspect = width as f64 / height as f64;
    let f = 1.0 / (0.5 * c.fov_deg.to_radians()).tan();
    let (zz, zw) = if c.far / c.near >= INFINITE_FAR_RATIO {
        (0.0, c.near)
    } else {
        let k = c.near / (c.far - c.near);
        (k, k * c.far)
    };
    DMat4::from_cols(
        DVec4::new(f / aspect, 0.0, 0.0, 0.0),
        DVec4::new(0.0, -f, 0.0, 0.0),
        DVec4::new(0.0, 0.0, zz, -1.0),
        DVec4::new(0.0, 0.0, zw, 0.0),
    )
}

/// The view ray through each pixel centre, for positions rebuilt from view depth
/// (`positions = "depth"`, gbuffer.glsl): `(ax, bx, ay, by)` such that the view-space point at
/// depth `d = -z` seen through the centre `(X, Y)` (pixels, `X = x + 1/2`) is
/// `d (ax X + bx, ay Y + by, -1)`. Read off the inverse projection in f64 (x/-z and y/-z are
/// affine in NDC for any perspective projection without shear in depth).
pub fn pixel_rays(projection: &DMat4, width: u32, height: u32) -> [f64; 4] {
    let inv = projection.inverse();
    let ray = |x: f64, y: f64| {
        let q = inv * DVec4::new(x, y, 0.5, 1.0);
        (q.x / -q.z, q.y / -q.z)
    };
    let (r0, rx, ry) = (ray(0.0, 0.0), ray(1.0, 0.0), ray(0.0, 1.0));
    let (alpha_x, alpha_y) = (rx.0 - r0.0, ry.1 - r0.1);
    [
        2.0 * alpha_x / width as f64,
        r0.0 - alpha_x,
        2.0 * alpha_y / height as f64,
        r0.1 - alpha_y,
    ]
}

#[cfg(test)]
#[cfg(feature = "lab")] // the tests build their scenes with the lab's helpers
mod tests {
    use super::*;

    #[test]
    fn pixel_rays_hit_the_points_that_project_to_the_pixel_centres() {
        let c = crate::scene::builtin_scene().camera;
        let p = projection_matrix(&c, 96, 54);
        let r = pixel_rays(&p, 96, 54);
        for (x, y, d) in [(0.5, 0.5, 1.0), (47.5, 20.5, 7.0), (95.5, 53.5, 300.0)] {
            let v = DVec3::new(d * (r[0] * x + r[1]), d * (r[2] * y + r[3]), -d);
            let c = p * v.extend(1.0);
            let px = ((c.x / c.w + 1.0) * 48.0, (c.y / c.w + 1.0) * 27.0);
            assert!((px.0 - x).abs() < 1e-9 && (px.1 - y).abs() < 1e-9, "{px:?}");
        }
    }

    #[test]
    fn a_sliver_does_not_tilt_a_flat_fans_normal() {
        let mesh = crate::tools::stress::sliver_fan_mesh();
        for w in [
            NormalWeighting::Angle,
            NormalWeighting::Unweighted,
            NormalWeighting::Area,
        ] {
            let n = vertex_normals(&mesh, w)[0];
            assert!((n - DVec3::Z).length() < 1e-12, "{w:?}: {n}");
        }
        // The sliver's own corners have only the sliver: they keep its normal, not +Z or NaN.
        let n = vertex_normals(&mesh, NormalWeighting::Angle)[8];
        assert!((n.length() - 1.0).abs() < 1e-12 && n.z.abs() < 1e-6, "{n}");
    }

    #[test]
    fn reversed_z_maps_near_to_1_and_far_to_0() {
        let cam = |near: f64, far: f64| Camera {
            position: DVec3::ZERO,
            target: DVec3::NEG_Z,
            up: DVec3::Y,
            fov_deg: 60.0,
            near,
            far,
        };
        let depth = |p: &DMat4, z: f64| {
            let c = *p * DVec4::new(0.0, 0.0, z, 1.0);
            c.z / c.w
        };
        let p = projection_matrix(&cam(0.5, 50.0), 4, 3);
        assert!((depth(&p, -0.5) - 1.0).abs() < 1e-15);
        assert!(depth(&p, -50.0).abs() < 1e-15);
        assert!(depth(&p, -5.0) > depth(&p, -6.0), "nearer is larger");
        // A huge far is infinite: depth = near / distance, never 0, all entries finite.
        let p = projection_matrix(&cam(1e-6, 1e300), 4, 3);
        assert!(p.to_cols_array().iter().all(|x| x.is_finite()));
        assert!((depth(&p, -1e6) - 1e-12).abs() < 1e-27);
    }

    #[test]
    fn unit_vectors_of_extreme_magnitudes() {
        for v in [
            DVec3::new(1e-320, 0.0, 0.0),
            DVec3::new(3e-310, -4e-310, 0.0),
            DVec3::new(1e300, 1e300, 0.0),
            DVec3::new(0.0, 0.0, -7.0),
        ] {
            let u = unit_or_none(v).unwrap();
            assert!((u.length() - 1.0).abs() < 1e-15, "{v} -> {u}");
            assert!(u.dot(v.signum()) > 0.0);
        }
        assert!(unit_or_none(DVec3::ZERO).is_none());
        assert!(unit_or_none(DVec3::new(f64::INFINITY, 0.0, 0.0)).is_none());
        assert!(unit_or_none(DVec3::new(f64::NAN, 1.0, 0.0)).is_none());
    }
    use crate::scene::primitives::cube;

    #[test]
    fn normal_matrix_is_inverse_transpose_direction() {
        let m = DMat3::from_cols(
            DVec3::new(2.0, 0.3, 0.0),
            DVec3::new(0.1, -0.5, 0.2),
            DVec3::new(0.0, 0.4, 3.0),
        );
        let exact = m.inverse().transpose();
        let ours = normal_matrix(m);
        for n in [DVec3::X, DVec3::new(0.3, -0.7, 0.2), DVec3::Z] {
            let a = (exact * n).normalize();
            let b = (ours * n).normalize();
            assert!((a - b).length() < 1e-14, "{a} vs {b}");
        }
        // Orthogonality to transformed tangents (the defining property).
        let n = DVec3::new(0.0, 0.0, 1.0);
        for t in [DVec3::X, DVec3::Y] {
            assert!((ours * n).dot(m * t).abs() < 1e-14);
        }
    }

    #[test]
    fn normal_matrix_near_singular_stays_finite() {
        let m = DMat3::from_diagonal(DVec3::new(1e-200, 1.0, 1.0));
        let n = normal_matrix(m) * DVec3::X;
        assert!(n.is_finite() && n.x > 0.0);
    }

    #[test]
    fn weightings_differ_where_they_should() {
        let m = cube();
        // Corner 1 is (+1, -1, -1): the +x face's diagonal runs through it, so two +x triangles
        // touch it but only one of the -y and of the -z face. Angle weighting sees 90 degrees
        // of each face: symmetric. Unweighted counts +x twice. All triangles have equal area,
        // so area weighting equals unweighted here.
        let angle = vertex_normals(&m, NormalWeighting::Angle)[1];
        let unw = vertex_normals(&m, NormalWeighting::Unweighted)[1];
        let area = vertex_normals(&m, NormalWeighting::Area)[1];
        assert!((angle - DVec3::new(1.0, -1.0, -1.0).normalize()).length() < 1e-12);
        assert!((unw - DVec3::new(2.0, -1.0, -1.0).normalize()).length() < 1e-12);
        assert!((area - unw).length() < 1e-12);
        // Two faces of different area meeting at vertex 0: area weighting leans to the big one.
        let wedge = Mesh {
            positions: vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(0.0, 0.0, -3.0)],
            triangles: vec![[0, 1, 2], [0, 2, 3]], // normals +z (area 0.5) and -x (area 1.5)
        };
        let unw = vertex_normals(&wedge, NormalWeighting::Unweighted)[0];
        let area = vertex_normals(&wedge, NormalWeighting::Area)[0];
        assert!((unw - DVec3::new(-1.0, 0.0, 1.0).normalize()).length() < 1e-12);
        assert!((area - DVec3::new(-3.0, 0.0, 1.0).normalize()).length() < 1e-12);
    }
}
