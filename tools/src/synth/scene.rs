//! One random street scene: the road, both roadsides and what stands on them, all drawn from
//! one random stream so that (seed, frame) fixes the geometry for every light variation.
//!
//! Layout coordinates are "ground" ones: x right, up above the road, z forward (m); the
//! builder turns them into camera coordinates (y down, road at y = camera height).

use super::ground::{Ground, Marking};
use super::kind::Kind;
use super::objects;
use super::primitives::{Axis, Shape};
use super::random::Rng;
use super::rig::Rig;
use super::texture::{Material, Pattern, Rgb};
use super::vec3::v3;
use std::f64::consts::PI;

/// Nothing is placed nearer to the cameras than this z (m): disparities stay below 130 px at
/// the default rig, well inside KITTI's 16-bit encoding (< 256 px).
pub const NEAREST: f64 = 3.0;

/// A solid and what it is made of.
#[derive(Debug, Clone, Copy)]
pub struct Prim {
    pub shape: Shape,
    pub material: Material,
}

pub struct Scene {
    pub ground: Ground,
    /// Sorted by their nearest z-depth, so that near solids fill the z-buffer first.
    pub prims: Vec<Prim>,
    pub sun_azimuth: f64,
    pub sky_seed: u32,
}

/// Collects primitives given in ground coordinates.
pub struct Builder {
    pub rng: Rng,
    camera_height: f64,
    prims: Vec<Prim>,
}

impl Builder {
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
        self.prims.push(Prim { shape, material });
    }
}

/// Which way a roadside lies from the road: −1 left, +1 right.
type Side = f64;

/// A driving lane: centre and whether its traffic comes towards the camera.
struct Lane {
    x: f64,
    oncoming: bool,
    own: bool,
}

impl Scene {
    /// The scene of frame `index` under `seed`.
    pub fn generate(rig: &Rig, seed: u64, index: u32) -> Scene {
        let mut b = Builder {
            rng: Rng::new(seed, index),
            camera_height: rig.camera_height,
            prims: Vec::new(),
        };
        let sun_azimuth = b.rng.range(-PI, PI);
        let sky_seed = b.rng.seed32();
        let urban = [b.rng.chance(0.55), b.rng.chance(0.55)];
        let parking = [urban[0] && b.rng.chance(0.5), urban[1] && b.rng.chance(0.5)];
        let (lanes, ground) = road(&mut b, rig.baseline, parking);
        for lane in &lanes {
            traffic(&mut b, lane);
        }
        for (i, side) in [-1.0, 1.0].into_iter().enumerate() {
            let edge = if side < 0.0 {
                ground.road.0
            } else {
                ground.road.1
            };
            if parking[i] {
                parked(&mut b, edge - side * 1.15);
            }
            if urban[i] {
                urban_side(&mut b, side, edge);
            } else {
                rural_side(&mut b, side, edge + side * ground.shoulder as f64);
            }
        }
        junction(&mut b, &ground);
        backdrop(&mut b, urban);
        let mut prims = b.prims;
        prims.sort_by(|p, q| p.shape.bounds().0.z.total_cmp(&q.shape.bounds().0.z));
        Scene {
            ground,
            prims,
            sun_azimuth,
            sky_seed,
        }
    }
}

/// Lanes, markings and surfaces of the road, with the rig's centre in one of its own lanes.
fn road(b: &mut Builder, baseline: f64, parking: [bool; 2]) -> (Vec<Lane>, Ground) {
    let n = b.rng.int(2, 4) as usize;
    let width = b.rng.range(3.0, 3.75);
    let towards = n / 2;
    let own = b.rng.int(towards as u32, n as u32 - 1) as usize;
    let left = 0.5 * baseline + b.rng.range(-0.4, 0.4) - (own as f64 + 0.5) * width;
    let lanes = (0..n)
        .map(|k| Lane {
            x: left + (k as f64 + 0.5) * width,
            oncoming: k < towards,
            own: k == own,
        })
        .collect();
    let right = left + n as f64 * width;
    let line = b.rng.range(0.1, 0.15) as f32;
    let mut markings = vec![
        Marking {
            x: left as f32 + 0.3,
            width: line,
            dash: None,
        },
        Marking {
            x: right as f32 - 0.3,
            width: line,
            dash: None,
        },
    ];
    let dashes = (b.rng.range(8.0, 12.0) as f32, b.rng.range(2.5, 4.5) as f32);
    for k in 1..n {
        let x = (left + k as f64 * width) as f32;
        if k != towards {
            markings.push(Marking {
                x,
                width: line,
                dash: Some(dashes),
            });
        } else if b.rng.chance(0.4) {
            for dx in [-0.12, 0.12] {
                markings.push(Marking {
                    x: x + dx,
                    width: line,
                    dash: None,
                });
            }
        } else {
            let dash = b.rng.chance(0.5).then_some(dashes);
            markings.push(Marking {
                x,
                width: line,
                dash,
            });
        }
    }
    let grey = b.rng.range(0.26, 0.4) as f32;
    let asphalt_color = b.tone([grey, grey, grey * 1.03], 0.05);
    let asphalt = b.material(
        Kind::Road,
        asphalt_color,
        Pattern::Grain {
            scale: [3.0, 0.4],
            amount: 0.45,
        },
    );
    let grass = b
        .rng
        .pick(&[[0.24, 0.36, 0.12], [0.36, 0.40, 0.16], [0.42, 0.36, 0.22]]);
    let terrain_color = b.tone(grass, 0.12);
    let shade = terrain_color.map(|c| c * 0.55);
    let terrain = b.material(Kind::Terrain, terrain_color, Pattern::Foliage { shade });
    let pad = |side: bool| if side { 2.3 } else { 0.0 };
    let ground = Ground {
        road: (left - pad(parking[0]), right + pad(parking[1])),
        markings,
        asphalt,
        terrain,
        // Sidewalks cover it on urban sides.
        shoulder: b.rng.range(0.4, 1.5) as f32,
        gravel: b.tone([0.45, 0.42, 0.38], 0.1),
    };
    (lanes, ground)
}

