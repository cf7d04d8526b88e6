//! The calibrated, rectified stereo rig.
//!
//! Camera coordinates: x right, y down, z forward, in metres. The left camera sits at the origin
//! (the world frame), the right one at x = +baseline with the same orientation. Integer pixel
//! indices are pixel centres; the ray through (u, v) is ((u − cx)/fx, (v − cy)/fy, 1), so a
//! ray's parameter equals the z-depth of the point it reaches.

use super::vec3::{Vec3, v3};

/// Intrinsics, baseline and mounting height (vKITTI2's by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rig {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Distance between the camera centres (m).
    pub baseline: f64,
    /// Height of both cameras above the road (m).
    pub camera_height: f64,
}

impl Default for Rig {
    fn default() -> Rig {
        Rig {
            width: 1242,
            height: 375,
            fx: 725.0087,
            fy: 725.0087,
            cx: 620.5,
            cy: 187.0,
            baseline: 0.532725,
            camera_height: 1.65,
        }
    }
}

impl Rig {
    /// The same rig at another image size with the same field of view: focal lengths scale with
    /// the size, principal points keep their place relative to the pixel edges.
    pub fn resized(&self, width: u32, height: u32) -> Rig {
        let sx = width as f64 / self.width as f64;
        let sy = height as f64 / self.height as f64;
        Rig {
            width,
            height,
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: (self.cx + 0.5) * sx - 0.5,
            cy: (self.cy + 0.5) * sy - 0.5,
            ..*self
        }
    }

    /// Why the rig cannot be rendered, if it cannot.
    pub fn check(&self) -> Result<(), String> {
        let positive = [
            ("fx", self.fx),
            ("fy", self.fy),
            ("baseline", self.baseline),
            ("camera height", self.camera_height),
        ];
        if self.width == 0 || self.height == 0 {
            return Err(format!(
                "image size {}x{} is empty",
                self.width, self.height
            ));
        }
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(format!("{name} must be a positive number, not {value}"));
            }
        }
        if !(self.cx.is_finite() && self.cy.is_finite()) {
            return Err("the principal point must be finite".into());
        }
        Ok(())
    }

    /// Position of camera `cam` (0 left, 1 right) in the world (= left camera) frame.
    pub fn origin(&self, cam: usize) -> Vec3 {
        v3(cam as f64 * self.baseline, 0.0, 0.0)
    }

    /// Direction of the ray through pixel (u, v); its z component is 1.
    pub fn ray(&self, u: f64, v: f64) -> Vec3 {
        v3((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)
    }

    /// Disparity (px) of a point at z-depth `z`.
    pub fn disparity(&self, z: f64) -> f64 {
        self.fx * self.baseline / z
    }
}
