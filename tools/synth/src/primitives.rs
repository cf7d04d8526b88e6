//! Solid primitives and their ray intersections. All are axis-aligned, which keeps the tests
//! cheap and is all a street scene needs; [`Posed`] turns any of them for the "things"
//! scenes. Cameras are always outside every solid.

use super::vec3::{Rotation, Vec3, v3};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    X,
    Y,
    Z,
}

#[derive(Debug, Clone, Copy)]
pub enum Shape {
    Cuboid {
        min: Vec3,
        max: Vec3,
    },
    /// A round cylinder along `axis` through `center`, capped at ±`half` from it.
    Cylinder {
        axis: Axis,
        center: Vec3,
        radius: f64,
        half: f64,
    },
    Ellipsoid {
        center: Vec3,
        radii: Vec3,
    },
    /// A ring around the z axis through `center`: tube of radius `minor` around a circle of
    /// radius `major`.
    Torus {
        center: Vec3,
        major: f64,
        minor: f64,
    },
    /// A convex polygon (its first `n` corners, counter-clockwise in x-y, relative to `center`)
    /// extruded along z to ±`half`.
    Prism {
        center: Vec3,
        corners: [[f64; 2]; PRISM_CORNERS],
        n: usize,
        half: f64,
    },
}

/// Most corners of a [`Shape::Prism`].
pub const PRISM_CORNERS: usize = 8;

/// Rays with a smaller parameter (z-depth) start inside the cameras' housing.
pub const NEAR: f64 = 0.05;

impl Shape {
    /// Corners of the axis-aligned box that holds the solid.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        match *self {
            Shape::Cuboid { min, max } => (min, max),
            Shape::Cylinder {
                axis,
                center,
                radius,
                half,
            } => {
                let e = along(axis, half, radius, radius);
                (center - e, center + e)
            }
            Shape::Ellipsoid { center, radii } => (center - radii, center + radii),
            Shape::Torus {
                center,
                major,
                minor,
            } => {
                let e = v3(major + minor, major + minor, minor);
                (center - e, center + e)
            }
            Shape::Prism {
                center,
                corners,
                n,
                half,
            } => {
                let (mut lo, mut hi) = (v3(0.0, 0.0, -half), v3(0.0, 0.0, half));
                for c in &corners[..n.min(PRISM_CORNERS)] {
                    (lo.x, lo.y) = (lo.x.min(c[0]), lo.y.min(c[1]));
                    (hi.x, hi.y) = (hi.x.max(c[0]), hi.y.max(c[1]));
                }
                (center + lo, center + hi)
            }
        }
    }

    /// Ray parameter of the first entry into the solid beyond `near`, if any.
    pub fn hit_beyond(&self, o: Vec3, d: Vec3, near: f64) -> Option<f64> {
        let t = match *self {
            Shape::Cuboid { min, max } => slabs(o, d, min, max)?,
            Shape::Cylinder {
                axis,
                center,
                radius,
                half,
            } => cylinder(axis, o - center, d, radius, half)?,
            Shape::Ellipsoid { center, radii } => {
                let q = (o - center).per_axis(inv(radii));
                let e = d.per_axis(inv(radii));
                let (a, b, c) = (e.dot(e), q.dot(e), q.dot(q) - 1.0);
                let disc = b * b - a * c;
                if disc < 0.0 {
                    return None;
                }
                (-b - disc.sqrt()) / a
            }
            Shape::Torus {
                center,
                major,
                minor,
            } => {
                let (lo, hi) = self.bounds();
                torus(o - center, d, major, minor, slab_span(o, d, lo, hi)?, near)?
            }
            Shape::Prism {
                center,
                corners,
                n,
                half,
            } => prism(o - center, d, &corners[..n.min(PRISM_CORNERS)], half)?,
        };
        (t > near).then_some(t)
    }

    /// Outward unit normal at a point `p` on the surface.
    pub fn normal(&self, p: Vec3) -> Vec3 {
        match *self {
            Shape::Cuboid { min, max } => {
                let c = (min + max) * 0.5;
                let q = (p - c).per_axis(inv((max - min) * 0.5));
                // The face the point lies on is the one its scaled offset reaches.
                if q.x.abs() >= q.y.abs() && q.x.abs() >= q.z.abs() {
                    v3(q.x.signum(), 0.0, 0.0)
                } else if q.y.abs() >= q.z.abs() {
                    v3(0.0, q.y.signum(), 0.0)
                } else {
                    v3(0.0, 0.0, q.z.signum())
                }
            }
            Shape::Cylinder {
                axis,
                center,
                radius,
                half,
            } => {
                let (a, r1, r2) = split(axis, p - center);
                if a.abs() / half >= (r1 * r1 + r2 * r2).sqrt() / radius {
                    along(axis, a.signum(), 0.0, 0.0)
                } else {
                    along(axis, 0.0, r1, r2).normalized()
                }
            }
            Shape::Ellipsoid { center, radii } => {
                let r = inv(radii);
                (p - center).per_axis(r).per_axis(r).normalized()
            }
            Shape::Torus { center, major, .. } => {
                let q = p - center;
                let ring = (q.x * q.x + q.y * q.y).sqrt().max(1e-12);
                (q - v3(q.x, q.y, 0.0) * (major / ring)).normalized()
            }
            Shape::Prism {
                center,
                corners,
                n,
                half,
            } => {
                let q = p - center;
                // The face the point lies nearest to: a cap, or the plane of an edge.
                let mut best = (half - q.z.abs(), v3(0.0, 0.0, q.z.signum()));
                let corners = &corners[..n.min(PRISM_CORNERS)];
                for (i, a) in corners.iter().enumerate() {
                    let b = corners[(i + 1) % corners.len()];
                    let e = [b[0] - a[0], b[1] - a[1]];
                    let len = (e[0] * e[0] + e[1] * e[1]).sqrt().max(1e-12);
                    let inside = (e[0] * (q.y - a[1]) - e[1] * (q.x - a[0])) / len;
                    if inside < best.0 {
                        best = (inside, v3(e[1] / len, -e[0] / len, 0.0));
                    }
                }
                best.1
            }
        }
    }
}