/// Vehicles along one lane, nose to tail with random gaps.
fn traffic(b: &mut Builder, lane: &Lane) {
    // Lamps and plates stand 4 cm proud of the near end.
    let mut z = if lane.own {
        b.rng.range(7.0, 25.0)
    } else {
        b.rng.range(NEAREST + 0.1, 15.0)
    };
    while z < 110.0 {
        let kind = match b.rng.unit() {
            u if u < 0.6 => Kind::Car,
            u if u < 0.85 => Kind::Van,
            _ => Kind::Truck,
        };
        let x = lane.x + b.rng.range(-0.3, 0.3);
        z += objects::vehicle(b, kind, x, z, lane.oncoming) + b.rng.range(4.0, 35.0);
    }
}

/// Parked cars and vans along a parking lane centred on `x`.
fn parked(b: &mut Builder, x: f64) {
    let mut z = b.rng.range(NEAREST + 0.1, 10.0);
    while z < 80.0 {
        if b.rng.chance(0.75) {
            let kind = if b.rng.chance(0.8) {
                Kind::Car
            } else {
                Kind::Van
            };
            let (oncoming, x) = (b.rng.chance(0.3), x + b.rng.range(-0.15, 0.15));
            z += objects::vehicle(b, kind, x, z, oncoming);
        }
        z += b.rng.range(0.8, 6.0);
    }
}

/// Sidewalk, street furniture and a row of buildings beyond the road edge at `edge`.
fn urban_side(b: &mut Builder, side: Side, edge: f64) {
    let walk = b.rng.range(2.5, 5.0);
    let curb = b.rng.range(0.1, 0.18);
    let concrete = b.tone([0.62, 0.61, 0.58], 0.1);
    let pattern = if b.rng.chance(0.6) {
        let s = b.rng.range(0.3, 0.6) as f32;
        Pattern::Bricks {
            size: [s, s],
            joint: 0.015,
            mortar: concrete.map(|c| c * 0.6),
        }
    } else {
        Pattern::Grain {
            scale: [2.0; 2],
            amount: 0.25,
        }
    };
    let m = b.material(Kind::Sidewalk, concrete, pattern);
    b.cuboid([edge, edge + side * walk], [0.0, curb], [1.0, 260.0], m);

    let kerb = |b: &mut Builder| edge + side * b.rng.range(0.4, 0.8);
    if b.rng.chance(0.7) {
        let mut z = b.rng.range(4.0, 15.0);
        while z < 120.0 {
            let x = kerb(b);
            objects::street_lamp(b, x, z, -side);
            z += b.rng.range(15.0, 35.0);
        }
    }
    for _ in 0..b.rng.int(2, 4) {
        let (x, z) = (kerb(b), b.rng.range(6.0, 50.0));
        objects::sign_post(b, x, z);
    }
    if b.rng.chance(0.4) {
        let mut z = b.rng.range(5.0, 12.0);
        while z < 90.0 {
            let x = kerb(b);
            objects::tree(b, x, z, 0.6);
            z += b.rng.range(8.0, 16.0);
        }
    }
    for _ in 0..b.rng.int(2, 6) {
        let x = edge + side * b.rng.range(0.6, walk - 0.5);
        let z = b.rng.range(5.0, 45.0);
        objects::misc(b, x, z);
    }

    let setback = if b.rng.chance(0.5) {
        0.0
    } else {
        b.rng.range(1.0, 6.0)
    };
    let front = edge + side * (walk + setback);
    if setback > 2.0 && b.rng.chance(0.6) {
        let x = front - side * b.rng.range(0.6, 1.0);
        let z0 = b.rng.range(5.0, 30.0);
        let z1 = z0 + b.rng.range(8.0, 40.0);
        objects::hedge(b, x, [z0, z1]);
    }
    let end = b.rng.range(120.0, 220.0);
    let mut z = b.rng.range(1.0, 10.0);
    while z < end {
        let length = b.rng.range(6.0, 25.0);
        let depth = b.rng.range(8.0, 20.0);
        let height = b.rng.range(5.0, 22.0);
        objects::building(b, [front, front + side * depth], [z, z + length], height);
        z += length
            + if b.rng.chance(0.25) {
                b.rng.range(2.0, 12.0)
            } else {
                0.0
            };
    }
}

