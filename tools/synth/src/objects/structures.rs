//! Buildings, guard rails, poles, signs, traffic lights and small objects.

use super::super::builder::Builder;
use super::super::kind::Kind;
use super::super::primitives::Axis;
use super::super::texture::{Pattern, Rgb};

const METAL: Rgb = [0.55, 0.57, 0.6];
/// A building with a facade that is flat (texture-less), plastered, brick or windowed.
pub fn building(b: &mut Builder, x: [f64; 2], z: [f64; 2], height: f64) {
    let (color, pattern) = match b.rng.int(0, 3) {
        0 => (b.tone([0.78, 0.74, 0.66], 0.15), Pattern::Flat),
        1 => (
            b.tone([0.7, 0.66, 0.58], 0.2),
            Pattern::Grain {
                scale: [1.5; 2],
                amount: 0.15,
            },
        ),
        2 => {
            let brick = b.rng.pick(&[[0.55, 0.26, 0.18], [0.72, 0.6, 0.42]]);
            let brick = b.tone(brick, 0.1);
            let size = [
                b.rng.range(0.22, 0.3) as f32,
                b.rng.range(0.065, 0.09) as f32,
            ];
            (
                brick,
                Pattern::Bricks {
                    size,
                    joint: 0.012,
                    mortar: [0.7, 0.68, 0.64],
                },
            )
        }
        _ => {
            let period = [b.rng.range(2.4, 4.0) as f32, b.rng.range(2.9, 3.5) as f32];
            let size = [
                period[0] * b.rng.range(0.35, 0.6) as f32,
                b.rng.range(1.2, 1.8) as f32,
            ];
            let glass = b.tone([0.15, 0.18, 0.24], 0.2);
            let wall = b.tone([0.72, 0.7, 0.66], 0.2);
            (
                wall,
                Pattern::Windows {
                    period,
                    size,
                    glass,
                },
            )
        }
    };
    let facade = b.material(Kind::Building, color, pattern);
    b.cuboid(x, [0.0, height], z, facade);
    if b.rng.chance(0.4) {
        // A cornice: a thin ledge all round the roof edge.
        let ledge = b.material(Kind::Building, color.map(|c| c * 0.8), Pattern::Flat);
        let (x0, x1) = (x[0].min(x[1]) - 0.3, x[0].max(x[1]) + 0.3);
        b.cuboid(
            [x0, x1],
            [height - 0.4, height],
            [z[0] - 0.3, z[1] + 0.3],
            ledge,
        );
    }
}

/// A steel guard rail at `x` along [z0, z1], its posts on the side away from the road.
pub fn guard_rail(b: &mut Builder, x: f64, z: [f64; 2], side: f64) {
    let steel = b.tone(METAL, 0.1);
    let beam = b.material(
        Kind::GuardRail,
        steel,
        Pattern::Stripes {
            period: 0.11,
            width: 0.035,
            dark: steel.map(|c| c * 0.6),
        },
    );
    b.cuboid([x - 0.04, x + 0.04], [0.45, 0.78], z, beam);
    let post = b.material(Kind::GuardRail, steel.map(|c| c * 0.85), Pattern::Flat);
    let spacing = b.rng.range(2.0, 4.0);
    let mut zp = z[0] + 0.5 * spacing;
    while zp < z[1] {
        b.cuboid(
            [x + side * 0.04, x + side * 0.2],
            [0.0, 0.72],
            [zp - 0.06, zp + 0.06],
            post,
        );
        zp += spacing;
    }
}

