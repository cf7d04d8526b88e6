//! How each kind of object is assembled from primitives, with random sizes and colours.
//! Positions are ground coordinates (x, z of the footprint; heights above the road).

use super::kind::Kind;
use super::primitives::Axis;
use super::scene::{Builder, NEAREST};
use super::texture::{Pattern, Rgb};

const GLASS: Rgb = [0.07, 0.09, 0.12];
const RUBBER: Rgb = [0.05, 0.05, 0.05];
const METAL: Rgb = [0.55, 0.57, 0.6];
const PAINTS: [Rgb; 9] = [
    [0.85, 0.85, 0.84],
    [0.58, 0.6, 0.62],
    [0.08, 0.08, 0.09],
    [0.62, 0.08, 0.07],
    [0.1, 0.18, 0.48],
    [0.24, 0.25, 0.27],
    [0.12, 0.3, 0.16],
    [0.78, 0.62, 0.1],
    [0.66, 0.6, 0.48],
];
const LEAVES: [Rgb; 4] = [
    [0.16, 0.34, 0.1],
    [0.22, 0.4, 0.12],
    [0.3, 0.42, 0.14],
    [0.12, 0.26, 0.12],
];

/// A car, van or truck whose near end is at `z` (its rear, or its front when `oncoming`);
/// returns its length.
pub fn vehicle(b: &mut Builder, kind: Kind, x: f64, z: f64, oncoming: bool) -> f64 {
    let paint = b.rng.pick(&PAINTS);
    let paint = b.tone(paint, 0.1);
    let body = b.material(
        kind,
        paint,
        Pattern::Grain {
            scale: [2.0; 2],
            amount: 0.06,
        },
    );
    // Nearly texture-less: a faint smudge at most.
    let glass = b.material(
        kind,
        GLASS,
        Pattern::Grain {
            scale: [0.8; 2],
            amount: 0.5,
        },
    );
    let (length, width, top, wheel) = match kind {
        Kind::Car => (
            b.rng.range(3.8, 4.8),
            b.rng.range(1.68, 1.9),
            b.rng.range(1.35, 1.55),
            0.32,
        ),
        Kind::Van => (
            b.rng.range(4.8, 5.8),
            b.rng.range(1.9, 2.05),
            b.rng.range(1.9, 2.4),
            0.36,
        ),
        _ => (b.rng.range(7.0, 11.0), 2.5, b.rng.range(3.4, 4.0), 0.5),
    };
    let (x0, x1) = (x - 0.5 * width, x + 0.5 * width);
    // Fraction of the length from the near end, either way round.
    let at = |f: f64| {
        if oncoming {
            z + f * length
        } else {
            z + (1.0 - f) * length
        }
    };
    match kind {
        Kind::Car => {
            let waist = top - b.rng.range(0.45, 0.6);
            b.cuboid([x0, x1], [0.3, waist], [z, z + length], body);
            b.cuboid(
                [x0 + 0.08, x1 - 0.08],
                [waist, top],
                [at(0.25), at(0.72)],
                glass,
            );
        }
        Kind::Van => {
            b.cuboid([x0, x1], [0.35, top], [z, z + length], body);
            // Windscreen or rear window on the visible end.
            b.cuboid(
                [x0 + 0.12, x1 - 0.12],
                [top - 0.8, top - 0.15],
                [z - 0.02, z + 0.3],
                glass,
            );
        }
        _ => {
            let cab = 2.3;
            let cargo = b
                .rng
                .pick(&[[0.85, 0.85, 0.85], [0.2, 0.3, 0.6], [0.6, 0.15, 0.1]]);
            let cargo = b.tone(cargo, 0.1);
            let panels = b.material(
                kind,
                cargo,
                Pattern::Stripes {
                    period: 0.35,
                    width: 0.05,
                    dark: cargo.map(|c| c * 0.7),
                },
            );
            let (c0, c1) = (at(0.0), at(cab / length));
            let (k0, k1) = (at(cab / length + 0.03), at(1.0));
            b.cuboid([x0 + 0.05, x1 - 0.05], [0.5, 3.0], [c0, c1], body);
            b.cuboid([x0, x1], [0.9, top], [k0, k1], panels);
            let chassis = b.material(kind, RUBBER, Pattern::Flat);
            b.cuboid([x0 + 0.3, x1 - 0.3], [0.5, 0.9], [c1, k1], chassis);
            if oncoming {
                b.cuboid(
                    [x0 + 0.15, x1 - 0.15],
                    [1.8, 2.7],
                    [z - 0.02, z + 0.2],
                    glass,
                );
            }
        }
    }
    let tyre = b.material(kind, RUBBER, Pattern::Flat);
    for f in [0.17, 0.83] {
        for wx in [x0 + 0.12, x1 - 0.12] {
            b.cylinder(Axis::X, [wx, wheel, at(f)], wheel, 0.12, tyre);
        }
    }
    let lamp_color = if oncoming {
        [0.95, 0.92, 0.8]
    } else {
        [0.75, 0.06, 0.05]
    };
    let lamp = b.material(kind, lamp_color, Pattern::Flat);
    let lamp_top = if kind == Kind::Car { top - 0.55 } else { 1.1 };
    for lx in [x0 + 0.1, x1 - 0.42] {
        b.cuboid(
            [lx, lx + 0.32],
            [lamp_top - 0.18, lamp_top],
            [z - 0.03, z + 0.1],
            lamp,
        );
    }
    let plate = b.material(kind, [0.9, 0.88, 0.75], Pattern::Flat);
    b.cuboid(
        [x - 0.26, x + 0.26],
        [0.45, 0.57],
        [z - 0.04, z + 0.1],
        plate,
    );
    length
}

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

/// The leaves of a tree.
pub fn crown(b: &mut Builder, at: [f64; 3], radii: [f64; 3]) {
    let leaves = b.rng.pick(&LEAVES);
    let leaves = b.tone(leaves, 0.15);
    let m = b.material(
        Kind::Tree,
        leaves,
        Pattern::Foliage {
            shade: leaves.map(|c| c * 0.45),
        },
    );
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
    let leaves = b.tone(leaves, 0.2);
    let m = b.material(
        Kind::Vegetation,
        leaves,
        Pattern::Foliage {
            shade: leaves.map(|c| c * 0.5),
        },
    );
    b.blob([x, 0.5 * r[1], z], r, m);
}

/// A trimmed hedge along z centred on `x`.
pub fn hedge(b: &mut Builder, x: f64, z: [f64; 2]) {
    let (depth, height) = (b.rng.range(0.6, 1.2), b.rng.range(0.8, 2.0));
    let leaves = b.rng.pick(&LEAVES);
    let leaves = b.tone(leaves, 0.15);
    let m = b.material(
        Kind::Vegetation,
        leaves,
        Pattern::Foliage {
            shade: leaves.map(|c| c * 0.55),
        },
    );
    b.cuboid([x - 0.5 * depth, x + 0.5 * depth], [0.0, height], z, m);
}

/// A grassy hill far away.
pub fn hill(b: &mut Builder, at: [f64; 3], radii: [f64; 3]) {
    let grass = b.tone([0.3, 0.4, 0.16], 0.15);
    let m = b.material(
        Kind::Terrain,
        grass,
        Pattern::Foliage {
            shade: grass.map(|c| c * 0.6),
        },
    );
    b.blob(at, radii, m);
}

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
