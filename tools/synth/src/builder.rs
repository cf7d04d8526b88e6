//! Collects the primitives of a scene, given in ground coordinates (x right, up above the
//! road, z forward) and stored in camera coordinates (y down, road at y = camera height).

use super::kind::Kind;
use super::primitives::{Axis, Shape};
use super::random::Rng;
use super::scene::Prim;
use super::texture::{Material, Pattern, Rgb};
use super::vec3::v3;

/// The primitives of a scene under construction, and its random stream.
pub struct Builder {
    pub rng: Rng,
    camera_height: f64,
    prims: Vec<Prim>,
}

impl Builder {
    pub fn new(rng: Rng, camera_height: f64) -> Builder {
        Builder {
            rng,
            camera_height,
            prims: Vec::new(),
        }
    }

    pub fn into_prims(self) -> Vec<Prim> {
        self.prims
    }

    pub fn material(&mut self, kind: Kind, color: Rgb, pattern: Pattern) -> Material {
        Material::new(kind, color, pattern, self.rng.seed32())
    }

    /// `c` with its brightness and each channel jittered by up to ±`amount`.
    pub fn tone(&mut self, c: Rgb, amount: f64) -> Rgb {
        let k = self.rng.range(1.0 - amount, 1.0 + amount);
        c.map(|v| (v as f64 * k * self.rng.range(1.0 - 0.3 * amount, 1.0 + 0.3 * amount)) as f32)
    }

    /// A box over [x0, x1] × [up0, up1] × [z0, z1]; each pair in either order.
    pub fn cuboid(&mut self, x: [f64; 2], up: [f64; 2], z: [f64; 2], material: Material) {
        let h = self.camera_height;
        let min = v3(x[0].min(x[1]), h - up[0].max(up[1]), z[0].min(z[1]));
        let max = v3(x[0].max(x[1]), h - up[0].min(up[1]), z[0].max(z[1]));
        self.push(Shape::Cuboid { min, max }, material);
    }

    /// A cylinder along `axis` centred on `at` = (x, up, z).
    pub fn cylinder(
        &mut self,
        axis: Axis,
        at: [f64; 3],
        radius: f64,
        half: f64,
        material: Material,
    ) {
        let center = v3(at[0], self.camera_height - at[1], at[2]);
        self.push(
            Shape::Cylinder {
                axis,
                center,
                radius,
                half,
            },
            material,
        );
    }

    /// An upright cylinder standing on the ground (poles, trunks, bins).
    pub fn post(&mut self, x: f64, z: f64, height: f64, radius: f64, material: Material) {
        self.cylinder(
            Axis::Y,
            [x, 0.5 * height, z],
            radius,
            0.5 * height,
            material,
        );
    }

    /// An ellipsoid centred on `at` = (x, up, z) with radii (x, up, z).
    pub fn blob(&mut self, at: [f64; 3], radii: [f64; 3], material: Material) {
        let center = v3(at[0], self.camera_height - at[1], at[2]);
        self.push(
            Shape::Ellipsoid {
                center,
                radii: v3(radii[0], radii[1], radii[2]),
            },
            material,
        );
    }

    fn push(&mut self, shape: Shape, material: Material) {
        self.prims.push(Prim::new(shape, material));
    }
}