/// A primitive turned by `rotation` about the centre of its own box: how the "things" scenes
/// pose their objects.
#[derive(Debug, Clone, Copy)]
pub struct Posed {
    pub shape: Shape,
    pub rotation: Option<Rotation>,
}

impl Posed {
    fn pivot(&self) -> Vec3 {
        let (lo, hi) = self.shape.bounds();
        (lo + hi) * 0.5
    }

    /// The world box that holds the turned solid (the turned corners' hull).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let (lo, hi) = self.shape.bounds();
        let Some(r) = self.rotation else {
            return (lo, hi);
        };
        let (c, e) = ((lo + hi) * 0.5, (hi - lo) * 0.5);
        let mut half = v3(0.0, 0.0, 0.0);
        for axis in [v3(e.x, 0.0, 0.0), v3(0.0, e.y, 0.0), v3(0.0, 0.0, e.z)] {
            let w = r.apply(axis);
            half = half + v3(w.x.abs(), w.y.abs(), w.z.abs());
        }
        (c - half, c + half)
    }

    /// [`Shape::hit_beyond`] of the turned solid; the ray parameter is unchanged by the turn.
    pub fn hit_beyond(&self, o: Vec3, d: Vec3, near: f64) -> Option<f64> {
        match self.rotation {
            None => self.shape.hit_beyond(o, d, near),
            Some(r) => {
                let c = self.pivot();
                self.shape
                    .hit_beyond(c + r.invert(o - c), r.invert(d), near)
            }
        }
    }

    pub fn hit(&self, o: Vec3, d: Vec3) -> Option<f64> {
        self.hit_beyond(o, d, NEAR)
    }

    pub fn normal(&self, p: Vec3) -> Vec3 {
        match self.rotation {
            None => self.shape.normal(p),
            Some(r) => {
                let c = self.pivot();
                r.apply(self.shape.normal(c + r.invert(p - c)))
            }
        }
    }
}

fn inv(v: Vec3) -> Vec3 {
    v3(1.0 / v.x, 1.0 / v.y, 1.0 / v.z)
}

/// (axial, radial 1, radial 2) components of `v` for a cylinder along `axis`.
fn split(axis: Axis, v: Vec3) -> (f64, f64, f64) {
    match axis {
        Axis::X => (v.x, v.y, v.z),
        Axis::Y => (v.y, v.x, v.z),
        Axis::Z => (v.z, v.x, v.y),
    }
}

/// The inverse of [`split`].
fn along(axis: Axis, a: f64, r1: f64, r2: f64) -> Vec3 {
    match axis {
        Axis::X => v3(a, r1, r2),
        Axis::Y => v3(r1, a, r2),
        Axis::Z => v3(r1, r2, a),
    }
}

/// Entry parameter of a ray into a box (slab method).
fn slabs(o: Vec3, d: Vec3, min: Vec3, max: Vec3) -> Option<f64> {
    slab_span(o, d, min, max).map(|(near, _)| near)
}

/// Entry and exit parameters of a ray through a box.
fn slab_span(o: Vec3, d: Vec3, min: Vec3, max: Vec3) -> Option<(f64, f64)> {
    let mut near = f64::NEG_INFINITY;
    let mut far = f64::INFINITY;
    for (o, d, lo, hi) in [
        (o.x, d.x, min.x, max.x),
        (o.y, d.y, min.y, max.y),
        (o.z, d.z, min.z, max.z),
    ] {
        let r = 1.0 / d;
        let (t0, t1) = ((lo - o) * r, (hi - o) * r);
        near = near.max(t0.min(t1));
        far = far.min(t0.max(t1));
    }
    (near <= far && far > 0.0).then_some((near, far))
}

