//! The scene made ready to draw: matrices, vertex data and view-space lights, all in f64.
//!
//! This is the one place host-side geometry is computed; the GPU upload converts it to f32 and
//! the CPU reference uses it as is, so both start from identical inputs.

use std::sync::Arc;

use glam::{DMat3, DMat4, DVec3};

use crate::geometry::{normal_matrix, projection_matrix, vertex_normals, view_matrix};
use crate::math::face_normal;
use crate::scene::{
    Culling, Interpolation, Light, LightBudget, Material, Mesh, NormalWeighting, Object, Scene,
    ShadingModel, SpecularModel,
};

/// One vertex of a prepared object, in model space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vertex {
    pub position: DVec3,
    /// Unit normal: the face normal (flat) or the averaged vertex normal.
    pub normal: DVec3,
    /// Where vertex lighting is evaluated: the face centroid (flat) or the vertex.
    pub shade_point: DVec3,
}

/// An object ready to draw: triangle `k` here is triangle `k` of the scene mesh, so GPU
/// primitive ids and reference triangle ids agree.
#[derive(Clone, Debug)]
pub struct PreparedObject {
    pub material: usize,
    pub shading: ShadingModel,
    pub model_view: DMat4,
    /// Inverse transpose of `model_view`'s 3x3, up to a positive scale.
    pub normal_matrix: DMat3,
    /// Model-space vertex data: independent of the camera and the transform, so
    /// [`Frame::update`] keeps it (the same `Arc`) while mesh, shading and weighting stay.
    pub vertices: Arc<Vec<Vertex>>,
    pub triangles: Arc<Vec<[u32; 3]>>,
    /// What `vertices` was built from.
    mesh: Arc<Mesh>,
    normals: NormalWeighting,
}

/// Everything a render needs, derived from a [`Scene`].
#[derive(Clone, Debug)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub specular: SpecularModel,
    pub interpolation: Interpolation,
    pub background: DVec3,
    pub culling: Culling,
    pub light_budget: LightBudget,
    pub knobs: crate::settings::Knobs,
    /// `RenderSettings::specialize`: whether the frame gets its own plan (`crate::plan`).
    pub specialize: bool,
    /// The scene's `max_error` where its knobs were not planned for it: the renderer
    /// refuses such a frame (`RenderSettings::max_error_planned`).
    pub(crate) unplanned_max_error: Option<crate::settings::MaxError>,
    /// Which sequence of frames this one belongs to ([`Frame::update`] keeps it).
    pub(crate) sequence: u64,
    pub view: DMat4,
    pub projection: DMat4,
    pub materials: Vec<Material>,
    /// Lights in view space.
    pub lights: Vec<Light>,
    pub objects: Vec<PreparedObject>,
}

impl Frame {
    /// Lights other than ambient ones: those that have a position or direction (culling folds
    /// the ambient ones into one term).
    pub fn non_ambient_lights(&self) -> usize {
        self.lights.iter().filter(|l| !l.is_ambient()).count()
    }

    pub fn new(scene: &Scene) -> Frame {
        Frame::build(scene, &[])
    }

    /// This frame rendered with its knobs as they are, whatever its `max_error`: for the lab's
    /// planner, its audit (`check`) and sweeps, which render candidate knobs on purpose.
    #[cfg(feature = "lab")]
    pub(crate) fn with_knobs_as_given(mut self) -> Frame {
        self.unplanned_max_error = None;
        self
    }

    /// Rebuild this frame for `scene` (typically the next frame of a sequence), keeping each
    /// object's vertex data where the object at the same index still has the same mesh
    /// (`Arc`), shading and normal weighting: a moved camera, light or transform costs no
    /// per-vertex work, and the renderer sees by identity that the geometry did not change.
    ///
    /// The updated frame continues this frame's sequence: a renderer that sees a value the
    /// plan folds into the shaders change within a sequence stops folding it
    /// (`plan::Varying`), so animating a light's colour compiles once, not per frame. A frame
    /// from [`Frame::new`] starts a sequence of its own.
    pub fn update(&mut self, scene: &Scene) {
        let old = std::mem::take(&mut self.objects);
        let sequence = self.sequence;
        *self = Frame::build(scene, &old);
        self.sequence = sequence;
    }

