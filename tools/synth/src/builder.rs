//! Collects the primitives of a scene, given in road coordinates (x right, up above the road,
//! z forward) and stored in camera coordinates (y down) through the scene's [`RoadShape`]:
//! each solid sits in the road's frame at its centre, long ones in pieces where the road
//! bends.

use super::ground::RoadShape;
use super::kind::Kind;
use super::primitives::{Axis, Posed, Shape};
use super::random::Rng;
use super::scene::Prim;
use super::texture::{Material, Pattern, Rgb};
use super::vec3::{Vec3, v3};

/// Longest piece (m along z) of a solid on a bending road; pieces overlap by 2 %, so the
/// chords leave no gap at the joints.
const PIECE: f64 = 5.0;

/// The primitives of a scene under construction, and its random stream.
pub struct Builder {
    pub rng: Rng,
    road: RoadShape,
    prims: Vec<Prim>,
}

impl Builder {
    pub fn new(rng: Rng, road: RoadShape) -> Builder {
        Builder {
            rng,
            road,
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
        let (z0, z1) = (z[0].min(z[1]), z[0].max(z[1]));
        let pieces = if self.road.bend == 0.0 {
            1
        } else {
            ((z1 - z0) / PIECE).ceil().max(1.0) as usize
        };
        let step = (z1 - z0) / pieces as f64;
        let half = v3(
            0.5 * (x[1] - x[0]).abs(),
            0.5 * (up[1] - up[0]).abs(),
            0.5 * step * if pieces > 1 { 1.02 } else { 1.0 },
        );
        for k in 0..pieces {
            let at = [
                0.5 * (x[0] + x[1]),
                0.5 * (up[0] + up[1]),
                z0 + (k as f64 + 0.5) * step,
            ];
            self.solid(
                at,
                |c| Shape::Cuboid {
                    min: c - half,
                    max: c + half,
                },
                material,
            );
        }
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
        self.solid(
            at,
            |center| Shape::Cylinder {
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
        self.solid(
            at,
            |center| Shape::Ellipsoid {
                center,
                radii: v3(radii[0], radii[1], radii[2]),
            },
            material,
        );
    }

    /// The solid `shape(centre)` of road point `at`, turned into the road's frame there.
    fn solid(&mut self, at: [f64; 3], shape: impl Fn(Vec3) -> Shape, material: Material) {
        let center = self.road.place(at[0], at[1], at[2]);
        self.prims.push(Prim {
            shape: Posed {
                shape: shape(center),
                rotation: self.road.frame(at[2]),
            },
            material,
        });
    }
}