/// First entry of a ray (origin `o` relative to the centre) into a torus within the span of
/// its box: sphere tracing on the exact distance field, which never steps over the surface; a
/// grazing ray that has not converged in 512 steps counts as a miss.
fn torus(o: Vec3, d: Vec3, major: f64, minor: f64, span: (f64, f64), near: f64) -> Option<f64> {
    let field = |t: f64| {
        let p = o + d * t;
        let ring = (p.x * p.x + p.y * p.y).sqrt() - major;
        (ring * ring + p.z * p.z).sqrt() - minor
    };
    let speed = d.len();
    let mut t = span.0.max(near);
    for _ in 0..512 {
        if t > span.1 {
            return None;
        }
        let f = field(t);
        if f < 1e-7 * minor {
            return Some(t);
        }
        // A step of f / |d| moves the point by f: never into the solid.
        t += f / speed;
    }
    None
}

/// Entry of a ray (origin `o` relative to the centre) into a convex prism: the slab between
/// the caps clipped by each edge's half-plane (Cyrus–Beck).
fn prism(o: Vec3, d: Vec3, corners: &[[f64; 2]], half: f64) -> Option<f64> {
    let r = 1.0 / d.z;
    let (s0, s1) = ((-half - o.z) * r, (half - o.z) * r);
    let (mut t0, mut t1) = (s0.min(s1), s0.max(s1));
    for (i, a) in corners.iter().enumerate() {
        let b = corners[(i + 1) % corners.len()];
        let e = [b[0] - a[0], b[1] - a[1]];
        // Inside where e × (p − a) ≥ 0: g(t) = g0 + t·g1.
        let g0 = e[0] * (o.y - a[1]) - e[1] * (o.x - a[0]);
        let g1 = e[0] * d.y - e[1] * d.x;
        if g1 == 0.0 {
            if g0 < 0.0 {
                return None;
            }
        } else if g1 > 0.0 {
            t0 = t0.max(-g0 / g1);
        } else {
            t1 = t1.min(-g0 / g1);
        }
    }
    (t0 <= t1 && t1 > 0.0).then_some(t0)
}

