//! Cars, vans and trucks: boxes for body, cabin and cargo, cylinders for wheels.

use super::super::builder::Builder;
use super::super::kind::Kind;
use super::super::primitives::Axis;
use super::super::texture::{Pattern, Rgb};

const GLASS: Rgb = [0.07, 0.09, 0.12];
const RUBBER: Rgb = [0.05, 0.05, 0.05];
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
/// A car, van or truck whose near end is at `z` (its rear, or its front when `oncoming`);
/// returns its length.
pub fn vehicle(b: &mut Builder, kind: Kind, x: f64, z: f64, oncoming: bool) -> f64 {
    let paint = b.rng.pick(&PAINTS);
    let paint = b.tone(paint, 0.1);
    let mut body = b.material(
        kind,
        paint,
        Pattern::Grain {
            scale: [2.0; 2],
            amount: 0.06,
        },
    );
    // Lacquer and glass reflect the sun: highlights that differ between the views.
    body.gloss = b.rng.range(0.3, 0.8) as f32;
    // Nearly texture-less: a faint smudge at most.
    let mut glass = b.material(
        kind,
        GLASS,
        Pattern::Grain {
            scale: [0.8; 2],
            amount: 0.5,
        },
    );
    glass.gloss = 0.9;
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