    fn build(scene: &Scene, previous: &[PreparedObject]) -> Frame {
        let r = &scene.render;
        let view = view_matrix(&scene.camera);
        let objects = scene
            .objects
            .iter()
            .enumerate()
            .map(|(k, o)| {
                let model_view = view * o.transform;
                let (vertices, triangles) = match previous.get(k) {
                    Some(p)
                        if Arc::ptr_eq(&p.mesh, &o.mesh)
                            && p.shading == o.shading
                            && p.normals == o.normals =>
                    {
                        (p.vertices.clone(), p.triangles.clone())
                    }
                    _ => {
                        let (v, t) = prepare_vertices(o);
                        (Arc::new(v), Arc::new(t))
                    }
                };
                PreparedObject {
                    material: o.material,
                    shading: o.shading,
                    model_view,
                    normal_matrix: normal_matrix(DMat3::from_mat4(model_view)),
                    vertices,
                    triangles,
                    mesh: o.mesh.clone(),
                    normals: o.normals,
                }
            })
            .collect();
        Frame {
            width: r.width,
            height: r.height,
            specular: r.specular,
            interpolation: r.interpolation,
            background: r.background,
            culling: r.culling,
            light_budget: r.light_budget,
            knobs: r.knobs,
            specialize: r.specialize,
            unplanned_max_error: r.max_error.filter(|_| !r.max_error_planned),
            sequence: {
                static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
                NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
            },
            view,
            projection: projection_matrix(&scene.camera, r.width, r.height),
            materials: scene.materials.clone(),
            lights: lights_to_view(&scene.lights, &view),
            objects,
        }
    }
}

/// Model-space vertices and triangles of one object: flat objects de-indexed so every face's
/// three vertices carry its normal and centroid; Gouraud and Phong objects with averaged
/// vertex normals.
fn prepare_vertices(o: &Object) -> (Vec<Vertex>, Vec<[u32; 3]>) {
    let mesh = &o.mesh;
    match o.shading {
        ShadingModel::Flat => {
            let mut v = Vec::with_capacity(mesh.triangles.len() * 3);
            for t in &mesh.triangles {
                let p = t.map(|i| mesh.positions[i as usize]);
                let n = face_normal(p[0], p[1], p[2]);
                let n = if n.length() > 0.0 {
                    n.normalize()
                } else {
                    DVec3::Z
                };
                let c = (p[0] + p[1] + p[2]) / 3.0;
                v.extend(p.iter().map(|&position| Vertex {
                    position,
                    normal: n,
                    shade_point: c,
                }));
            }
            let t = (0..mesh.triangles.len() as u32)
                .map(|k| [3 * k, 3 * k + 1, 3 * k + 2])
                .collect();
            (v, t)
        }
        ShadingModel::Gouraud | ShadingModel::Phong => {
            let normals = vertex_normals(mesh, o.normals);
            let v = mesh
                .positions
                .iter()
                .zip(normals)
                .map(|(&position, normal)| Vertex {
                    position,
                    normal,
                    shade_point: position,
                })
                .collect();
            (v, mesh.triangles.clone())
        }
    }
}

/// Move lights into view space (positions by `view`, directions by its rotation).
pub fn lights_to_view(lights: &[Light], view: &DMat4) -> Vec<Light> {
    let dir = |d: DVec3| view.transform_vector3(d).normalize();
    lights
        .iter()
        .map(|l| match l.clone() {
            Light::Ambient { intensity } => Light::Ambient { intensity },
            Light::Point {
                position,
                color,
                attenuation,
            } => Light::Point {
                position: view.transform_point3(position),
                color,
                attenuation,
            },
            Light::Spot {
                position,
                direction,
                color,
                attenuation,
                cutoff_deg,
                exponent,
            } => Light::Spot {
                position: view.transform_point3(position),
                direction: dir(direction),
                color,
                attenuation,
                cutoff_deg,
                exponent,
            },
            Light::Directional { direction, color } => Light::Directional {
                direction: dir(direction),
                color,
            },
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn update_keeps_vertex_data_only_while_mesh_shading_and_weighting_stay() {
        let mut s = crate::scene::builtin_scene();
        let mut f = Frame::new(&s);
        let before: Vec<_> = f.objects.iter().map(|o| o.vertices.clone()).collect();
        s.camera.position.x += 1.0;
        s.objects[1].shading = match s.objects[1].shading {
            ShadingModel::Flat => ShadingModel::Gouraud,
            _ => ShadingModel::Flat,
        };
        f.update(&s);
        for (k, (o, b)) in f.objects.iter().zip(&before).enumerate() {
            assert_eq!(Arc::ptr_eq(&o.vertices, b), k != 1, "object {k}");
        }
        // What update builds equals what new builds.
        let g = Frame::new(&s);
        for (a, b) in f.objects.iter().zip(&g.objects) {
            assert_eq!(a.vertices, b.vertices);
            assert_eq!(a.triangles, b.triangles);
            assert_eq!(a.model_view, b.model_view);
        }
        assert_eq!(f.view, g.view);
    }
}
