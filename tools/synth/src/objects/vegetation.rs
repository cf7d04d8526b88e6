//! Trees, bushes, hedges and hills.

use super::super::builder::Builder;
use super::super::kind::Kind;
use super::super::scene::NEAREST;
use super::super::texture::{Material, Pattern, Rgb};

const LEAVES: [Rgb; 4] = [
    [0.16, 0.34, 0.1],
    [0.22, 0.4, 0.12],
    [0.3, 0.42, 0.14],
    [0.12, 0.26, 0.12],
];

/// A tree: trunk and one or two crowns, `scale` times a random size.
pub fn tree(b: &mut Builder, x: f64, z: f64, scale: f64) {
    let size = scale * b.rng.range(0.6, 1.3);
    let trunk_height = size * b.rng.range(1.8, 3.5);
    let r = size * b.rng.range(1.4, 3.2);
    // Keep the crown clear of the cameras (see `scene::NEAREST`).
    let z = z.max(NEAREST + 1.2 * r);
    let bark = b.tone([0.3, 0.22, 0.16], 0.2);
    let bark = b.material(
        Kind::Tree,
        bark,
        Pattern::Grain {
            scale: [8.0, 1.0],
            amount: 0.5,
        },
    );
    let radius = size * b.rng.range(0.12, 0.3);
    b.post(x, z, trunk_height + r, radius, bark);
    let ry = r * b.rng.range(1.0, 1.4);
    let rz = r * b.rng.range(0.8, 1.2);
    crown(b, [x, trunk_height + ry * 0.85, z], [r, ry, rz]);
    if b.rng.chance(0.4) {
        let dx = r * b.rng.range(-0.6, 0.6);
        crown(
            b,
            [x + dx, trunk_height + ry * 1.5, z + dx],
            [r * 0.7, ry * 0.7, r * 0.7],
        );
    }
}

/// A leafy material: `base` jittered by `tone`, its shadows `shade` times as bright.
fn foliage(b: &mut Builder, kind: Kind, base: Rgb, tone: f64, shade: f32) -> Material {
    let c = b.tone(base, tone);
    b.material(
        kind,
        c,
        Pattern::Foliage {
            shade: c.map(|v| v * shade),
        },
    )
}

/// The leaves of a tree.
pub fn crown(b: &mut Builder, at: [f64; 3], radii: [f64; 3]) {
    let leaves = b.rng.pick(&LEAVES);
    let m = foliage(b, Kind::Tree, leaves, 0.15, 0.45);
    b.blob(at, radii, m);
}

/// A bush: a low, half-sunk ellipsoid of leaves.
pub fn bush(b: &mut Builder, x: f64, z: f64) {
    let r = [
        b.rng.range(0.4, 1.5),
        b.rng.range(0.4, 1.1),
        b.rng.range(0.4, 1.5),
    ];
    let leaves = b.rng.pick(&LEAVES);
    let m = foliage(b, Kind::Vegetation, leaves, 0.2, 0.5);
    b.blob([x, 0.5 * r[1], z], r, m);
}

/// A trimmed hedge along z centred on `x`.
pub fn hedge(b: &mut Builder, x: f64, z: [f64; 2]) {
    let (depth, height) = (b.rng.range(0.6, 1.2), b.rng.range(0.8, 2.0));
    let leaves = b.rng.pick(&LEAVES);
    let m = foliage(b, Kind::Vegetation, leaves, 0.15, 0.55);
    b.cuboid([x - 0.5 * depth, x + 0.5 * depth], [0.0, height], z, m);
}

/// A grassy hill far away.
pub fn hill(b: &mut Builder, at: [f64; 3], radii: [f64; 3]) {
    let m = foliage(b, Kind::Terrain, [0.3, 0.4, 0.16], 0.15, 0.6);
    b.blob(at, radii, m);
}
