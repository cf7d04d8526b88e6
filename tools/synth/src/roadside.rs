//! What lines the road: urban sides (sidewalk, furniture, buildings), rural sides (guard rail,
//! trees, bushes, poles), traffic lights at a crossing and the backdrop far ahead.

use super::builder::Builder;
use super::ground::Ground;
use super::kind::Kind;
use super::objects;
use super::texture::Pattern;

/// Which way a roadside lies from the road: −1 left, +1 right.
type Side = f64;

/// Sidewalk, street furniture and a row of buildings beyond the road edge at `edge`.
pub fn urban_side(b: &mut Builder, side: Side, edge: f64) {
    let walk = b.rng.range(2.5, 5.0);
    let curb = b.rng.range(0.1, 0.18);
    let concrete = b.tone([0.62, 0.61, 0.58], 0.1);
    let pattern = if b.rng.chance(0.6) {
        let s = b.rng.range(0.3, 0.6) as f32;
        Pattern::Bricks {
            size: [s, s],
            joint: 0.015,
            mortar: concrete.map(|c| c * 0.6),
        }
    } else {
        Pattern::Grain {
            scale: [2.0; 2],
            amount: 0.25,
        }
    };
    let m = b.material(Kind::Sidewalk, concrete, pattern);
    b.cuboid([edge, edge + side * walk], [0.0, curb], [1.0, 260.0], m);

    let kerb = |b: &mut Builder| edge + side * b.rng.range(0.4, 0.8);
    if b.rng.chance(0.7) {
        let mut z = b.rng.range(4.0, 15.0);
        while z < 120.0 {
            let x = kerb(b);
            objects::street_lamp(b, x, z, -side);
            z += b.rng.range(15.0, 35.0);
        }
    }
    for _ in 0..b.rng.int(2, 4) {
        let (x, z) = (kerb(b), b.rng.range(6.0, 50.0));
        objects::sign_post(b, x, z);
    }
    if b.rng.chance(0.4) {
        let mut z = b.rng.range(5.0, 12.0);
        while z < 90.0 {
            let x = kerb(b);
            objects::tree(b, x, z, 0.6);
            z += b.rng.range(8.0, 16.0);
        }
    }
    for _ in 0..b.rng.int(2, 6) {
        let x = edge + side * b.rng.range(0.6, walk - 0.5);
        let z = b.rng.range(5.0, 45.0);
        objects::misc(b, x, z);
    }

    let setback = if b.rng.chance(0.5) {
        0.0
    } else {
        b.rng.range(1.0, 6.0)
    };
    let front = edge + side * (walk + setback);
    if setback > 2.0 && b.rng.chance(0.6) {
        let x = front - side * b.rng.range(0.6, 1.0);
        let z0 = b.rng.range(5.0, 30.0);
        let z1 = z0 + b.rng.range(8.0, 40.0);
        objects::hedge(b, x, [z0, z1]);
    }
    let end = b.rng.range(120.0, 220.0);
    let mut z = b.rng.range(1.0, 10.0);
    while z < end {
        let length = b.rng.range(6.0, 25.0);
        let depth = b.rng.range(8.0, 20.0);
        let height = b.rng.range(5.0, 22.0);
        objects::building(b, [front, front + side * depth], [z, z + length], height);
        z += length
            + if b.rng.chance(0.25) {
                b.rng.range(2.0, 12.0)
            } else {
                0.0
            };
    }
}

