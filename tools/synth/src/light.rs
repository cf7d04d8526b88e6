//! Light and weather in the style of vKITTI2's variations, and the random lights of the
//! "things" scenes. Geometry never depends on them. Diffuse shading is view-independent
//! (Lambertian sun + hemispherical ambient, fog by z-depth), so the two cameras give one
//! surface point the same colour; only glossy materials' highlights differ between the views,
//! as on a real rig.

use super::random::Rng;
use super::texture::{Rgb, Sample, fbm, mix, scaled};
use super::vec3::{Vec3, v3};
use std::fmt;
use std::str::FromStr;

/// vKITTI2's light and weather variations (its camera-rotation variations are not rendered).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Variation {
    Clone,
    Morning,
    Sunset,
    Overcast,
    Fog,
    Rain,
}

impl Variation {
    pub const ALL: [Variation; 6] = [
        Variation::Clone,
        Variation::Morning,
        Variation::Sunset,
        Variation::Overcast,
        Variation::Fog,
        Variation::Rain,
    ];

    /// vKITTI2's folder name of the variation.
    pub fn name(self) -> &'static str {
        match self {
            Variation::Clone => "clone",
            Variation::Morning => "morning",
            Variation::Sunset => "sunset",
            Variation::Overcast => "overcast",
            Variation::Fog => "fog",
            Variation::Rain => "rain",
        }
    }
}

impl fmt::Display for Variation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Variation {
    type Err = String;

    fn from_str(s: &str) -> Result<Variation, String> {
        Variation::ALL
            .into_iter()
            .find(|v| v.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Variation::ALL.iter().map(|v| v.name()).collect();
                format!("unknown variation {s:?} (one of {})", names.join(", "))
            })
    }
}

/// Colour of standing water on a road in the rain.
const WATER: Rgb = [0.10, 0.11, 0.13];

/// Cloud noise (about ±0.5) along view direction `d`: on a plane high above, by direction
/// only, since clouds are at infinity for both cameras.
pub fn cloud_noise(d: Vec3, seed: u32) -> f32 {
    let d = d.normalized();
    let k = 1.0 / (d.y.abs().max(0.02) as f32);
    let f = 1e-3 * k * k;
    fbm(
        seed,
        &Sample {
            a: d.x as f32 * k,
            b: d.z as f32 * k,
            fa: f,
            fb: f,
        },
        [0.6; 2],
        3,
    )
}

/// Sharpness of the sun's highlight on glossy materials (Blinn–Phong exponent).
const SHININESS: i32 = 48;

/// Everything the shading of one variation needs.
#[derive(Debug, Clone)]
pub struct Light {
    /// Unit vector towards the sun (camera axes: y down).
    sun: [f32; 3],
    sun_color: Rgb,
    ambient: Rgb,
    zenith: Rgb,
    horizon: Rgb,
    clouds: f32,
    fog: Rgb,
    /// Extinction per metre of z-depth.
    fog_density: f32,
    /// 0 dry … 1 soaked: darker, puddled road.
    pub wet: f32,
    saturation: f32,
}

