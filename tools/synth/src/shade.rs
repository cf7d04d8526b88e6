//! Shading: the textured surface behind every pixel, then its colour under a light.
//!
//! The surface pass (textures, the costly part) does not depend on the light, so one frame
//! under several variations can evaluate it once per camera and keep it; a single variation
//! streams it straight into the shading instead.

use super::light::{Light, cloud_noise};
use super::render::{GROUND, Hits, SKY, ray_of};
use super::rig::Rig;
use super::scene::Scene;
use super::shadow::Casters;
use super::texture::{Rgb, Sample, albedo};
use super::vec3::{Vec3, v3};
use image::{Rgb as Pixel, RgbImage};

/// What a pixel sees, before light.
#[derive(Debug, Clone, Copy)]
pub enum Surface {
    Sky {
        cloud: f32,
    },
    Solid {
        albedo: Rgb,
        normal: [f32; 3],
        /// Road points: how much water they hold in the rain.
        puddle: Option<f32>,
        emissive: bool,
        gloss: f32,
    },
}

/// The surfaces of one camera's pixels, in pixel order; puddles only if some light is `wet`.
pub fn surfaces<'a>(
    scene: &'a Scene,
    rig: &'a Rig,
    hits: &'a Hits,
    wet: bool,
) -> impl Iterator<Item = Surface> + 'a {
    let o = rig.origin(hits.cam);
    (0..hits.id.len()).map(move |k| {
        let (d, t) = (ray_of(rig, k), hits.depth[k]);
        let p = o + d * t;
        match (hits.id[k], &scene.ground) {
            (GROUND, Some(g)) => {
                let n = g.shape.normal();
                let x = g.shape.across(p);
                let s = Sample {
                    a: x as f32,
                    ..sample(rig, scene, p, n, d, t)
                };
                Surface::Solid {
                    albedo: g.albedo(x, &s),
                    normal: [n.x as f32, n.y as f32, n.z as f32],
                    puddle: if wet { g.puddle(x, &s) } else { None },
                    emissive: false,
                    gloss: 0.0,
                }
            }
            // `trace` gives no pixel to a missing ground.
            (SKY | GROUND, _) => Surface::Sky {
                cloud: cloud_noise(d, scene.sky_seed),
            },
            (i, _) => {
                let prim = &scene.prims[i as usize - 1];
                let n = prim.shape.normal(p);
                Surface::Solid {
                    albedo: albedo(&prim.material, &sample(rig, scene, p, n, d, t)),
                    normal: [n.x as f32, n.y as f32, n.z as f32],
                    puddle: None,
                    emissive: prim.material.emissive,
                    gloss: prim.material.gloss,
                }
            }
        }
    })
}

/// The colour image of one camera under `light`, from its surfaces in pixel order. Where the
/// scene casts shadows, each sunlit point first asks whether a solid stands between it and
/// the sun.
pub fn shade(
    scene: &Scene,
    rig: &Rig,
    hits: &Hits,
    surfaces: impl Iterator<Item = Surface>,
    light: &Light,
) -> RgbImage {
    let mut img = RgbImage::new(rig.width, rig.height);
    let o = rig.origin(hits.cam);
    let sun = light.sun();
    let casters = scene.shadows.then(|| Casters::new(&scene.prims, sun));
    for (k, (px, surface)) in img.pixels_mut().zip(surfaces).enumerate() {
        let rgb = match surface {
            Surface::Sky { cloud } => light.sky(ray_of(rig, k), cloud),
            Surface::Solid {
                albedo,
                emissive: true,
                ..
            } => albedo,
            Surface::Solid {
                albedo,
                normal,
                puddle,
                gloss,
                ..
            } => {
                let d = ray_of(rig, k);
                let n = v3(normal[0].into(), normal[1].into(), normal[2].into());
                let facing = n.dot(sun) > 0.0;
                let sunlit = facing
                    && !casters
                        .as_ref()
                        .is_some_and(|c| c.shadowed(o + d * hits.depth[k], n));
                let c = light.surface(albedo, normal, puddle, sunlit);
                if sunlit && gloss > 0.0 {
                    let view = d.normalized();
                    let h =
                        light.highlight(normal, [view.x, view.y, view.z].map(|v| v as f32), gloss);
                    [c[0] + h[0], c[1] + h[1], c[2] + h[2]]
                } else {
                    c
                }
            }
        };
        *px = Pixel(light.finish(rgb, hits.depth[k]));
    }
    img
}

/// Texture coordinates of surface point `p` (normal `n`, seen along `d` at depth `t`) and the
/// pixel's footprint along them: the extent of the parallelogram that a one-pixel step in u and
/// in v sweeps on the tangent plane. Coordinates are picked by the normal's main axis, so they
/// are a property of the point, not of the view; b runs upwards on walls, from the ground.
fn sample(rig: &Rig, scene: &Scene, p: Vec3, n: Vec3, d: Vec3, t: f64) -> Sample {
    let nd = n.dot(d).min(-1e-6);
    let du = v3(t / rig.fx, 0.0, 0.0) - d * (t * n.x / rig.fx / nd);
    let dv = v3(0.0, t / rig.fy, 0.0) - d * (t * n.y / rig.fy / nd);
    let extent = |f: fn(Vec3) -> f64| (f(du).abs() + f(dv).abs()) as f32;
    let (ex, ey, ez) = (extent(|v| v.x), extent(|v| v.y), extent(|v| v.z));
    let up = match &scene.ground {
        Some(g) => g.shape.up(p),
        None => rig.camera_height - p.y,
    } as f32;
    let (ax, ay, az) = (n.x.abs(), n.y.abs(), n.z.abs());
    if ay >= ax && ay >= az {
        Sample {
            a: p.x as f32,
            b: p.z as f32,
            fa: ex,
            fb: ez,
        }
    } else if ax >= az {
        Sample {
            a: p.z as f32,
            b: up,
            fa: ez,
            fb: ey,
        }
    } else {
        Sample {
            a: p.x as f32,
            b: up,
            fa: ex,
            fb: ey,
        }
    }
}
