//! Frame sequences: the `[animation]` table of a scene. Frame 0 is always the scene as
//! written; the sequence is `frames` long and loops (frame k is frame k mod `frames`, so
//! rendering more frames repeats it); frame k of n turns the camera about its target by `orbit_deg * k / n` (around
//! the camera's `up`) and moves every point and spot light along its own seeded closed path,
//! a tilted ellipse of radius `light_radius` traversed `light_cycles` times over the sequence.
//! Directional and ambient lights, objects and materials stay as they are, so a sequence
//! exercises exactly "same scene, moved camera and lights".

use glam::{DMat3, DVec3};

use super::Scene;
use crate::rng::SeededRng;

/// `[animation]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Animation {
    /// Frames in the sequence (`render --frames` and `bench --frames` default to this).
    pub frames: u32,
    /// Total camera orbit over the sequence, degrees.
    pub orbit_deg: f64,
    /// Size of each light's path (world units; 0 keeps lights still).
    pub light_radius: f64,
    /// How many times each light goes around its path over the sequence.
    pub light_cycles: f64,
    /// Seeds each light's path phase and tilt.
    pub seed: u64,
}

impl Default for Animation {
    fn default() -> Self {
        Animation {
            frames: 60,
            orbit_deg: 0.0,
            light_radius: 0.0,
            light_cycles: 1.0,
            seed: 0,
        }
    }
}

/// Largest frame count accepted.
pub const MAX_FRAMES: u32 = 1_000_000;

impl Animation {
    /// Range checks, naming the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if self.frames == 0 || self.frames > MAX_FRAMES {
            return Err((
                "frames",
                format!("{} must be in 1..={MAX_FRAMES}", self.frames),
            ));
        }
        for (name, v) in [
            ("orbit_deg", self.orbit_deg),
            ("light_radius", self.light_radius),
            ("light_cycles", self.light_cycles),
        ] {
            if !v.is_finite() || v.abs() > 1e9 {
                return Err((name, format!("{v} must be finite (and at most 1e9)")));
            }
        }
        if self.light_radius < 0.0 {
            return Err(("light_radius", "must be >= 0".into()));
        }
        Ok(())
    }

    /// The scene at frame `k` of the looping sequence (`k` mod `self.frames`).
    pub fn apply(&self, scene: &Scene, k: u32) -> Scene {
        let t = (k % self.frames.max(1)) as f64 / self.frames.max(1) as f64;
        let mut s = scene.clone();
        let c = &mut s.camera;
        let axis = c.up.normalize_or_zero();
        if self.orbit_deg != 0.0 && axis != DVec3::ZERO {
            let turn = DMat3::from_axis_angle(axis, (self.orbit_deg * t).to_radians());
            c.position = c.target + turn * (c.position - c.target);
        }
        if self.light_radius > 0.0 {
            let mut rng = SeededRng::new(self.seed);
            let tau = std::f64::consts::TAU;
            for l in &mut s.lights {
                // Draw for every light, moving or not, so adding a directional light does not
                // change the others' paths.
                let phase = tau * rng.unit();
                let tilt =
                    DMat3::from_euler(glam::EulerRot::XYZ, tau * rng.unit(), tau * rng.unit(), 0.0);
                // Positional lights move (`Light::position_mut` names every type).
                let Some(position) = l.position_mut() else {
                    continue;
                };
                let a = phase + tau * self.light_cycles * t;
                // An ellipse through the rest position at t = 0.
                let at = |a: f64| DVec3::new(a.cos(), 0.5 * a.sin(), 0.0);
                *position += self.light_radius * (tilt * (at(a) - at(phase)));
            }
        }
        s
    }
}