impl Light {
    /// The light of `variation` with the sun at `azimuth` (radians from the driving direction).
    pub fn new(variation: Variation, azimuth: f64) -> Light {
        let sun = |deg: f64| {
            let e = deg.to_radians();
            [e.cos() * azimuth.sin(), -e.sin(), e.cos() * azimuth.cos()].map(|c| c as f32)
        };
        let clear = Light {
            sun: sun(50.0),
            sun_color: [0.78, 0.75, 0.68],
            ambient: [0.40, 0.43, 0.48],
            zenith: [0.30, 0.52, 0.86],
            horizon: [0.72, 0.82, 0.94],
            clouds: 0.25,
            fog: [0.0; 3],
            fog_density: 0.0,
            wet: 0.0,
            saturation: 1.0,
        };
        let overcast = Light {
            sun: sun(45.0),
            sun_color: [0.16, 0.16, 0.17],
            ambient: [0.64, 0.64, 0.66],
            zenith: [0.62, 0.64, 0.68],
            horizon: [0.78, 0.79, 0.80],
            clouds: 0.9,
            ..clear
        };
        match variation {
            Variation::Clone => clear,
            Variation::Morning => Light {
                sun: sun(16.0),
                sun_color: [0.82, 0.68, 0.50],
                ambient: [0.36, 0.39, 0.47],
                zenith: [0.42, 0.58, 0.86],
                horizon: [0.96, 0.84, 0.68],
                ..clear
            },
            Variation::Sunset => Light {
                sun: sun(5.0),
                sun_color: [0.85, 0.50, 0.24],
                ambient: [0.30, 0.26, 0.32],
                zenith: [0.28, 0.32, 0.58],
                horizon: [1.0, 0.58, 0.32],
                clouds: 0.4,
                ..clear
            },
            Variation::Overcast => overcast,
            Variation::Fog => Light {
                fog: [0.74, 0.75, 0.77],
                fog_density: 0.022,
                clouds: 0.0,
                ..overcast
            },
            Variation::Rain => Light {
                sun_color: [0.08, 0.08, 0.09],
                ambient: [0.42, 0.43, 0.46],
                zenith: [0.40, 0.42, 0.45],
                horizon: [0.55, 0.56, 0.58],
                fog: [0.50, 0.51, 0.53],
                fog_density: 0.006,
                wet: 1.0,
                saturation: 0.65,
                ..overcast
            },
        }
    }

    /// A random light of a "things" scene from `rng`: the sun anywhere in front of or above
    /// the scene, tinted, and a tinted ambient, no fog.
    pub fn random(rng: &mut Rng) -> Light {
        let (azimuth, elevation) = (rng.range(-2.4, 2.4), rng.range(0.15, 1.4));
        let tone = |rng: &mut Rng, lo: f64, hi: f64| {
            let base = rng.range(lo, hi);
            [0; 3].map(|_| (base * rng.range(0.85, 1.15)) as f32)
        };
        let sun_color = tone(rng, 0.6, 1.1);
        let ambient = tone(rng, 0.65, 1.05);
        Light {
            // Towards the sun; camera axes (y down), so the sun stands behind the cameras
            // for |azimuth| < π/2.
            sun: [
                elevation.cos() * azimuth.sin(),
                -elevation.sin(),
                -elevation.cos() * azimuth.cos(),
            ]
            .map(|c| c as f32),
            sun_color,
            ambient,
            ..Light::new(Variation::Clone, 0.0)
        }
    }

    /// Unit vector towards the sun, camera axes.
    pub fn sun(&self) -> Vec3 {
        let [x, y, z] = self.sun.map(f64::from);
        v3(x, y, z)
    }

    /// Light reaching a surface with outward normal `n`, times its albedo; a road point that
    /// can hold water (`puddle`) darkens and pools in the rain. `sunlit` is false where
    /// something casts a shadow on the point.
    pub fn surface(&self, albedo: Rgb, n: [f32; 3], puddle: Option<f32>, sunlit: bool) -> Rgb {
        let albedo = match puddle {
            Some(p) if self.wet > 0.0 => mix(
                scaled(albedo, 1.0 - 0.35 * self.wet),
                WATER,
                0.6 * self.wet * p,
            ),
            _ => albedo,
        };
        let direct = if sunlit {
            (n[0] * self.sun[0] + n[1] * self.sun[1] + n[2] * self.sun[2]).max(0.0)
        } else {
            0.0
        };
        // More sky light on faces that look up (−y).
        let sky = 0.75 - 0.25 * n[1];
        let wet = 1.0 - 0.15 * self.wet;
        std::array::from_fn(|c| {
            albedo[c] * (self.ambient[c] * sky + self.sun_color[c] * direct) * wet
        })
    }

    /// The sun's highlight on a sunlit surface of `gloss` with normal `n`, seen along the
    /// unit direction `view` (from the camera): Blinn–Phong, so it moves with the viewpoint.
    pub fn highlight(&self, n: [f32; 3], view: [f32; 3], gloss: f32) -> Rgb {
        let h: [f32; 3] = std::array::from_fn(|c| self.sun[c] - view[c]);
        let len = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt().max(1e-12);
        let cos = ((n[0] * h[0] + n[1] * h[1] + n[2] * h[2]) / len).max(0.0);
        scaled(self.sun_color, gloss * cos.powi(SHININESS))
    }

