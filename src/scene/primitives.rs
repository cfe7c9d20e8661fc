//! Built-in meshes. All faces are counter-clockwise seen from outside (right-hand rule, seed:
//! "Normal Vectors"), and vertices are shared so that vertex-normal averaging has something to
//! average.

use std::f64::consts::TAU;

use glam::DVec3;

use super::Mesh;

/// The primitives a scene can name with `primitive = "..."`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Primitive {
    /// The square [-1, 1]^2 in the XZ plane, facing +Y; `segments` cells per side.
    Plane,
    /// The cube [-1, 1]^3 with 8 shared corners.
    Cube,
    /// Unit UV sphere; `segments = [around, pole_to_pole]`.
    Sphere,
    /// Torus around +Y, major radius 1, `minor_radius`; `segments = [around, tube]`.
    Torus,
}

impl Primitive {
    /// Default `segments` when the scene gives none.
    pub fn default_segments(self) -> [u32; 2] {
        match self {
            Primitive::Plane => [1, 1],
            Primitive::Cube => [1, 1],
            Primitive::Sphere => [32, 16],
            Primitive::Torus => [32, 16],
        }
    }

    pub fn mesh(self, segments: [u32; 2], minor_radius: f64) -> Mesh {
        match self {
            Primitive::Plane => plane(segments[0].max(1)),
            Primitive::Cube => cube(),
            Primitive::Sphere => sphere(segments[0].max(3), segments[1].max(2)),
            Primitive::Torus => torus(segments[0].max(3), segments[1].max(3), minor_radius),
        }
    }
}

pub fn plane(n: u32) -> Mesh {
    let mut m = Mesh::default();
    for j in 0..=n {
        for i in 0..=n {
            let x = -1.0 + 2.0 * i as f64 / n as f64;
            let z = 1.0 - 2.0 * j as f64 / n as f64;
            m.positions.push(DVec3::new(x, 0.0, z));
        }
    }
    let idx = |i: u32, j: u32| j * (n + 1) + i;
    for j in 0..n {
        for i in 0..n {
            // (x, z+) -> (x+, z+) -> (x+, z-) is counter-clockwise seen from +Y.
            let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
            m.triangles.push([a, b, c]);
            m.triangles.push([a, c, d]);
        }
    }
    m
}

pub fn cube() -> Mesh {
    let mut m = Mesh::default();
    for k in 0..8u32 {
        let s = |bit: u32| if k & bit != 0 { 1.0 } else { -1.0 };
        m.positions.push(DVec3::new(s(1), s(2), s(4)));
    }
    // Each face as a counter-clockwise quad seen from outside (corner index bits: x=1, y=2, z=4).
    let faces = [
        [1, 3, 7, 5], // +x
        [0, 4, 6, 2], // -x
        [2, 6, 7, 3], // +y
        [0, 1, 5, 4], // -y
        [4, 5, 7, 6], // +z
        [0, 2, 3, 1], // -z
    ];
    for [a, b, c, d] in faces {
        m.triangles.push([a, b, c]);
        m.triangles.push([a, c, d]);
    }
    m
}

pub fn sphere(around: u32, rings: u32) -> Mesh {
    let mut m = Mesh::default();
    m.positions.push(DVec3::Y); // north pole
    for j in 1..rings {
        let theta = std::f64::consts::PI * j as f64 / rings as f64;
        for i in 0..around {
            let phi = TAU * i as f64 / around as f64;
            m.positions.push(DVec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                -theta.sin() * phi.sin(),
            ));
        }
    }
    m.positions.push(-DVec3::Y); // south pole
    let south = m.positions.len() as u32 - 1;
    let ring = |j: u32, i: u32| 1 + (j - 1) * around + i % around;
    for i in 0..around {
        m.triangles.push([0, ring(1, i), ring(1, i + 1)]);
        m.triangles
            .push([south, ring(rings - 1, i + 1), ring(rings - 1, i)]);
    }
    for j in 1..rings - 1 {
        for i in 0..around {
            let (a, b, c, d) = (
                ring(j, i),
                ring(j + 1, i),
                ring(j + 1, i + 1),
                ring(j, i + 1),
            );
            m.triangles.push([a, b, c]);
            m.triangles.push([a, c, d]);
        }
    }
    m
}

pub fn torus(around: u32, tube: u32, minor: f64) -> Mesh {
    let mut m = Mesh::default();
    for i in 0..around {
        let phi = TAU * i as f64 / around as f64;
        let (sp, cp) = phi.sin_cos();
        for j in 0..tube {
            let t = TAU * j as f64 / tube as f64;
            let r = 1.0 + minor * t.cos();
            m.positions
                .push(DVec3::new(r * cp, minor * t.sin(), -r * sp));
        }
    }
    let idx = |i: u32, j: u32| (i % around) * tube + j % tube;
    for i in 0..around {
        for j in 0..tube {
            let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
            m.triangles.push([a, b, c]);
            m.triangles.push([a, c, d]);
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::face_normal;

    /// Every face normal of a closed convex-ish primitive points away from its centre.
    fn assert_outward(m: &Mesh, centre_of: impl Fn(DVec3) -> DVec3) {
        for t in &m.triangles {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            let n = face_normal(a, b, c);
            let mid = (a + b + c) / 3.0;
            assert!(n.dot(mid - centre_of(mid)) > 0.0, "inward face {t:?}");
        }
    }

    #[test]
    fn primitives_face_outward() {
        assert_outward(&cube(), |_| DVec3::ZERO);
        assert_outward(&sphere(12, 6), |_| DVec3::ZERO);
        assert_outward(&torus(12, 8, 0.3), |p| {
            DVec3::new(p.x, 0.0, p.z).normalize()
        });
        for t in &plane(3).triangles {
            let [a, b, c] = t.map(|i| plane(3).positions[i as usize]);
            assert!(face_normal(a, b, c).y > 0.0);
        }
    }
}
