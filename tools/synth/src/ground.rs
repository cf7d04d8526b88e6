//! The ground plane (y = camera height): the road with its lane markings, and terrain beyond
//! its edges. It is intersected analytically rather than rasterised as a primitive.

use super::kind::Kind;
use super::texture::{Material, Rgb, Sample, albedo, band, fbm, lines, mix, scaled};

/// The plane ends here (m of z-depth); beyond it the rays see sky, as vKITTI2's far cap does.
pub const GROUND_FAR: f64 = 600.0;

/// A painted line along the road.
#[derive(Debug, Clone, Copy)]
pub struct Marking {
    /// Lateral position of its centre (m).
    pub x: f32,
    pub width: f32,
    /// Dashes of `dash.1` metres every `dash.0` metres; solid if `None`.
    pub dash: Option<(f32, f32)>,
}

#[derive(Debug, Clone)]
pub struct Ground {
    /// Lateral extent of the road surface (m).
    pub road: (f64, f64),
    pub markings: Vec<Marking>,
    pub asphalt: Material,
    pub terrain: Material,
    /// Width of the gravel shoulder beyond each road edge (m).
    pub shoulder: f32,
    pub gravel: Rgb,
}

const PAINT: Rgb = [0.86, 0.86, 0.82];

impl Ground {
    /// The class of the ground at lateral position `x`.
    pub fn kind(&self, x: f64) -> Kind {
        if x >= self.road.0 && x <= self.road.1 {
            Kind::Road
        } else {
            Kind::Terrain
        }
    }

    /// Dry albedo at ground point (x, z); `s` holds the same point as texture coordinates
    /// (a = x, b = z) with its footprint.
    pub fn albedo(&self, x: f64, s: &Sample) -> Rgb {
        if self.kind(x) == Kind::Terrain {
            let edge = (x - self.road.0).abs().min((x - self.road.1).abs()) as f32;
            let grass = albedo(&self.terrain, s);
            let cover = band(edge, 0.0, self.shoulder, s.fa);
            if cover == 0.0 {
                return grass;
            }
            let grit = 1.0 + 0.5 * fbm(self.terrain.seed ^ 7, s, [10.0; 2], 2);
            return mix(grass, scaled(self.gravel, grit), cover);
        }
        // Low-frequency repairs and wear under the fine asphalt grain.
        let patches = 1.0 + 0.5 * fbm(self.asphalt.seed ^ 1, s, [0.3, 0.05], 2);
        let mut c = scaled(albedo(&self.asphalt, s), patches);
        for m in &self.markings {
            let across = band(s.a, m.x - 0.5 * m.width, m.x + 0.5 * m.width, s.fa);
            let cover = match m.dash {
                // Dashes centred on multiples of the period.
                Some((period, length)) => across * lines(s.b, period, length, s.fb),
                None => across,
            };
            if cover > 0.0 {
                c = mix(c, PAINT, cover * 0.9);
            }
        }
        c
    }

    /// How much standing water the road holds at this point when it rains (0 … 1, from
    /// shallow dips in the surface); `None` off the road.
    pub fn puddle(&self, x: f64, s: &Sample) -> Option<f32> {
        let dip = fbm(self.asphalt.seed ^ 2, s, [0.5, 0.15], 3);
        (self.kind(x) == Kind::Road).then(|| ((dip + 0.1) * 6.0).clamp(0.0, 1.0))
    }
}