/// A thin post carrying a round or rectangular traffic sign facing the camera (or its back).
pub fn sign_post(b: &mut Builder, x: f64, z: f64) {
    let height = b.rng.range(2.0, 3.0);
    let pole = b.material(Kind::Pole, METAL, Pattern::Flat);
    let radius = b.rng.range(0.035, 0.06);
    b.post(x, z, height, radius, pole);
    let front = b.rng.chance(0.8);
    let r = b.rng.range(0.3, 0.45);
    let (face, ring) = b.rng.pick(&[
        ([0.92, 0.92, 0.9], [0.75, 0.06, 0.06]),
        ([0.1, 0.25, 0.65], [0.92, 0.92, 0.9]),
        ([0.9, 0.75, 0.1], [0.75, 0.06, 0.06]),
    ]);
    if b.rng.chance(0.65) {
        let pattern = if front {
            Pattern::Sign {
                centre: [x as f32, (height - r) as f32],
                radius: r as f32,
                ring,
            }
        } else {
            Pattern::Flat
        };
        let sign = b.material(Kind::TrafficSign, if front { face } else { METAL }, pattern);
        b.cylinder(Axis::Z, [x, height - r, z - 0.1], r, 0.015, sign);
    } else {
        let (w, h) = (b.rng.range(0.5, 0.9), b.rng.range(0.4, 0.8));
        let color = if front {
            b.rng
                .pick(&[[0.1, 0.25, 0.65], [0.1, 0.4, 0.2], [0.92, 0.92, 0.9]])
        } else {
            METAL
        };
        let sign = b.material(Kind::TrafficSign, color, Pattern::Flat);
        b.cuboid(
            [x - 0.5 * w, x + 0.5 * w],
            [height - h, height],
            [z - 0.12, z - 0.09],
            sign,
        );
    }
}

/// A street lamp: a tall pole with an arm reaching `toward` (−1 left, +1 right) over the road.
pub fn street_lamp(b: &mut Builder, x: f64, z: f64, toward: f64) {
    let height = b.rng.range(6.0, 9.0);
    let metal = b.tone(METAL, 0.15);
    let metal = b.material(
        Kind::Pole,
        metal,
        Pattern::Grain {
            scale: [4.0; 2],
            amount: 0.1,
        },
    );
    let radius = b.rng.range(0.07, 0.11);
    b.post(x, z, height, radius, metal);
    let reach = b.rng.range(1.2, 2.5);
    b.cuboid(
        [x, x + toward * reach],
        [height - 0.12, height],
        [z - 0.05, z + 0.05],
        metal,
    );
    let end = x + toward * reach;
    b.cuboid(
        [end - 0.3, end + 0.3],
        [height - 0.28, height - 0.05],
        [z - 0.15, z + 0.15],
        metal,
    );
}

/// A wooden utility pole.
pub fn utility_pole(b: &mut Builder, x: f64, z: f64) {
    let wood = b.tone([0.36, 0.28, 0.2], 0.15);
    let wood = b.material(
        Kind::Pole,
        wood,
        Pattern::Grain {
            scale: [10.0, 0.8],
            amount: 0.3,
        },
    );
    let (height, radius) = (b.rng.range(7.0, 9.5), b.rng.range(0.11, 0.16));
    b.post(x, z, height, radius, wood);
}

