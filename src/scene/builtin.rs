//! The built-in scene: the seed's flat / Gouraud / Phong figure, lit by all four light types.

use std::sync::Arc;

use glam::{DMat4, DVec3};

use super::primitives::{cube, plane, sphere, torus};
use super::*;

/// Three low-poly spheres side by side (flat, Gouraud, Phong, left to right) over a floor, with a
/// torus and a cube behind them, lit by an ambient, a point, a spot and a directional light.
pub fn builtin_scene() -> Scene {
    let mat = |name: &str, kd: [f64; 3], ks: f64, shininess: f64| Material {
        name: name.into(),
        ka: DVec3::from(kd) * 0.5,
        kd: DVec3::from(kd),
        ks: DVec3::splat(ks),
        shininess,
    };
    let materials = vec![
        mat("floor", [0.55, 0.55, 0.6], 0.1, 8.0),
        mat("red", [0.8, 0.15, 0.12], 0.6, 40.0),
        mat("green", [0.15, 0.7, 0.2], 0.6, 40.0),
        mat("blue", [0.15, 0.3, 0.85], 0.6, 40.0),
        mat("gold", [0.8, 0.6, 0.2], 0.8, 80.0),
    ];
    let ball = Arc::new(sphere(16, 8));
    let obj = |name: &str, mesh: &Arc<Mesh>, material, shading, transform| Object {
        name: name.into(),
        mesh: mesh.clone(),
        material,
        shading,
        normals: NormalWeighting::Angle,
        transform,
    };
    let at = |x: f64, y: f64, z: f64| DMat4::from_translation(DVec3::new(x, y, z));
    let objects = vec![
        obj(
            "floor",
            &Arc::new(plane(8)),
            0,
            ShadingModel::Phong,
            at(0.0, 0.0, 0.0) * DMat4::from_scale(DVec3::new(6.0, 1.0, 4.0)),
        ),
        obj(
            "flat sphere",
            &ball,
            1,
            ShadingModel::Flat,
            at(-2.4, 1.0, 0.0),
        ),
        obj(
            "gouraud sphere",
            &ball,
            2,
            ShadingModel::Gouraud,
            at(0.0, 1.0, 0.0),
        ),
        obj(
            "phong sphere",
            &ball,
            3,
            ShadingModel::Phong,
            at(2.4, 1.0, 0.0),
        ),
        obj(
            "torus",
            &Arc::new(torus(40, 20, 0.3)),
            4,
            ShadingModel::Phong,
            at(-1.2, 1.1, -3.0) * DMat4::from_rotation_x(1.1),
        ),
        obj(
            "cube",
            &Arc::new(cube()),
            4,
            ShadingModel::Flat,
            at(1.3, 0.7, -2.8) * DMat4::from_rotation_y(0.6) * DMat4::from_scale(DVec3::splat(0.7)),
        ),
    ];
    let color = |a: f64, d: [f64; 3], s: f64| LightColor {
        ambient: DVec3::splat(a),
        diffuse: DVec3::from(d),
        specular: DVec3::splat(s),
    };
    let lights = vec![
        Light::Ambient {
            intensity: DVec3::splat(0.08),
        },
        Light::Point {
            position: DVec3::new(-1.5, 3.0, 3.0),
            color: color(0.02, [0.9, 0.75, 0.6], 0.9),
            attenuation: Attenuation {
                a: 0.02,
                b: 0.05,
                c: 1.0,
                range: None,
            },
        },
        Light::Spot {
            position: DVec3::new(2.5, 5.0, 1.5),
            direction: DVec3::new(-0.1, -1.0, -0.3).normalize(),
            color: color(0.0, [1.0, 1.0, 0.9], 1.0),
            attenuation: Attenuation {
                a: 0.0,
                b: 0.05,
                c: 1.0,
                range: None,
            },
            cutoff_deg: 30.0,
            exponent: 8.0,
        },
        Light::Directional {
            direction: DVec3::new(0.6, -0.5, -0.6).normalize(),
            color: color(0.02, [0.25, 0.3, 0.45], 0.3),
        },
    ];
    Scene {
        render: RenderSettings {
            width: 960,
            height: 540,
            specular: SpecularModel::Blinn,
            interpolation: Interpolation::Perspective,
            background: DVec3::new(0.02, 0.02, 0.03),
            culling: Culling::default(),
            light_budget: LightBudget::default(),
            knobs: Default::default(),
            specialize: true,
            max_error: None,
            max_error_planned: false,
            explicit: Default::default(),
        },
        camera: Camera {
            position: DVec3::new(0.0, 4.2, 9.0),
            target: DVec3::new(0.0, 0.6, -1.0),
            up: DVec3::Y,
            fov_deg: 40.0,
            near: 0.1,
            far: 100.0,
        },
        materials,
        lights,
        clouds: Vec::new(),
        objects,
        // For `render --frames` and `bench --frames`: a slow quarter orbit with every point and
        // spot light circling; frame 0 is the still scene above.
        animation: Some(Animation {
            frames: 120,
            orbit_deg: 90.0,
            light_radius: 0.8,
            light_cycles: 1.0,
            seed: 1,
        }),
    }
}
