//! The ground plane: the road with its lane markings, and terrain beyond its edges. It is
//! intersected analytically rather than rasterised as a primitive. [`RoadShape`] gives it a
//! grade and the road a bend, and carries everything built along the road with them.

use super::kind::Kind;
use super::texture::{Material, Rgb, Sample, albedo, band, fbm, lines, mix, scaled};
use super::vec3::{Rotation, Vec3, v3};

/// How the road lies under the cameras: their height above it, its grade (rise per metre
/// ahead: the ground plane is y = height − grade·z, camera y down) and its bend (the road's
/// centre line drifts sideways by bend·z², a curve of radius 1 / (2·bend)). Layouts are drawn
/// in road coordinates (x across, up, z ahead) and placed through [`RoadShape::place`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadShape {
    pub height: f64,
    pub grade: f64,
    pub bend: f64,
}

impl RoadShape {
    /// A flat, straight road under cameras `height` above it.
    pub fn flat(height: f64) -> RoadShape {
        RoadShape {
            height,
            grade: 0.0,
            bend: 0.0,
        }
    }

    /// Camera coordinates of road point (x, up, z).
    pub fn place(&self, x: f64, up: f64, z: f64) -> Vec3 {
        v3(x + self.bend * z * z, self.height - self.grade * z - up, z)
    }

    /// The road's frame at z ahead (its tangent and the plane's tilt), for a solid placed
    /// there; `None` on a flat, straight road.
    pub fn frame(&self, z: f64) -> Option<Rotation> {
        if self.grade == 0.0 && self.bend == 0.0 {
            return None;
        }
        let ahead = v3(2.0 * self.bend * z, -self.grade, 1.0).normalized();
        // Across the road in the plane; down is then the plane's inward normal.
        let right = (-self.normal()).cross(ahead).normalized();
        Some(Rotation::from_axes([right, ahead.cross(right), ahead]))
    }

    /// Lateral road coordinate of camera point `p` on the ground (where lane markings are).
    pub fn across(&self, p: Vec3) -> f64 {
        p.x - self.bend * p.z * p.z
    }

    /// Height of camera point `p` above the ground plane.
    pub fn up(&self, p: Vec3) -> f64 {
        self.height - self.grade * p.z - p.y
    }

    /// Z-depth where the ray with vertical slope `dy` (= (v − cy)/fy) meets the ground, if it
    /// does in front of the cameras.
    pub fn depth(&self, dy: f64) -> Option<f64> {
        let rate = dy + self.grade;
        (rate > 0.0).then(|| self.height / rate)
    }

    /// Outward unit normal of the ground plane.
    pub fn normal(&self) -> Vec3 {
        v3(0.0, -1.0, -self.grade).normalized()
    }
}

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
    pub shape: RoadShape,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_road_frame_keeps_placed_points_on_the_plane_and_the_lanes_on_the_bend() {
        let road = RoadShape {
            height: 1.6,
            grade: 0.05,
            bend: 1.0 / 800.0,
        };
        for z in [3.0, 40.0, 150.0] {
            let p = road.place(2.5, 0.0, z);
            assert!(road.up(p).abs() < 1e-12 && (road.across(p) - 2.5).abs() < 1e-12);
            assert!((road.up(road.place(2.5, 1.2, z)) - 1.2).abs() < 1e-12);
            // A ray to the placed ground point meets the plane at its depth.
            assert!((road.depth(p.y / p.z).unwrap() - z).abs() < 1e-9);
            // The frame is a rotation: orthonormal, right-handed, ahead along the road.
            let r = road.frame(z).unwrap();
            let [x, y, f] =
                [v3(1.0, 0.0, 0.0), v3(0.0, 1.0, 0.0), v3(0.0, 0.0, 1.0)].map(|a| r.apply(a));
            for (a, b) in [(x, y), (y, f), (f, x)] {
                assert!(a.dot(b).abs() < 1e-12 && (a.len() - 1.0).abs() < 1e-12);
            }
            assert!((x.cross(y) - f).len() < 1e-12);
            let tangent = road.place(2.5, 0.0, z + 1e-4) - road.place(2.5, 0.0, z - 1e-4);
            assert!((tangent.normalized() - f).len() < 1e-6);
            // The frame's down axis is the plane's inward normal.
            assert!((y + road.normal()).len() < 1e-12);
        }
        assert_eq!(RoadShape::flat(1.65).frame(10.0), None);
        assert_eq!(RoadShape::flat(1.65).depth(-0.01), None);
    }
}
