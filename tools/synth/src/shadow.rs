//! Cast shadows: whether a solid stands between a surface point and the sun.
//!
//! Every shadow ray of an image runs along the same direction, so the solids are binned once
//! by where their boxes fall on a plane square to the sun: a ray from point p can only hit the
//! solids of the cell that p projects to, and only those reaching further towards the sun than
//! p. A street scene's hundreds of solids leave a handful of candidates per ray.

use super::scene::Prim;
use super::vec3::{Vec3, v3};

/// Cells along each side of the binning grid.
const CELLS: usize = 64;

pub struct Casters<'a> {
    prims: &'a [Prim],
    sun: Vec3,
    /// Axes of the plane square to the sun.
    axes: [Vec3; 2],
    /// Each solid's box on that plane (min a, min b, max a, max b) and its reach along the sun.
    extents: Vec<([f64; 4], f64)>,
    /// The grid's corner on the plane and its cell size.
    origin: [f64; 2],
    cell: f64,
    /// Solids whose box touches each cell, row-major.
    bins: Vec<Vec<u32>>,
}

impl<'a> Casters<'a> {
    /// The solids `prims` binned for shadow rays towards the unit vector `sun`.
    pub fn new(prims: &'a [Prim], sun: Vec3) -> Casters<'a> {
        let helper = if sun.x.abs() < 0.9 {
            v3(1.0, 0.0, 0.0)
        } else {
            v3(0.0, 1.0, 0.0)
        };
        let a = sun.cross(helper).normalized();
        let axes = [a, sun.cross(a)];
        let extents: Vec<([f64; 4], f64)> = prims
            .iter()
            .map(|p| {
                let (lo, hi) = p.shape.bounds();
                let mut r = [
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::NEG_INFINITY,
                ];
                let mut reach = f64::NEG_INFINITY;
                for k in 0..8 {
                    let pick = |bit: usize, l: f64, h: f64| if k & bit == 0 { l } else { h };
                    let c = v3(
                        pick(1, lo.x, hi.x),
                        pick(2, lo.y, hi.y),
                        pick(4, lo.z, hi.z),
                    );
                    let (u, v) = (c.dot(axes[0]), c.dot(axes[1]));
                    r = [r[0].min(u), r[1].min(v), r[2].max(u), r[3].max(v)];
                    reach = reach.max(c.dot(sun));
                }
                (r, reach)
            })
            .collect();
        let mut span = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for (r, _) in &extents {
            span = [
                span[0].min(r[0]),
                span[1].min(r[1]),
                span[2].max(r[2]),
                span[3].max(r[3]),
            ];
        }
        let cell = ((span[2] - span[0]).max(span[3] - span[1]) / CELLS as f64).max(1e-9);
        let origin = [span[0], span[1]];
        let mut bins = vec![Vec::new(); CELLS * CELLS];
        for (i, (r, _)) in extents.iter().enumerate() {
            let (c0, r0) = (index(r[0], origin[0], cell), index(r[1], origin[1], cell));
            let (c1, r1) = (index(r[2], origin[0], cell), index(r[3], origin[1], cell));
            for row in r0..=r1 {
                for col in c0..=c1 {
                    bins[row * CELLS + col].push(i as u32);
                }
            }
        }
        Casters {
            prims,
            sun,
            axes,
            extents,
            origin,
            cell,
            bins,
        }
    }

    /// Whether a solid hides surface point `p` (outward normal `n`) from the sun; the ray
    /// leaves a tenth of a millimetre off the surface.
    pub fn shadowed(&self, p: Vec3, n: Vec3) -> bool {
        let o = p + n * 1e-4;
        let (u, v) = (o.dot(self.axes[0]), o.dot(self.axes[1]));
        let (col, row) = (
            (u - self.origin[0]) / self.cell,
            (v - self.origin[1]) / self.cell,
        );
        if !(0.0..CELLS as f64).contains(&col) || !(0.0..CELLS as f64).contains(&row) {
            return false;
        }
        let along = o.dot(self.sun);
        self.bins[row as usize * CELLS + col as usize]
            .iter()
            .any(|&i| {
                let (r, reach) = self.extents[i as usize];
                u >= r[0]
                    && u <= r[2]
                    && v >= r[1]
                    && v <= r[3]
                    && reach > along
                    && self.prims[i as usize]
                        .shape
                        .hit_beyond(o, self.sun, 0.0)
                        .is_some()
            })
    }
}

/// The grid cell of plane coordinate `x` (clamped to the grid).
fn index(x: f64, origin: f64, cell: f64) -> usize {
    (((x - origin) / cell) as usize).min(CELLS - 1)
}
