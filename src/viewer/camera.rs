//! The viewer's camera: orbit about the scene camera's target, fly (look and move), zoom,
//! and reset to the scene's own camera. In f64, on the scene's [`Camera`] (the frame builds
//! its matrices from that, as for every other frame).

use glam::{DQuat, DVec3};

use crate::scene::Camera;

/// Radians per pixel of mouse drag.
const RADIANS_PER_PIXEL: f64 = 0.005;
/// How close to the up axis the view may turn (radians), so `up` stays a valid up vector.
const POLE: f64 = 0.02;

#[derive(Clone, Debug, PartialEq)]
pub struct CameraControl {
    /// The scene's camera: [`CameraControl::reset`] returns to it.
    pub home: Camera,
    pub camera: Camera,
}

impl CameraControl {
    pub fn new(home: &Camera) -> CameraControl {
        CameraControl {
            home: home.clone(),
            camera: home.clone(),
        }
    }

    pub fn reset(&mut self) {
        self.camera = self.home.clone();
    }

    fn up(&self) -> DVec3 {
        self.camera.up.normalize_or(DVec3::Y)
    }

    /// Turn `v` by `dx`, `dy` pixels of drag: about the up axis, then about the axis right of
    /// `v`, keeping `v` at least [`POLE`] away from the up axis.
    fn turn(&self, v: DVec3, dx: f64, dy: f64) -> DVec3 {
        let up = self.up();
        let yaw = DQuat::from_axis_angle(up, -dx * RADIANS_PER_PIXEL);
        let v = yaw * v;
        let len = v.length();
        if len == 0.0 || !len.is_finite() {
            return v;
        }
        // The angle from the up axis, moved by the vertical drag and kept off the poles.
        let angle = (v.dot(up) / len).clamp(-1.0, 1.0).acos();
        let wanted = (angle + dy * RADIANS_PER_PIXEL).clamp(POLE, std::f64::consts::PI - POLE);
        let right = v.cross(up).normalize_or(DVec3::X);
        DQuat::from_axis_angle(right, angle - wanted) * v
    }

    /// Orbit: the camera moves on the sphere about its target (left drag).
    pub fn orbit(&mut self, dx: f64, dy: f64) {
        let c = &self.camera;
        let offset = self.turn(c.position - c.target, dx, -dy);
        self.camera.position = self.camera.target + offset;
    }

    /// Look: the camera turns in place, its target moving with the view (right drag).
    pub fn look(&mut self, dx: f64, dy: f64) {
        let c = &self.camera;
        let dir = self.turn(c.target - c.position, dx, dy);
        self.camera.target = self.camera.position + dir;
    }

    /// Fly: move camera and target along the view (`forward`), to its right and up, each
    /// step a twentieth of the distance to the target.
    pub fn fly(&mut self, forward: f64, right: f64, up: f64) {
        let c = &self.camera;
        let dir = c.target - c.position;
        let step = dir.length() / 20.0;
        let f = dir.normalize_or(DVec3::NEG_Z);
        let r = f.cross(self.up()).normalize_or(DVec3::X);
        let u = r.cross(f);
        let delta = (f * forward + r * right + u * up) * step;
        self.camera.position += delta;
        self.camera.target += delta;
    }

    /// Zoom: toward the target by 10% per step (negative: away), never onto it.
    pub fn zoom(&mut self, steps: f64) {
        let c = &self.camera;
        let offset = (c.position - c.target) * 0.9f64.powf(steps);
        if offset.length() > 1e-9 * (1.0 + c.target.length()) {
            self.camera.position = self.camera.target + offset;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn home() -> Camera {
        Camera {
            position: DVec3::new(0.0, 1.0, 5.0),
            target: DVec3::new(0.0, 1.0, 0.0),
            up: DVec3::Y,
            fov_deg: 45.0,
            near: 0.1,
            far: 100.0,
        }
    }

    #[test]
    fn orbit_keeps_the_distance_and_stops_short_of_the_pole() {
        let mut c = CameraControl::new(&home());
        c.orbit(300.0, 0.0);
        let d = c.camera.position - c.camera.target;
        assert!((d.length() - 5.0).abs() < 1e-12);
        assert!(d.y.abs() < 1e-12, "a horizontal drag stays level: {d}");
        // Dragging down moves the camera up, over the target, and stops short of the pole.
        c.orbit(0.0, 1e6);
        let d = c.camera.position - c.camera.target;
        let from_up = (d.normalize().dot(DVec3::Y)).acos();
        assert!(
            (from_up - POLE).abs() < 1e-9,
            "clamped at the pole: {from_up}"
        );
        assert!((d.length() - 5.0).abs() < 1e-9);
        c.orbit(0.0, -2e6);
        let d = c.camera.position - c.camera.target;
        let from_up = (d.normalize().dot(DVec3::Y)).acos();
        assert!(
            (from_up - (std::f64::consts::PI - POLE)).abs() < 1e-9,
            "{from_up}"
        );
        c.reset();
        assert_eq!(c.camera, home());
    }

    #[test]
    fn look_turns_in_place_fly_moves_both_and_zoom_approaches() {
        let mut c = CameraControl::new(&home());
        c.look(0.0, 100.0);
        assert_eq!(c.camera.position, home().position);
        assert!(c.camera.target.y < 1.0, "dragging down looks down");
        c.reset();
        c.fly(1.0, 0.0, 0.0);
        assert!((c.camera.position - DVec3::new(0.0, 1.0, 4.75)).length() < 1e-12);
        assert!((c.camera.target - DVec3::new(0.0, 1.0, -0.25)).length() < 1e-12);
        c.fly(0.0, 1.0, 0.0);
        assert!(
            c.camera.position.x > 0.0,
            "right is +x when looking down -z"
        );
        c.reset();
        c.zoom(1.0);
        assert!((c.camera.position.z - 4.5).abs() < 1e-12);
        c.zoom(-1.0);
        assert!((c.camera.position.z - 5.0).abs() < 1e-12);
    }
}