/// Guard rail, trees, bushes, poles and the odd farm building beyond a shoulder ending at `edge`.
pub fn rural_side(b: &mut Builder, side: Side, edge: f64) {
    if b.rng.chance(0.65) {
        let x = edge + side * b.rng.range(0.3, 0.9);
        let z0 = b.rng.range(1.0, 10.0);
        let z1 = b.rng.range(40.0, 150.0);
        objects::guard_rail(b, x, [z0, z1], side);
    }
    for _ in 0..b.rng.int(1, 3) {
        let (x, z) = (edge + side * b.rng.range(1.2, 2.5), b.rng.range(6.0, 50.0));
        objects::sign_post(b, x, z);
    }
    if b.rng.chance(0.5) {
        let mut z = b.rng.range(5.0, 30.0);
        while z < 160.0 {
            let x = edge + side * b.rng.range(2.5, 4.0);
            objects::utility_pole(b, x, z);
            z += b.rng.range(25.0, 45.0);
        }
    }
    let rows = b.rng.int(1, 3);
    for _ in 0..rows {
        let lateral = b.rng.range(3.5, 25.0);
        let mut z = b.rng.range(3.0, 25.0);
        while z < 160.0 {
            let x = edge + side * (lateral + b.rng.range(-1.5, 1.5));
            objects::tree(b, x, z, 1.0);
            z += b.rng.range(5.0, 18.0);
        }
    }
    for _ in 0..b.rng.int(3, 10) {
        let (x, z) = (edge + side * b.rng.range(2.5, 12.0), b.rng.range(5.0, 80.0));
        objects::bush(b, x, z);
    }
    if b.rng.chance(0.35) {
        let x = edge + side * b.rng.range(2.5, 6.0);
        let z0 = b.rng.range(5.0, 40.0);
        let z1 = z0 + b.rng.range(10.0, 50.0);
        objects::hedge(b, x, [z0, z1]);
    }
    for _ in 0..b.rng.int(1, 4) {
        let (x, z) = (edge + side * b.rng.range(1.5, 4.0), b.rng.range(5.0, 40.0));
        objects::misc(b, x, z);
    }
    if b.rng.chance(0.35) {
        let near = edge + side * b.rng.range(12.0, 35.0);
        let depth = b.rng.range(8.0, 15.0);
        let z = b.rng.range(15.0, 70.0);
        let length = b.rng.range(8.0, 20.0);
        let height = b.rng.range(4.0, 9.0);
        objects::building(b, [near, near + side * depth], [z, z + length], height);
    }
}

/// Traffic lights at a crossing ahead (in most scenes): on both kerbs, sometimes out over the
/// road, and sometimes again across the crossing.
pub fn junction(b: &mut Builder, ground: &Ground) {
    if !b.rng.chance(0.75) {
        return;
    }
    let near = b.rng.range(8.0, 35.0);
    let across = near + b.rng.range(12.0, 20.0);
    let rows = if b.rng.chance(0.5) {
        vec![near, across]
    } else {
        vec![near]
    };
    for z in rows {
        for (side, edge) in [(-1.0, ground.road.0), (1.0, ground.road.1)] {
            let x = edge + side * b.rng.range(0.5, 1.2);
            let reach = if b.rng.chance(0.6) {
                b.rng.range(2.5, 5.0)
            } else {
                0.0
            };
            let z = z + b.rng.range(-1.0, 1.0);
            objects::traffic_light(b, x, z, -side * reach);
        }
    }
}

/// What closes the view far ahead: a block, a forest edge, hills, or nothing.
pub fn backdrop(b: &mut Builder, urban: [bool; 2]) {
    let z = b.rng.range(90.0, 320.0);
    match b.rng.int(0, 3) {
        0 if urban[0] || urban[1] => {
            let mut x = -150.0;
            while x < 150.0 {
                let width = b.rng.range(10.0, 30.0);
                let height = b.rng.range(8.0, 30.0);
                let z0 = z + b.rng.range(0.0, 10.0);
                objects::building(b, [x, x + width], [z0, z0 + 15.0], height);
                x += width;
            }
        }
        0 | 1 => {
            let mut x = -160.0;
            while x < 160.0 {
                let r = b.rng.range(4.0, 9.0);
                let at = [x, b.rng.range(2.0, 6.0), z + b.rng.range(0.0, 15.0)];
                let radii = [r, r * b.rng.range(0.8, 1.4), r];
                objects::crown(b, at, radii);
                x += r * b.rng.range(0.9, 1.5);
            }
        }
        2 => {
            for _ in 0..b.rng.int(1, 3) {
                let radii = [
                    b.rng.range(60.0, 150.0),
                    b.rng.range(12.0, 40.0),
                    b.rng.range(40.0, 80.0),
                ];
                let at = [b.rng.range(-150.0, 150.0), -0.3 * radii[1], z + radii[2]];
                objects::hill(b, at, radii);
            }
        }
        _ => {}
    }
}