/// A traffic light on a pole at `x`: one head on the pole and, for `reach` ≠ 0, a second one
/// `reach` metres out over the road on an arm.
pub fn traffic_light(b: &mut Builder, x: f64, z: f64, reach: f64) {
    let pole = b.tone(METAL, 0.1);
    let pole = b.material(Kind::Pole, pole, Pattern::Flat);
    let height = if reach == 0.0 {
        b.rng.range(3.2, 4.2)
    } else {
        b.rng.range(5.5, 6.5)
    };
    b.post(x, z, height, 0.1, pole);
    let housing = b.rng.pick(&[[0.08, 0.08, 0.08], [0.55, 0.45, 0.1]]);
    let housing = b.tone(housing, 0.1);
    let housing = b.material(Kind::TrafficLight, housing, Pattern::Flat);
    let lit = b.rng.int(0, 2) as usize;
    let board = b
        .rng
        .chance(0.5)
        .then(|| b.material(Kind::TrafficLight, [0.1; 3], Pattern::Flat));
    let head = |b: &mut Builder, x: f64, top: f64| {
        let front = z - 0.25;
        b.cuboid(
            [x - 0.2, x + 0.2],
            [top - 1.1, top],
            [front, front + 0.3],
            housing,
        );
        if let Some(board) = board {
            // A contrast board behind the head.
            b.cuboid(
                [x - 0.35, x + 0.35],
                [top - 1.25, top + 0.15],
                [front + 0.3, front + 0.33],
                board,
            );
        }
        let colors = [[1.0, 0.15, 0.1], [1.0, 0.7, 0.1], [0.2, 1.0, 0.5]];
        for (i, color) in colors.into_iter().enumerate() {
            let mut lamp = b.material(Kind::TrafficLight, color.map(|c| c * 0.25), Pattern::Flat);
            if i == lit {
                lamp.color = color;
                lamp.emissive = true;
            }
            b.cylinder(
                Axis::Z,
                [x, top - 0.2 - 0.35 * i as f64, front - 0.02],
                0.12,
                0.02,
                lamp,
            );
        }
    };
    if reach == 0.0 {
        head(b, x, height);
    } else {
        b.cuboid(
            [x, x + reach],
            [height - 0.15, height],
            [z - 0.06, z + 0.06],
            pole,
        );
        head(b, x + reach, height - 0.15);
        head(b, x, 3.4);
    }
}

/// A small object of class Misc: a bin, a crate, a bench or an electrical cabinet.
pub fn misc(b: &mut Builder, x: f64, z: f64) {
    match b.rng.int(0, 3) {
        0 => {
            let color = b
                .rng
                .pick(&[[0.15, 0.35, 0.2], [0.35, 0.35, 0.37], [0.15, 0.2, 0.5]]);
            let color = b.tone(color, 0.1);
            let m = b.material(
                Kind::Misc,
                color,
                Pattern::Stripes {
                    period: 0.25,
                    width: 0.03,
                    dark: color.map(|c| c * 0.6),
                },
            );
            let (height, radius) = (b.rng.range(0.9, 1.2), b.rng.range(0.25, 0.35));
            b.post(x, z, height, radius, m);
        }
        1 => {
            let s = b.rng.range(0.5, 1.2);
            let wood = b.tone([0.55, 0.42, 0.26], 0.15);
            let m = b.material(
                Kind::Misc,
                wood,
                Pattern::Stripes {
                    period: 0.15,
                    width: 0.02,
                    dark: wood.map(|c| c * 0.5),
                },
            );
            b.cuboid([x - 0.5 * s, x + 0.5 * s], [0.0, s], [z, z + s], m);
        }
        2 => {
            let wood = b.tone([0.45, 0.3, 0.18], 0.2);
            let m = b.material(
                Kind::Misc,
                wood,
                Pattern::Stripes {
                    period: 0.1,
                    width: 0.02,
                    dark: wood.map(|c| c * 0.4),
                },
            );
            let length = b.rng.range(1.4, 2.0);
            b.cuboid([x - 0.25, x + 0.25], [0.42, 0.5], [z, z + length], m);
            b.cuboid([x + 0.18, x + 0.25], [0.5, 0.9], [z, z + length], m);
            for zl in [z + 0.1, z + length - 0.2] {
                b.cuboid([x - 0.2, x + 0.2], [0.0, 0.42], [zl, zl + 0.1], m);
            }
        }
        _ => {
            let grey = b.tone([0.5, 0.52, 0.5], 0.15);
            let m = b.material(
                Kind::Misc,
                grey,
                Pattern::Grain {
                    scale: [5.0; 2],
                    amount: 0.2,
                },
            );
            let (w, h) = (b.rng.range(0.5, 1.0), b.rng.range(1.0, 1.5));
            b.cuboid([x - 0.2, x + 0.2], [0.0, h], [z, z + w], m);
        }
    }
}
