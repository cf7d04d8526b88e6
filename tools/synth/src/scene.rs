//! One random street scene: the road, both roadsides and what stands on them, all drawn from
//! one random stream so that (seed, frame) fixes the geometry for every light variation.
//!
//! Layout coordinates are "ground" ones: x right, up above the road, z forward (m); the
//! builder turns them into camera coordinates (y down, road at y = camera height).

use super::builder::Builder;
use super::ground::{Ground, Marking, RoadShape};
use super::kind::Kind;
use super::light::Light;
use super::objects;
use super::primitives::{Posed, Shape};
use super::random::Rng;
use super::rig::Rig;
use super::roadside;
use super::texture::{Material, Pattern};
use std::f64::consts::PI;

/// Nothing is placed nearer to the cameras than this z (m): disparities stay below 130 px at
/// the default rig, well inside KITTI's 16-bit encoding (< 256 px).
pub const NEAREST: f64 = 3.0;

/// A solid and what it is made of.
#[derive(Debug, Clone, Copy)]
pub struct Prim {
    pub shape: Posed,
    pub material: Material,
}

impl Prim {
    /// An unturned solid (every street primitive is axis-aligned).
    pub fn new(shape: Shape, material: Material) -> Prim {
        Prim {
            shape: Posed {
                shape,
                rotation: None,
            },
            material,
        }
    }
}

pub struct Scene {
    /// The road plane; a "things" scene floats in front of its backdrop without one.
    pub ground: Option<Ground>,
    /// Sorted by their nearest z-depth, so that near solids fill the z-buffer first.
    pub prims: Vec<Prim>,
    pub sun_azimuth: f64,
    pub sky_seed: u32,
    /// The scene's own light, which replaces the vKITTI2 variations' (the "things" scenes).
    pub light: Option<Light>,
    /// Whether solids cast shadows (a shadow ray per sunlit pixel).
    pub shadows: bool,
}

/// A driving lane: centre and whether its traffic comes towards the camera.
struct Lane {
    x: f64,
    oncoming: bool,
    own: bool,
}

impl Scene {
    /// The scene of frame `index` under `seed`.
    pub fn generate(rig: &Rig, seed: u64, index: u32) -> Scene {
        let mut rng = Rng::new(seed, index);
        let shape = road_shape(&mut rng, rig.camera_height);
        let mut b = Builder::new(rng, shape);
        let sun_azimuth = b.rng.range(-PI, PI);
        let sky_seed = b.rng.seed32();
        let urban = [b.rng.chance(0.55), b.rng.chance(0.55)];
        let parking = [urban[0] && b.rng.chance(0.5), urban[1] && b.rng.chance(0.5)];
        let (lanes, ground) = road(&mut b, rig.baseline, parking, shape);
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
                roadside::urban_side(&mut b, side, edge);
            } else {
                roadside::rural_side(&mut b, side, edge + side * ground.shoulder as f64);
            }
        }
        roadside::junction(&mut b, &ground);
        roadside::backdrop(&mut b, urban);
        let mut prims = b.into_prims();
        prims.sort_by(|p, q| p.shape.bounds().0.z.total_cmp(&q.shape.bounds().0.z));
        Scene {
            ground: Some(ground),
            prims,
            sun_azimuth,
            sky_seed,
            light: None,
            shadows: true,
        }
    }
}

/// The road under the rig: cameras within ±10 % of `height` above it (a rig's load and
/// suspension), level or on a grade of up to ±6 %, straight or on a curve of 250 m to 2 km
/// radius either way.
fn road_shape(rng: &mut Rng, height: f64) -> RoadShape {
    let height = height * rng.range(0.9, 1.1);
    let grade = if rng.chance(0.4) {
        0.0
    } else {
        rng.range(-0.06, 0.06)
    };
    let bend = if rng.chance(0.4) {
        0.0
    } else {
        let radius = rng.range(250.0, 2000.0);
        (if rng.chance(0.5) { 0.5 } else { -0.5 }) / radius
    };
    RoadShape {
        height,
        grade,
        bend,
    }
}

/// Lanes, markings and surfaces of the road, with the rig's centre in one of its own lanes.
fn road(
    b: &mut Builder,
    baseline: f64,
    parking: [bool; 2],
    shape: RoadShape,
) -> (Vec<Lane>, Ground) {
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
        shape,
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
