//! "Things" scenes in the manner of FlyingThings3D: random solids at random poses, sizes and
//! depths floating in front of a textured backdrop, for learning to match before learning
//! streets. Nothing here is a street; every pixel is [`Kind::Unlabeled`].
//!
//! Depths are drawn as disparities at the rig's own focal length and baseline, so a scene at
//! any image size covers the same range of pixel disparities: from the backdrop's fraction of
//! a pixel to `max_disparity` at the nearest point of the nearest solid. Each solid's size is
//! drawn as a share of the image at its depth, so near and far solids look alike on screen,
//! and its textures are scaled to its size: detail at every depth, down to the pixel, where
//! the box filter of [`super::texture`] fades it.

use super::kind::Kind;
use super::light::Light;
use super::primitives::{Axis, PRISM_CORNERS, Posed, Shape};
use super::random::Rng;
use super::rig::Rig;
use super::scene::{Prim, Scene};
use super::texture::{Material, Pattern, Rgb};
use super::vec3::{Rotation, Vec3, v3};
use std::f64::consts::TAU;

/// Salt of the things' random stream: a seed's things scenes are not its street scenes.
const SALT: u64 = 0x7468_696e_6773;

/// What the things scenes draw from; `Default` is what `s3m synth --kind things` uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThingsConfig {
    /// Disparity (px) of the nearest point any solid may reach.
    pub max_disparity: f64,
    /// Number of solids in front of the backdrop, inclusive range.
    pub solids: (u32, u32),
}

impl Default for ThingsConfig {
    fn default() -> ThingsConfig {
        ThingsConfig {
            // Beyond the 192 px the loss counts, within KITTI's 16-bit encoding (< 256 px).
            max_disparity: 240.0,
            solids: (10, 28),
        }
    }
}

impl Scene {
    /// The things scene of frame `index` under `seed`.
    pub fn things(rig: &Rig, cfg: &ThingsConfig, seed: u64, index: u32) -> Scene {
        let mut rng = Rng::new(seed ^ SALT, index);
        let light = Light::random(&mut rng);
        let fb = rig.fx * rig.baseline;
        let mut prims = backdrop(rig, &mut rng);
        let n = rng.int(cfg.solids.0, cfg.solids.1.max(cfg.solids.0));
        for _ in 0..n {
            // Nearest-point disparities skewed towards the far, as FlyingThings3D's are.
            let d = 1.5 + (cfg.max_disparity - 1.5).max(0.0) * rng.unit().powi(2);
            let near = fb / d;
            let share = rng.range(0.04, 0.4);
            let radius = 0.5 * share * rig.width as f64 * near / rig.fx;
            let z = near + radius;
            // Anywhere over the image and a margin beyond it.
            let (u, v) = (
                rng.range(-0.1, 1.1) * rig.width as f64,
                rng.range(-0.1, 1.1) * rig.height as f64,
            );
            let centre = v3((u - rig.cx) / rig.fx * z, (v - rig.cy) / rig.fy * z, z);
            let material = material(&mut rng, radius);
            prims.push(Prim {
                shape: Posed {
                    shape: solid(&mut rng, centre, radius),
                    rotation: Some(rotation(&mut rng)),
                },
                material,
            });
        }
        prims.sort_by(|p, q| p.shape.bounds().0.z.total_cmp(&q.shape.bounds().0.z));
        Scene {
            ground: None,
            prims,
            sun_azimuth: 0.0,
            sky_seed: rng.seed32(),
            light: Some(light),
            shadows: true,
        }
    }
}

/// A back wall square to the view that fills both cameras' pictures, at 0.5 to 6 px of
/// disparity, and a few large tilted plates in front of it.
fn backdrop(rig: &Rig, rng: &mut Rng) -> Vec<Prim> {
    let fb = rig.fx * rig.baseline;
    let z = fb / rng.range(0.5, 6.0);
    let (w, h) = (rig.width as f64, rig.height as f64);
    // The frustum's extent at z, a tenth wider, and the right camera's baseline.
    let x = |u: f64| (u - rig.cx) / rig.fx * z * 1.1;
    let y = |v: f64| (v - rig.cy) / rig.fy * z * 1.1;
    let wall = Shape::Cuboid {
        min: v3(x(0.0) - 1.0, y(0.0) - 1.0, z),
        max: v3(x(w) + rig.baseline + 1.0, y(h) + 1.0, z * 1.05),
    };
    let size = (x(w) - x(0.0)).max(y(h) - y(0.0));
    let mut prims = vec![Prim::new(wall, material(rng, 0.3 * size))];
    for _ in 0..rng.int(2, 5) {
        let pz = z * rng.range(0.3, 0.9);
        let half = 0.5 * size * pz / z * rng.range(0.3, 0.8);
        let centre = v3(
            rng.range(x(0.0), x(w)) * pz / z,
            rng.range(y(0.0), y(h)) * pz / z,
            pz,
        );
        let plate = Shape::Cuboid {
            min: centre - v3(half, half * rng.range(0.4, 1.0), 0.01 * half),
            max: centre + v3(half, half * rng.range(0.4, 1.0), 0.01 * half),
        };
        // Tilted up to 60° about a random axis in the picture plane: slanted planes.
        let angle = rng.range(-1.05, 1.05);
        let axis = rng.range(0.0, TAU);
        let (s, c) = ((0.5 * angle).sin(), (0.5 * angle).cos());
        let rotation = Rotation::from_quaternion([c, s * axis.cos(), s * axis.sin(), 0.0]);
        prims.push(Prim {
            shape: Posed {
                shape: plate,
                rotation: Some(rotation),
            },
            material: material(rng, half),
        });
    }
    prims
}

