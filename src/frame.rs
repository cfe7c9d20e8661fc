//! The scene made ready to draw: matrices, vertex data and view-space lights, all in f64.
//!
//! This is the one place host-side geometry is computed; the GPU upload converts it to f32 and
//! the CPU reference uses it as is, so both start from identical inputs.

use glam::{DMat3, DMat4, DVec3};

use crate::geometry::{face_normal, normal_matrix, projection_matrix, vertex_normals, view_matrix};
use crate::lighting::lights_to_view;
use crate::scene::{Interpolation, Light, Material, Scene, ShadingModel, SpecularModel};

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
    pub vertices: Vec<Vertex>,
    pub triangles: Vec<[u32; 3]>,
}

/// Everything a render needs, derived from a [`Scene`].
#[derive(Clone, Debug)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub specular: SpecularModel,
    pub interpolation: Interpolation,
    pub background: DVec3,
    pub view: DMat4,
    pub projection: DMat4,
    pub materials: Vec<Material>,
    /// Lights in view space.
    pub lights: Vec<Light>,
    pub objects: Vec<PreparedObject>,
}

impl Frame {
    pub fn new(scene: &Scene) -> Frame {
        let r = &scene.render;
        let view = view_matrix(&scene.camera);
        let objects = scene
            .objects
            .iter()
            .map(|o| {
                let model_view = view * o.transform;
                let mesh = &o.mesh;
                let (vertices, triangles) = match o.shading {
                    // De-index: every face gets its own three vertices carrying its normal.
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
                };
                PreparedObject {
                    material: o.material,
                    shading: o.shading,
                    model_view,
                    normal_matrix: normal_matrix(DMat3::from_mat4(model_view)),
                    vertices,
                    triangles,
                }
            })
            .collect();
        Frame {
            width: r.width,
            height: r.height,
            specular: r.specular,
            interpolation: r.interpolation,
            background: r.background,
            view,
            projection: projection_matrix(&scene.camera, r.width, r.height),
            materials: scene.materials.clone(),
            lights: lights_to_view(&scene.lights, &view),
            objects,
        }
    }
}