    /// The sky along a view direction: a gradient, and clouds where the direction's
    /// [`cloud_noise`] exceeds this light's clear share.
    pub fn sky(&self, d: Vec3, cloud_noise: f32) -> Rgb {
        let up = (-d.normalized().y).max(0.0) as f32;
        let base = mix(self.horizon, self.zenith, up.sqrt());
        let cover = ((cloud_noise + 0.5 - (1.0 - self.clouds)) * 2.5).clamp(0.0, 1.0);
        mix(
            base,
            scaled(self.horizon, 1.05),
            cover * (1.0 - 0.6 * (1.0 - up)),
        )
    }

    /// Weather over a shaded colour seen at z-depth `z` (infinite for sky), as 8-bit RGB.
    pub fn finish(&self, c: Rgb, z: f64) -> [u8; 3] {
        let mut c = c;
        if self.saturation != 1.0 {
            let grey = (c[0] + c[1] + c[2]) / 3.0;
            c = c.map(|v| grey + (v - grey) * self.saturation);
        }
        if self.fog_density > 0.0 {
            c = mix(c, self.fog, 1.0 - (-(z as f32) * self.fog_density).exp());
        }
        // Rounded; the cast saturates at 0 and 255.
        c.map(|v| (v * 255.0 + 0.5) as u8)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back() {
        for v in Variation::ALL {
            assert_eq!(v.name().parse::<Variation>(), Ok(v));
        }
        assert!(
            "15-deg-left"
                .parse::<Variation>()
                .unwrap_err()
                .contains("clone, morning")
        );
    }

    #[test]
    fn fog_hides_distance_and_sun_lights_faces_it() {
        let fog = Light::new(Variation::Fog, 0.0);
        assert_eq!(
            fog.finish([0.1; 3], f64::INFINITY),
            fog.finish(fog.fog, 0.0)
        );
        let noon = Light::new(Variation::Clone, 0.0);
        let up = noon.surface([0.5; 3], [0.0, -1.0, 0.0], None, true);
        let down = noon.surface([0.5; 3], [0.0, 1.0, 0.0], None, true);
        assert!(up[0] > 2.0 * down[0]);
        // Rain darkens roads, most where water stands; other surfaces keep their albedo.
        let rain = Light::new(Variation::Rain, 0.0);
        let road = |p| rain.surface([0.5; 3], [0.0, -1.0, 0.0], Some(p), true)[0];
        assert!(
            road(1.0) < road(0.0)
                && road(0.0) < rain.surface([0.5; 3], [0.0, -1.0, 0.0], None, true)[0]
        );
        assert_eq!(
            noon.surface([0.5; 3], [0.0, -1.0, 0.0], Some(1.0), true),
            up
        );
        // A shadow leaves the ambient only.
        let shadowed = noon.surface([0.5; 3], [0.0, -1.0, 0.0], None, false);
        assert!(shadowed[0] > 0.0 && shadowed[0] < 0.6 * up[0]);
    }

    #[test]
    fn highlights_peak_at_the_mirror_direction_and_move_with_the_view() {
        let light = Light::random(&mut Rng::new(3, 0));
        let s = light.sun;
        // The normal halfway between the sun and the camera reflects the sun into the camera.
        let view = [0.0, 0.0, 1.0];
        let h = [s[0], s[1], s[2] - 1.0];
        let len = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
        let n = h.map(|c| c / len);
        let peak = light.highlight(n, view, 1.0);
        assert!((peak[0] - light.sun_color[0]).abs() < 1e-5);
        let aside = light.highlight(n, [0.5, 0.0, 0.866], 1.0);
        assert!(aside[0] < 0.5 * peak[0]);
        assert_eq!(light.highlight(n, view, 0.0), [0.0; 3]);
    }
}