/// Guard rail, trees, bushes, poles and the odd farm building beyond a shoulder ending at `edge`.
fn rural_side(b: &mut Builder, side: Side, edge: f64) {
    if b.rng.chance(0.65) {
        let x = edge + side * b.rng.range(0.3, 0.9);
        let z0 = b.rng.range(1.0, 10.0);
        let z1 = b.rng.range(40.0, 150.0);
        objects::guard_rail(b, x, [z0, z1], side);
    }
    for _ in 0..b.rng.int(1, 3) {
        let (x, z) = (edge + side * b.rng.range(1.2, 2.5), b.rng.range(6.0, 50.0));
        objects::sign_post(b, x, z);
    }
    if b.rng.chance(0.5) {
        let mut z = b.rng.range(5.0, 30.0);
        while z < 160.0 {
            let x = edge + side * b.rng.range(2.5, 4.0);
            objects::utility_pole(b, x, z);
            z += b.rng.range(25.0, 45.0);
        }
    }
    let rows = b.rng.int(1, 3);
    for _ in 0..rows {
        let lateral = b.rng.range(3.5, 25.0);
        let mut z = b.rng.range(3.0, 25.0);
        while z < 160.0 {
            let x = edge + side * (lateral + b.rng.range(-1.5, 1.5));
            objects::tree(b, x, z, 1.0);
            z += b.rng.range(5.0, 18.0);
        }
    }
    for _ in 0..b.rng.int(3, 10) {
        let (x, z) = (edge + side * b.rng.range(2.5, 12.0), b.rng.range(5.0, 80.0));
        objects::bush(b, x, z);
    }
    if b.rng.chance(0.35) {
        let x = edge + side * b.rng.range(2.5, 6.0);
        let z0 = b.rng.range(5.0, 40.0);
        let z1 = z0 + b.rng.range(10.0, 50.0);
        objects::hedge(b, x, [z0, z1]);
    }
    for _ in 0..b.rng.int(1, 4) {
        let (x, z) = (edge + side * b.rng.range(1.5, 4.0), b.rng.range(5.0, 40.0));
        objects::misc(b, x, z);
    }
    if b.rng.chance(0.35) {
        let near = edge + side * b.rng.range(12.0, 35.0);
        let depth = b.rng.range(8.0, 15.0);
        let z = b.rng.range(15.0, 70.0);
        let length = b.rng.range(8.0, 20.0);
        let height = b.rng.range(4.0, 9.0);
        objects::building(b, [near, near + side * depth], [z, z + length], height);
    }
}

/// Traffic lights at a crossing ahead (in most scenes): on both kerbs, sometimes out over the
/// road, and sometimes again across the crossing.
fn junction(b: &mut Builder, ground: &Ground) {
    if !b.rng.chance(0.75) {
        return;
    }
    let near = b.rng.range(8.0, 35.0);
    let across = near + b.rng.range(12.0, 20.0);
    let rows = if b.rng.chance(0.5) {
        vec![near, across]
    } else {
        vec![near]
    };
    for z in rows {
        for (side, edge) in [(-1.0, ground.road.0), (1.0, ground.road.1)] {
            let x = edge + side * b.rng.range(0.5, 1.2);
            let reach = if b.rng.chance(0.6) {
                b.rng.range(2.5, 5.0)
            } else {
                0.0
            };
            let z = z + b.rng.range(-1.0, 1.0);
            objects::traffic_light(b, x, z, -side * reach);
        }
    }
}

/// What closes the view far ahead: a block, a forest edge, hills, or nothing.
fn backdrop(b: &mut Builder, urban: [bool; 2]) {
    let z = b.rng.range(90.0, 320.0);
    match b.rng.int(0, 3) {
        0 if urban[0] || urban[1] => {
            let mut x = -150.0;
            while x < 150.0 {
                let width = b.rng.range(10.0, 30.0);
                let height = b.rng.range(8.0, 30.0);
                let z0 = z + b.rng.range(0.0, 10.0);
                objects::building(b, [x, x + width], [z0, z0 + 15.0], height);
                x += width;
            }
        }
        0 | 1 => {
            let mut x = -160.0;
            while x < 160.0 {
                let r = b.rng.range(4.0, 9.0);
                let at = [x, b.rng.range(2.0, 6.0), z + b.rng.range(0.0, 15.0)];
                let radii = [r, r * b.rng.range(0.8, 1.4), r];
                objects::crown(b, at, radii);
                x += r * b.rng.range(0.9, 1.5);
            }
        }
        2 => {
            for _ in 0..b.rng.int(1, 3) {
                let radii = [
                    b.rng.range(60.0, 150.0),
                    b.rng.range(12.0, 40.0),
                    b.rng.range(40.0, 80.0),
                ];
                let at = [b.rng.range(-150.0, 150.0), -0.3 * radii[1], z + radii[2]];
                objects::hill(b, at, radii);
            }
        }
        _ => {}
    }
}
