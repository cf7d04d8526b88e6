//! Visibility: the z-buffer of one camera, its class map, and occlusion between the cameras.
//!
//! The ground plane is intersected analytically per pixel, then every primitive over the
//! pixels of its conservative screen-space box only. Shading ([`super::shade`]) runs
//! afterwards, once per pixel, on the surviving hit.

use super::ground::GROUND_FAR;
use super::kind::Kind;
use super::primitives::NEAR;
use super::rig::Rig;
use super::scene::Scene;
use super::vec3::{Vec3, v3};

/// Surface id of a pixel that sees the sky; the ground is 0, primitive `i` is `i + 1`.
pub const SKY: u32 = u32::MAX;
pub const GROUND: u32 = 0;

/// The visible surface of every pixel of one camera.
pub struct Hits {
    pub cam: usize,
    /// Z-depth (m), infinite for sky.
    pub depth: Vec<f64>,
    pub id: Vec<u32>,
}

/// Resolves visibility for camera `cam` (0 left, 1 right).
pub fn trace(scene: &Scene, rig: &Rig, cam: usize) -> Hits {
    let (w, h) = (rig.width as usize, rig.height as usize);
    let mut depth = vec![f64::INFINITY; w * h];
    let mut id = vec![SKY; w * h];
    if let Some(ground) = &scene.ground {
        // The plane contains the image rows' horizontal lines: one depth per row.
        for v in 0..h {
            match ground.shape.depth((v as f64 - rig.cy) / rig.fy) {
                Some(z) if z <= GROUND_FAR => {
                    depth[v * w..(v + 1) * w].fill(z);
                    id[v * w..(v + 1) * w].fill(GROUND);
                }
                _ => {}
            }
        }
    }
    let o = rig.origin(cam);
    for (i, prim) in scene.prims.iter().enumerate() {
        let (lo, hi) = prim.shape.bounds();
        let Some((u0, u1, v0, v1)) = screen_box(rig, o, lo, hi) else {
            continue;
        };
        for v in v0..=v1 {
            let dy = (v as f64 - rig.cy) / rig.fy;
            for u in u0..=u1 {
                let k = v * w + u;
                // No point of the solid is nearer than its box.
                if depth[k] <= lo.z {
                    continue;
                }
                let d = v3((u as f64 - rig.cx) / rig.fx, dy, 1.0);
                if let Some(t) = prim.shape.hit(o, d)
                    && t < depth[k]
                {
                    depth[k] = t;
                    id[k] = i as u32 + 1;
                }
            }
        }
    }
    Hits { cam, depth, id }
}

/// Inclusive pixel ranges (u0, u1, v0, v1) whose centres can see the box [lo, hi]: the hull of
/// its projected corners, or the whole image when the box reaches the near plane.
fn screen_box(rig: &Rig, o: Vec3, lo: Vec3, hi: Vec3) -> Option<(usize, usize, usize, usize)> {
    let (w, h) = (rig.width as f64, rig.height as f64);
    if hi.z <= NEAR {
        return None;
    }
    let (mut umin, mut umax, mut vmin, mut vmax) = (0.0, w - 1.0, 0.0, h - 1.0);
    if lo.z > NEAR {
        (umin, umax, vmin, vmax) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for x in [lo.x, hi.x] {
            for y in [lo.y, hi.y] {
                for z in [lo.z, hi.z] {
                    let (u, v) = (
                        rig.cx + rig.fx * (x - o.x) / z,
                        rig.cy + rig.fy * (y - o.y) / z,
                    );
                    (umin, umax, vmin, vmax) = (umin.min(u), umax.max(u), vmin.min(v), vmax.max(v));
                }
            }
        }
    }
    // A hair of slack for rounding at the hull's edge.
    let (u0, u1) = (
        (umin - 1e-6).ceil().max(0.0),
        (umax + 1e-6).floor().min(w - 1.0),
    );
    let (v0, v1) = (
        (vmin - 1e-6).ceil().max(0.0),
        (vmax + 1e-6).floor().min(h - 1.0),
    );
    (u0 <= u1 && v0 <= v1).then_some((u0 as usize, u1 as usize, v0 as usize, v1 as usize))
}

/// Ray direction of pixel `k`.
pub fn ray_of(rig: &Rig, k: usize) -> Vec3 {
    let w = rig.width as usize;
    rig.ray((k % w) as f64, (k / w) as f64)
}

/// The class of every pixel.
pub fn kinds(scene: &Scene, rig: &Rig, hits: &Hits) -> Vec<Kind> {
    let o = rig.origin(hits.cam);
    (0..hits.id.len())
        .map(|k| match (hits.id[k], &scene.ground) {
            (GROUND, Some(g)) => g.kind(g.shape.across(o + ray_of(rig, k) * hits.depth[k])),
            // `trace` gives no pixel to a missing ground.
            (SKY | GROUND, _) => Kind::Sky,
            (i, _) => scene.prims[i as usize - 1].material.kind,
        })
        .collect()
}

/// Left pixels whose surface point the right camera does not see. A pixel with depth Z and
/// disparity d = fx·B/Z maps to xR = u − d on the same right row; it is occluded when xR lies
/// outside [0, width − 1], or when either right column floor(xR) or ceil(xR) holds another
/// surface (another surface id, or a depth more than 1 % away from Z). Sky is never occluded
/// (it has no ground truth).
pub fn occlusion(rig: &Rig, left: &Hits, right: &Hits) -> Vec<bool> {
    let w = rig.width as usize;
    (0..left.id.len())
        .map(|k| {
            let (id, z) = (left.id[k], left.depth[k]);
            if id == SKY {
                return false;
            }
            let xr = (k % w) as f64 - rig.disparity(z);
            if xr < 0.0 || xr > (w - 1) as f64 {
                return true;
            }
            let row = k - k % w;
            [xr.floor(), xr.ceil()].into_iter().any(|c| {
                let kr = row + c as usize;
                right.id[kr] != id || (right.depth[kr] - z).abs() > 0.01 * z
            })
        })
        .collect()
}
