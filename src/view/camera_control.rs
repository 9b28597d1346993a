//! The viewer's camera gestures on a `Camera`: orbit about the target, pan in the image plane,
//! dolly towards the target, and the views along each axis. Pure functions of the camera and the
//! gesture (pixels, wheel steps), so the window and `--script` drive the same code.

use crate::camera::{Camera, Projection};
use glam::{DQuat, DVec3};

/// Degrees the camera orbits per pixel of a left drag (a 512-pixel drag turns it 180 degrees).
pub const ORBIT_DEG_PER_PIXEL: f64 = 180.0 / 512.0;
/// Factor the eye's distance to the target (or the orthographic half height) shrinks by per
/// wheel step towards the target.
pub const DOLLY_PER_STEP: f64 = 0.9;
/// Nearest the eye may come to the target, in world units (the volume is 1 across): the camera
/// can sit inside the volume, never on the target itself (which has no viewing direction).
pub const MIN_DISTANCE: f64 = 1e-3;

/// Orbit about the target: a drag of `dx` pixels turns the camera about its up vector, `dy`
/// about its right axis; eye and up turn together, so the camera can pass over the poles.
pub fn orbit(cam: &Camera, dx: f64, dy: f64) -> Camera {
    let b = cam.basis();
    let az = DQuat::from_axis_angle(b.u, (-dx * ORBIT_DEG_PER_PIXEL).to_radians());
    let el = DQuat::from_axis_angle(b.r, (-dy * ORBIT_DEG_PER_PIXEL).to_radians());
    let q = az * el;
    let offset = q * (cam.eye - cam.target);
    let up = (q * b.u).normalize();
    Camera { eye: cam.target + offset, up, ..*cam }
}

/// Pan: eye and target move in the image plane so that the point at the target's depth under
/// the cursor follows it; `height` is the image height in pixels the drag was measured on.
pub fn pan(cam: &Camera, dx: f64, dy: f64, height: f64) -> Camera {
    let b = cam.basis();
    let world_per_pixel = match cam.projection {
        Projection::Perspective { fov_deg } => {
            2.0 * (cam.eye - cam.target).length() * (fov_deg.to_radians() * 0.5).tan() / height.max(1.0)
        }
        Projection::Orthographic { half_height } => 2.0 * half_height / height.max(1.0),
    };
    let shift = (-dx * b.r + dy * b.u) * world_per_pixel;
    Camera { eye: cam.eye + shift, target: cam.target + shift, ..*cam }
}

/// Dolly: `steps` wheel steps towards the target (negative: away). Perspective cameras move
/// the eye, down to `MIN_DISTANCE` from the target; orthographic ones scale the half height.
pub fn dolly(cam: &Camera, steps: f64) -> Camera {
    let k = DOLLY_PER_STEP.powf(steps);
    match cam.projection {
        Projection::Perspective { .. } => {
            let offset = cam.eye - cam.target;
            let d = (offset.length() * k).clamp(MIN_DISTANCE, crate::camera::MAX_CAMERA_COORDINATE * 0.5);
            Camera { eye: cam.target + offset.normalize() * d, ..*cam }
        }
        Projection::Orthographic { half_height } => {
            Camera { projection: Projection::Orthographic { half_height: (half_height * k).clamp(1e-6, 1e6) }, ..*cam }
        }
    }
}

/// The view along a world axis (0 = x, 1 = y, 2 = z) from its positive side (`negative`: from
/// the negative side), at the current distance from the target; up is +z for the x and y views
/// and +y for the z view.
pub fn axis_view(cam: &Camera, axis: usize, negative: bool) -> Camera {
    let mut dir = DVec3::ZERO;
    dir[axis.min(2)] = if negative { -1.0 } else { 1.0 };
    let up = if axis == 2 { DVec3::Y } else { DVec3::Z };
    let d = (cam.eye - cam.target).length();
    Camera { eye: cam.target + dir * d, up, ..*cam }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        Camera {
            eye: DVec3::new(0.0, 0.0, 2.0),
            target: DVec3::ZERO,
            up: DVec3::Y,
            projection: Projection::Perspective { fov_deg: 40.0 },
        }
    }

    #[test]
    fn orbit_keeps_the_distance_and_a_valid_camera_over_the_pole() {
        let mut c = cam();
        for _ in 0..10 {
            c = orbit(&c, 37.0, 300.0);
            c.validate().unwrap();
            assert!(((c.eye - c.target).length() - 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn orbit_half_a_drag_width_turns_a_quarter() {
        let c = orbit(&cam(), 256.0, 0.0);
        assert!((c.eye - DVec3::new(-2.0, 0.0, 0.0)).length() < 1e-12, "{:?}", c.eye);
    }

    #[test]
    fn dolly_goes_inside_the_volume_but_never_onto_the_target() {
        let c = dolly(&cam(), 1000.0);
        assert!((c.eye - c.target).length() >= MIN_DISTANCE * 0.999);
        c.validate().unwrap();
        let back = dolly(&dolly(&cam(), 3.0), -3.0);
        assert!((back.eye - cam().eye).length() < 1e-12);
    }

    #[test]
    fn pan_moves_eye_and_target_together() {
        let c = pan(&cam(), 100.0, 0.0, 200.0);
        assert!((c.eye - c.target - (cam().eye - cam().target)).length() < 1e-12);
        // 100 of 200 pixels: half the image height's world span at the target's depth.
        let span = 2.0 * 2.0 * 20f64.to_radians().tan();
        assert!((c.target.x + span / 2.0).abs() < 1e-12, "{:?}", c.target);
    }

    #[test]
    fn axis_views_look_along_each_axis() {
        for axis in 0..3 {
            for neg in [false, true] {
                let c = axis_view(&cam(), axis, neg);
                c.validate().unwrap();
                let f = c.basis().f;
                assert!((f[axis].abs() - 1.0).abs() < 1e-12);
            }
        }
    }
}