/// A uniformly random rotation (Shoemake's three-uniform quaternion).
fn rotation(rng: &mut Rng) -> Rotation {
    let (u1, u2, u3) = (rng.unit(), rng.range(0.0, TAU), rng.range(0.0, TAU));
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    Rotation::from_quaternion([a * u2.sin(), a * u2.cos(), b * u3.sin(), b * u3.cos()])
}

/// A random solid centred on `c` whose every point lies within `r` of it.
fn solid(rng: &mut Rng, c: Vec3, r: f64) -> Shape {
    // A box of half-sides drawn from `sides` (shares of r), shrunk to fit within r.
    let cuboid = |rng: &mut Rng, sides: [(f64, f64); 3]| {
        let [x, y, z] = sides.map(|(lo, hi)| r * rng.range(lo, hi));
        let e = v3(x, y, z);
        let e = e * (r / e.len().max(r));
        Shape::Cuboid {
            min: c - e,
            max: c + e,
        }
    };
    match rng.int(0, 7) {
        0 => cuboid(rng, [(0.2, 0.7); 3]),
        1 => {
            let (radius, half) = (r * rng.range(0.2, 0.6), r * rng.range(0.2, 0.7));
            let k = r / (radius * radius + half * half).sqrt();
            Shape::Cylinder {
                axis: Axis::Z,
                center: c,
                radius: radius * k.min(1.0),
                half: half * k.min(1.0),
            }
        }
        2 => Shape::Ellipsoid {
            center: c,
            radii: v3(
                r * rng.range(0.3, 1.0),
                r * rng.range(0.3, 1.0),
                r * rng.range(0.3, 1.0),
            ),
        },
        3 => {
            let minor = r * rng.range(0.08, 0.35);
            Shape::Torus {
                center: c,
                major: r - minor,
                minor,
            }
        }
        4 | 5 => {
            // An extrusion of a random convex polygon: corners at sorted random angles.
            let n = rng.int(3, PRISM_CORNERS as u32) as usize;
            let mut angles = [0.0; PRISM_CORNERS];
            for a in &mut angles[..n] {
                *a = rng.range(0.0, TAU);
            }
            angles[..n].sort_by(f64::total_cmp);
            let (half, reach) = (r * rng.range(0.1, 0.6), r * rng.range(0.5, 0.95));
            let reach = reach.min((r * r - half * half).max(0.0).sqrt());
            let mut corners = [[0.0; 2]; PRISM_CORNERS];
            for (k, a) in corners.iter_mut().zip(&angles[..n]) {
                *k = [reach * a.cos(), reach * a.sin()];
            }
            Shape::Prism {
                center: c,
                corners,
                n,
                half,
            }
        }
        // Thin poles,
        6 => Shape::Cylinder {
            axis: Axis::Z,
            center: c,
            radius: r * rng.range(0.02, 0.08),
            half: r * 0.99,
        },
        // and thin plates.
        _ => cuboid(rng, [(0.3, 0.7), (0.3, 0.7), (0.01, 0.05)]),
    }
}

/// A random material for a solid of size `r` (m): textures scaled to it, some untextured,
/// some glossy.
fn material(rng: &mut Rng, r: f64) -> Material {
    let r = r.max(1e-3) as f32;
    let color = random_color(rng);
    let other = random_color(rng);
    let f = |rng: &mut Rng, lo: f64, hi: f64| rng.range(lo, hi) as f32;
    let pattern = match rng.int(0, 19) {
        0..=6 => Pattern::Natural {
            scale: f(rng, 1.0, 8.0) / r,
            amount: f(rng, 0.3, 0.9),
            tint: other,
        },
        7 | 8 => Pattern::Checks {
            size: r * f(rng, 0.03, 0.3),
            dark: other,
        },
        9 | 10 => Pattern::Stripes {
            period: r * f(rng, 0.03, 0.3),
            width: r * f(rng, 0.01, 0.1),
            dark: other,
        },
        11 | 12 => Pattern::Blobs {
            scale: f(rng, 1.0, 6.0) / r,
            other,
        },
        13 | 14 => Pattern::Marks {
            line: r * f(rng, 0.04, 0.2),
            ink: other,
        },
        15 => Pattern::Grain {
            scale: [f(rng, 4.0, 30.0) / r; 2],
            amount: f(rng, 0.2, 0.6),
        },
        16 => Pattern::Bricks {
            size: [r * f(rng, 0.1, 0.3), r * f(rng, 0.04, 0.12)],
            joint: r * 0.01,
            mortar: other,
        },
        // Untextured: what matching must learn to fill in.
        _ => Pattern::Flat,
    };
    let mut m = Material::new(Kind::Unlabeled, color, pattern, rng.seed32());
    if rng.chance(0.35) {
        m.gloss = rng.range(0.2, 0.9) as f32;
    }
    m
}

/// A colour of random hue, saturation and brightness.
fn random_color(rng: &mut Rng) -> Rgb {
    let (hue, sat, val) = (
        rng.range(0.0, 6.0),
        rng.unit().powf(0.7),
        rng.range(0.08, 0.9),
    );
    let x = 1.0 - ((hue % 2.0) - 1.0).abs();
    let (r, g, b) = match hue as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    [r, g, b].map(|c| (val * (1.0 - sat + sat * c)) as f32)
}