/// Entry parameter of a ray (origin `o` relative to the centre) into a capped cylinder.
fn cylinder(axis: Axis, o: Vec3, d: Vec3, radius: f64, half: f64) -> Option<f64> {
    let (oa, o1, o2) = split(axis, o);
    let (da, d1, d2) = split(axis, d);
    let a = d1 * d1 + d2 * d2;
    let b = o1 * d1 + o2 * d2;
    let c = o1 * o1 + o2 * o2 - radius * radius;
    // Parameter interval inside the infinite tube, then inside the slab between the caps.
    let (mut t0, mut t1) = if a > 0.0 {
        let disc = b * b - a * c;
        if disc < 0.0 {
            return None;
        }
        let s = disc.sqrt();
        ((-b - s) / a, (-b + s) / a)
    } else if c <= 0.0 {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        return None;
    };
    let r = 1.0 / da;
    let (s0, s1) = ((-half - oa) * r, (half - oa) * r);
    t0 = t0.max(s0.min(s1));
    t1 = t1.min(s0.max(s1));
    (t0 <= t1 && t1 > 0.0).then_some(t0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_and_normals_of_each_shape() {
        let o = v3(0.0, 0.0, 0.0);
        let d = v3(0.0, 0.0, 1.0);
        let cube = Shape::Cuboid {
            min: v3(-1.0, -1.0, 4.0),
            max: v3(1.0, 1.0, 6.0),
        };
        assert_eq!(cube.hit_beyond(o, d, NEAR), Some(4.0));
        assert_eq!(cube.normal(v3(0.2, 0.3, 4.0)), v3(0.0, 0.0, -1.0));
        assert_eq!(cube.hit_beyond(o, v3(1.0, 0.0, 1.0), NEAR), None);

        let pole = Shape::Cylinder {
            axis: Axis::Y,
            center: v3(0.0, 0.0, 10.0),
            radius: 0.5,
            half: 2.0,
        };
        assert!((pole.hit_beyond(o, d, NEAR).unwrap() - 9.5).abs() < 1e-12);
        assert_eq!(pole.normal(v3(0.0, 0.0, 9.5)), v3(0.0, 0.0, -1.0));
        // Looking down the axis of a disc hits its cap.
        let disc = Shape::Cylinder {
            axis: Axis::Z,
            center: v3(0.0, 0.0, 10.0),
            radius: 0.5,
            half: 0.1,
        };
        assert!((disc.hit_beyond(o, d, NEAR).unwrap() - 9.9).abs() < 1e-12);
        assert_eq!(disc.normal(v3(0.1, 0.1, 9.9)), v3(0.0, 0.0, -1.0));

        let blob = Shape::Ellipsoid {
            center: v3(0.0, 0.0, 10.0),
            radii: v3(1.0, 2.0, 3.0),
        };
        assert!((blob.hit_beyond(o, d, NEAR).unwrap() - 7.0).abs() < 1e-12);
        let n = blob.normal(v3(0.0, 2.0, 10.0));
        assert!((n.y - 1.0).abs() < 1e-12);
        // Behind the camera: no hit.
        assert_eq!(blob.hit_beyond(o, -d, NEAR), None);
    }

    #[test]
    fn torus_prism_and_turned_solids_hit_where_geometry_says() {
        let o = v3(0.0, 0.0, 0.0);
        // Along z at x = 2 through a ring of radius 2 (tube 0.5) lying in the x-y plane at
        // z = 10: the tube's front at 9.5; through the hole: no hit.
        let ring = Shape::Torus {
            center: v3(0.0, 0.0, 10.0),
            major: 2.0,
            minor: 0.5,
        };
        let t = ring
            .hit_beyond(v3(2.0, 0.0, 0.0), v3(0.0, 0.0, 1.0), NEAR)
            .unwrap();
        assert!((t - 9.5).abs() < 1e-6, "{t}");
        assert_eq!(ring.hit_beyond(o, v3(0.0, 0.0, 1.0), NEAR), None);
        let n = ring.normal(v3(2.0, 0.0, 9.5));
        assert!((n.z + 1.0).abs() < 1e-9);
        // Edge-on: the outer rim at x = 2.5 from the side.
        let t = ring
            .hit_beyond(v3(-10.0, 0.0, 10.0), v3(1.0, 0.0, 0.0), NEAR)
            .unwrap();
        assert!((t - 7.5).abs() < 1e-6, "{t}");

        // A square prism is the cuboid of its extent, hit for hit and face for face.
        let mut corners = [[0.0; 2]; PRISM_CORNERS];
        corners[..4].copy_from_slice(&[[-1.0, -0.5], [1.0, -0.5], [1.0, 0.5], [-1.0, 0.5]]);
        let c = v3(0.3, -0.2, 8.0);
        let prism = Shape::Prism {
            center: c,
            corners,
            n: 4,
            half: 0.7,
        };
        let cube = Shape::Cuboid {
            min: c - v3(1.0, 0.5, 0.7),
            max: c + v3(1.0, 0.5, 0.7),
        };
        assert_eq!(prism.bounds(), cube.bounds());
        let mut hits = 0;
        for i in 0..400 {
            let d = v3(
                (i % 20) as f64 * 0.02 - 0.2,
                (i / 20) as f64 * 0.02 - 0.2,
                1.0,
            );
            let (a, b) = (prism.hit_beyond(o, d, NEAR), cube.hit_beyond(o, d, NEAR));
            assert_eq!(a.is_some(), b.is_some(), "ray {i}");
            if let (Some(a), Some(b)) = (a, b) {
                assert!((a - b).abs() < 1e-12);
                let p = o + d * a;
                assert!((prism.normal(p) - cube.normal(p)).len() < 1e-9, "ray {i}");
                hits += 1;
            }
        }
        assert!(hits > 50 && hits < 400, "{hits}");

        // A box turned a quarter about z is the box with x and y swapped.
        let q = (0.5f64).sqrt();
        let turned = Posed {
            shape: Shape::Cuboid {
                min: v3(-2.0, -0.5, 9.0),
                max: v3(2.0, 0.5, 11.0),
            },
            rotation: Some(Rotation::from_quaternion([q, 0.0, 0.0, q])),
        };
        let upright = Shape::Cuboid {
            min: v3(-0.5, -2.0, 9.0),
            max: v3(0.5, 2.0, 11.0),
        };
        let (lo, hi) = turned.bounds();
        assert!(
            (lo - v3(-0.5, -2.0, 9.0)).len() < 1e-12 && (hi - v3(0.5, 2.0, 11.0)).len() < 1e-12
        );
        for d in [v3(0.0, 0.15, 1.0), v3(0.04, -0.1, 1.0), v3(0.1, 0.0, 1.0)] {
            assert_eq!(
                turned.hit(o, d).map(|t| (t * 1e9).round()),
                upright.hit_beyond(o, d, NEAR).map(|t| (t * 1e9).round())
            );
        }
        let n = turned.normal(v3(0.5, 0.0, 10.0));
        assert!((n - v3(1.0, 0.0, 0.0)).len() < 1e-12, "{n:?}");
    }
}
