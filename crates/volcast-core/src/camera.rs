//! Camera and primary rays (model section 5), in f64.
//!
//! The GPU backends do not take `eye` as the ray origin: at a far eye (1e4 away) an f32 origin
//! plus `t * d` loses about 1e-3 world units. `Camera::gpu_frame` instead gives the point
//! `q = eye + D f` (D = distance from the eye to the box centre along f), computed here in f64;
//! shaders start each ray at `q + D (x r + y u)`, which is the same ray, all in O(1) numbers.

use crate::error::{Error, Result};
use glam::DVec3;

/// Largest |coordinate| of the camera's eye and target, in world units (the volume's box is 1
/// across, centred on the origin). f64 positions at 1e9 are exact to 1.2e-7 world units (1/30000
/// of a voxel of a 256^3 volume), which both the f64 reference and the GPUs' origin shift
/// resolve; at 1e20 the spacing of f64 values is 1e4 and no ray can find the box.
pub const MAX_CAMERA_COORDINATE: f64 = 1e9;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// Vertical field of view in degrees.
    Perspective { fov_deg: f64 },
    /// Half the image height in world units.
    Orthographic { half_height: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub eye: DVec3,
    pub target: DVec3,
    pub up: DVec3,
    pub projection: Projection,
}

/// Orthonormal camera basis: forward, right, up.
#[derive(Debug, Clone, Copy)]
pub struct Basis {
    pub f: DVec3,
    pub r: DVec3,
    pub u: DVec3,
}

impl Camera {
    pub fn validate(&self) -> Result<()> {
        let v = [self.eye, self.target, self.up];
        if v.iter().any(|x| !x.is_finite()) {
            return Err(Error::Scene("[camera] eye, target and up must be finite".into()));
        }
        for (name, p) in [("eye", self.eye), ("target", self.target)] {
            if p.abs().max_element() > MAX_CAMERA_COORDINATE {
                return Err(Error::Scene(format!(
                    "[camera] {name} {:?} is farther than {MAX_CAMERA_COORDINATE:e} world units from the volume's centre \
                     (the volume is 1 across): positions there cannot be represented finely enough to find it; \
                     move the camera closer and narrow fov instead",
                    p.to_array()
                )));
            }
        }
        let f = self.target - self.eye;
        if f.length() == 0.0 {
            return Err(Error::Scene("[camera] eye and target coincide".into()));
        }
        // Scale-free: an `up` of any finite, non-zero length only gives a direction.
        let up = self.up / self.up.abs().max_element();
        if up.length().is_nan() || up.length() == 0.0 {
            return Err(Error::Scene("[camera] up must not be zero".into()));
        }
        if f.normalize().cross(up.normalize()).length() < 1e-9 {
            return Err(Error::Scene("[camera] up is parallel to the viewing direction".into()));
        }
        match self.projection {
            Projection::Perspective { fov_deg } if !(fov_deg > 0.0 && fov_deg < 180.0) => {
                Err(Error::Scene(format!("[camera] fov {fov_deg} must lie in (0, 180) degrees")))
            }
            Projection::Orthographic { half_height } if !(half_height > 0.0 && half_height.is_finite()) => {
                Err(Error::Scene(format!("[camera] half_height {half_height} must be > 0")))
            }
            _ => Ok(()),
        }
    }

    pub fn basis(&self) -> Basis {
        let f = (self.target - self.eye).normalize();
        let r = f.cross(self.up).normalize();
        let u = r.cross(f);
        Basis { f, r, u }
    }

    /// `(tan_x, tan_y)`: the factors of the pixel's normalised coordinates.
    pub fn half_extents(&self, width: u32, height: u32) -> (f64, f64) {
        let aspect = width as f64 / height as f64;
        let h = match self.projection {
            Projection::Perspective { fov_deg } => (fov_deg.to_radians() * 0.5).tan(),
            Projection::Orthographic { half_height } => half_height,
        };
        (h * aspect, h)
    }

    /// The primary ray through the centre of pixel `(px, py)`: origin and unit direction.
    pub fn ray(&self, px: u32, py: u32, width: u32, height: u32) -> (DVec3, DVec3) {
        let b = self.basis();
        let (tx, ty) = self.half_extents(width, height);
        let x = (2.0 * (px as f64 + 0.5) / width as f64 - 1.0) * tx;
        let y = (1.0 - 2.0 * (py as f64 + 0.5) / height as f64) * ty;
        match self.projection {
            Projection::Perspective { .. } => (self.eye, (b.f + x * b.r + y * b.u).normalize()),
            Projection::Orthographic { .. } => (self.eye + x * b.r + y * b.u, b.f),
        }
    }

    /// `(q, D)` with `D = (centre - eye) . f` and `q = eye + D f`, for the shaders.
    pub fn gpu_frame(&self, centre: DVec3) -> (DVec3, f64) {
        let b = self.basis();
        let d = (centre - self.eye).dot(b.f);
        (self.eye + d * b.f, d)
    }

    /// This camera rotated about the target: `azimuth` about `up`, then `elevation` about the
    /// right axis (degrees); the bench protocol and the continuity tests use it.
    pub fn orbit(&self, azimuth_deg: f64, elevation_deg: f64) -> Camera {
        let up = self.up.normalize();
        let rot_az = glam::DQuat::from_axis_angle(up, azimuth_deg.to_radians());
        let offset = rot_az * (self.eye - self.target);
        let right = (-offset).normalize().cross(up);
        let offset = if right.length() > 1e-12 {
            glam::DQuat::from_axis_angle(right.normalize(), elevation_deg.to_radians()) * offset
        } else {
            offset
        };
        Camera { eye: self.target + offset, ..*self }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_pixel_of_odd_image_looks_at_target() {
        let c = Camera {
            eye: DVec3::new(0.0, 0.0, 3.0),
            target: DVec3::ZERO,
            up: DVec3::Y,
            projection: Projection::Perspective { fov_deg: 30.0 },
        };
        let (o, d) = c.ray(1, 1, 3, 3);
        assert_eq!(o, c.eye);
        assert!((d - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-15);
        // Top-left pixel points up and left.
        let (_, d) = c.ray(0, 0, 3, 3);
        assert!(d.x < 0.0 && d.y > 0.0);
    }

    #[test]
    fn gpu_frame_point_lies_on_axis_at_centre_depth() {
        let c = Camera {
            eye: DVec3::new(1e4, 2.0, 0.0),
            target: DVec3::new(0.0, 2.0, 0.0),
            up: DVec3::Y,
            projection: Projection::Perspective { fov_deg: 1.0 },
        };
        let (q, d) = c.gpu_frame(DVec3::ZERO);
        assert!((q - DVec3::new(0.0, 2.0, 0.0)).length() < 1e-9);
        assert!((d - 1e4).abs() < 1e-9);
    }

    #[test]
    fn up_parallel_to_view_is_rejected() {
        let c = Camera {
            eye: DVec3::new(0.0, 3.0, 0.0),
            target: DVec3::ZERO,
            up: DVec3::Y,
            projection: Projection::Perspective { fov_deg: 30.0 },
        };
        assert!(c.validate().is_err());
    }
}
