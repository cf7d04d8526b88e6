//! Solid primitives and their ray intersections. All are axis-aligned, which keeps the tests
//! cheap and is all a street scene needs; cameras are always outside every solid.

use super::vec3::{Vec3, v3};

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
}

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
        }
    }

    /// Ray parameter of the first entry into the solid beyond [`NEAR`], if any.
    pub fn hit(&self, o: Vec3, d: Vec3) -> Option<f64> {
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
        };
        (t > NEAR).then_some(t)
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
    (near <= far && far > 0.0).then_some(near)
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
        assert_eq!(cube.hit(o, d), Some(4.0));
        assert_eq!(cube.normal(v3(0.2, 0.3, 4.0)), v3(0.0, 0.0, -1.0));
        assert_eq!(cube.hit(o, v3(1.0, 0.0, 1.0)), None);

        let pole = Shape::Cylinder {
            axis: Axis::Y,
            center: v3(0.0, 0.0, 10.0),
            radius: 0.5,
            half: 2.0,
        };
        assert!((pole.hit(o, d).unwrap() - 9.5).abs() < 1e-12);
        assert_eq!(pole.normal(v3(0.0, 0.0, 9.5)), v3(0.0, 0.0, -1.0));
        // Looking down the axis of a disc hits its cap.
        let disc = Shape::Cylinder {
            axis: Axis::Z,
            center: v3(0.0, 0.0, 10.0),
            radius: 0.5,
            half: 0.1,
        };
        assert!((disc.hit(o, d).unwrap() - 9.9).abs() < 1e-12);
        assert_eq!(disc.normal(v3(0.1, 0.1, 9.9)), v3(0.0, 0.0, -1.0));

        let blob = Shape::Ellipsoid {
            center: v3(0.0, 0.0, 10.0),
            radii: v3(1.0, 2.0, 3.0),
        };
        assert!((blob.hit(o, d).unwrap() - 7.0).abs() < 1e-12);
        let n = blob.normal(v3(0.0, 2.0, 10.0));
        assert!((n.y - 1.0).abs() < 1e-12);
        // Behind the camera: no hit.
        assert_eq!(blob.hit(o, -d), None);
    }
}
