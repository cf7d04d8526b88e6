//! Procedural textures fixed in world space.
//!
//! A pattern is a function of two surface coordinates (a, b) in metres, evaluated at the 3-D hit
//! point, so both cameras see the same texture on the same point. Every pattern is box-filtered
//! over the pixel's footprint (fa, fb metres along a and b): finer detail fades to its mean
//! instead of aliasing, which would make the two views disagree.

use super::kind::Kind;
use super::random::{cell, lattice};

/// Linear colour, 1.0 = white.
pub type Rgb = [f32; 3];

#[derive(Debug, Clone, Copy)]
pub enum Pattern {
    /// Uniform colour: the texture-less surfaces stereo matching fails on.
    Flat,
    /// Value-noise grain: `amount` relative contrast, coarsest cells `scale` per metre along
    /// (a, b); anisotropic scales give streaks (tyre wear along a road).
    Grain { scale: [f32; 2], amount: f32 },
    /// Running-bond bricks or paving slabs of `size` (a, b) metres with mortar joints.
    Bricks {
        size: [f32; 2],
        joint: f32,
        mortar: Rgb,
    },
    /// A grid of windows (repetitive) over a plastered wall; `size` within `period`; a door
    /// from the ground in about a third of the columns.
    Windows {
        period: [f32; 2],
        size: [f32; 2],
        glass: Rgb,
    },
    /// Leaves: the colour darkened towards `shade` by coarse and fine noise.
    Foliage { shade: Rgb },
    /// Stripes along a at `period` in b (guard-rail grooves, stacked panels).
    Stripes { period: f32, width: f32, dark: Rgb },
    /// A round traffic-sign face: `ring` border around (a, b) = `centre`, `radius` metres.
    Sign {
        centre: [f32; 2],
        radius: f32,
        ring: Rgb,
    },
    /// Natural-image statistics: eight octaves of value noise from `scale` cells per metre,
    /// amplitude halving as frequency doubles (the 1/f amplitude spectrum of photographs), in
    /// brightness and, independently, in hue towards `tint`.
    Natural { scale: f32, amount: f32, tint: Rgb },
    /// A checkerboard of `size`-metre squares of the colour and `dark`.
    Checks { size: f32, dark: Rgb },
    /// Blobs of `other` where coarse noise from `scale` cells per metre exceeds 0, with soft
    /// edges.
    Blobs { scale: f32, other: Rgb },
    /// Text-like marks: lines of `line` metres' pitch holding strokes of random widths in
    /// `ink`, some cells blank, like print or graffiti.
    Marks { line: f32, ink: Rgb },
}

/// What a primitive is made of.
#[derive(Debug, Clone, Copy)]
pub struct Material {
    pub kind: Kind,
    pub color: Rgb,
    pub pattern: Pattern,
    /// Decorrelates the noise of different objects.
    pub seed: u32,
    /// Lamps shine with their own colour, unaffected by the sun.
    pub emissive: bool,
    /// Strength of the sun's specular highlight (0: matte).
    pub gloss: f32,
}

impl Material {
    pub fn new(kind: Kind, color: Rgb, pattern: Pattern, seed: u32) -> Material {
        Material {
            kind,
            color,
            pattern,
            seed,
            emissive: false,
            gloss: 0.0,
        }
    }
}

/// A texture lookup: surface coordinates and the pixel footprint along each, metres.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub a: f32,
    pub b: f32,
    pub fa: f32,
    pub fb: f32,
}

impl Sample {
    /// The larger footprint, for isotropic detail.
    fn footprint(&self) -> f32 {
        self.fa.max(self.fb)
    }
}

pub fn albedo(m: &Material, s: &Sample) -> Rgb {
    let grain =
        |scale: [f32; 2], amount: f32| scaled(m.color, 1.0 + amount * fbm(m.seed, s, scale, 3));
    match m.pattern {
        Pattern::Flat => m.color,
        Pattern::Grain { scale, amount } => grain(scale, amount),
        Pattern::Bricks {
            size,
            joint,
            mortar,
        } => {
            let row = floor(s.b / size[1]);
            let shift = if row as i32 % 2 == 0 {
                0.0
            } else {
                0.5 * size[0]
            };
            let col = floor((s.a + shift) / size[0]);
            // Per-brick tint, faded out where a pixel spans several bricks.
            let lod = fade(s.footprint() / size[1].min(size[0]));
            let tint = 1.0 + 0.25 * lod * (lattice(m.seed, col as i32, row as i32) - 0.5);
            let brick = scaled(grain([8.0; 2], 0.2), tint);
            let across = lines(s.b, size[1], joint, s.fb);
            let along = lines(s.a + shift, size[0], joint, s.fa);
            mix(brick, mortar, 1.0 - (1.0 - across) * (1.0 - along))
        }
        Pattern::Windows {
            period,
            size,
            glass,
        } => {
            let wall = grain([3.0; 2], 0.15);
            // Lines centred on the window centres; the first row starts 1 m above the ground.
            let b = s.b - 1.0 - 0.5 * size[1];
            let cover = lines(s.a, period[0], size[0], s.fa) * lines(b, period[1], size[1], s.fb);
            let col = floor(s.a / period[0] + 0.5) as i32;
            let row = floor(b / period[1] + 0.5) as i32;
            let lit = 0.6 + 0.8 * lattice(m.seed, col, row) * fade(s.footprint() / period[0]);
            let facade = mix(wall, scaled(glass, lit), cover);
            if lattice(m.seed ^ 5, col, 0) >= 0.35 {
                return facade;
            }
            let across = band(s.a - col as f32 * period[0], -0.5, 0.5, s.fa);
            let door = across * band(s.b, 0.0, 2.2, s.fb);
            mix(facade, scaled(glass, 0.45), door)
        }
        Pattern::Foliage { shade } => {
            let n = fbm(m.seed, s, [1.5; 2], 3);
            mix(m.color, shade, (0.5 + 1.6 * n).clamp(0.0, 1.0))
        }
        Pattern::Stripes {
            period,
            width,
            dark,
        } => mix(grain([6.0; 2], 0.1), dark, lines(s.b, period, width, s.fb)),
        Pattern::Sign {
            centre,
            radius,
            ring,
        } => {
            let r = ((s.a - centre[0]).powi(2) + (s.b - centre[1]).powi(2)).sqrt();
            let f = s.footprint();
            mix(m.color, ring, band(r, 0.82 * radius, 2.0 * radius, f))
        }
        Pattern::Natural {
            scale,
            amount,
            tint,
        } => {
            let hue = (0.5 + fbm(m.seed ^ 3, s, [0.5 * scale; 2], 8)).clamp(0.0, 1.0);
            scaled(
                mix(m.color, tint, hue),
                1.0 + amount * fbm(m.seed, s, [scale; 2], 8),
            )
        }
        Pattern::Checks { size, dark } => {
            // The box filter of a product of two square waves is the product of their filters.
            let (ca, cb) = (
                lines(s.a, 2.0 * size, size, s.fa),
                lines(s.b, 2.0 * size, size, s.fb),
            );
            mix(m.color, dark, ca + cb - 2.0 * ca * cb)
        }
        Pattern::Blobs { scale, other } => {
            let n = fbm(m.seed, s, [scale; 2], 4);
            mix(
                grain([4.0 * scale; 2], 0.15),
                other,
                (0.5 + 6.0 * n).clamp(0.0, 1.0),
            )
        }
        Pattern::Marks { line, ink } => {
            // A row is one text line: strokes fill its middle 60 %; a cell is one glyph wide.
            let row = floor(s.b / line);
            let glyph = 0.6 * line;
            let col = floor(s.a / glyph);
            let r = lattice(m.seed, col as i32, row as i32);
            let width = glyph * (0.15 + 0.5 * r);
            let on = if r < 0.25 { 0.0 } else { 1.0 };
            let across = band(s.b - row * line, 0.2 * line, 0.8 * line, s.fb);
            let along = band(
                s.a - col * glyph,
                0.5 * (glyph - width),
                0.5 * (glyph + width),
                s.fa,
            );
            // Past the Nyquist limit the strokes fade to their mean cover.
            let detail = fade(s.footprint() / glyph);
            let cover = detail * on * across * along + (1.0 - detail) * 0.25;
            mix(grain([2.0 / line; 2], 0.1), ink, cover)
        }
    }
}

/// Noise with mean 0 and a range of about ±0.5: `octaves` of value noise from `scale` cells per
/// metre along (a, b), each doubling the frequency and halving the amplitude, fading out before
/// it aliases along either axis.
pub fn fbm(seed: u32, s: &Sample, scale: [f32; 2], octaves: u32) -> f32 {
    let (mut sum, mut k, mut amp) = (0.0, 1.0, 0.5);
    for octave in 0..octaves {
        let (fa, fb) = (scale[0] * k, scale[1] * k);
        let w = fade((fa * s.fa).max(fb * s.fb));
        if w == 0.0 {
            break;
        }
        sum += amp * w * (value(seed.wrapping_add(octave), s.a * fa, s.b * fb) - 0.5);
        k *= 2.0;
        amp *= 0.5;
    }
    2.0 * sum
}

/// Weight of a detail of `r` cycles per pixel: 1 below 0.25, 0 from 0.5 on (Nyquist).
fn fade(r: f32) -> f32 {
    ((0.5 - r) * 4.0).clamp(0.0, 1.0)
}

/// Smoothly interpolated lattice noise in [0, 1).
fn value(seed: u32, x: f32, y: f32) -> f32 {
    let (xf, yf) = (floor(x), floor(y));
    let smooth = |t: f32| t * t * (3.0 - 2.0 * t);
    let (tx, ty) = (smooth(x - xf), smooth(y - yf));
    let [a, b, c, d] = cell(seed, xf as i32, yf as i32);
    let (r0, r1) = (a + (b - a) * tx, c + (d - c) * tx);
    r0 + (r1 - r0) * ty
}

/// `x.floor()` without a libm call (std only inlines it with SSE4.1); exact for |x| < 2³¹,
/// far beyond any scene coordinate times texture frequency.
fn floor(x: f32) -> f32 {
    let t = x as i32 as f32;
    if t > x { t - 1.0 } else { t }
}

/// Fraction of the footprint [x − f/2, x + f/2] covered by lines of `width` centred on the
/// multiples of `period`: the exact box filter, through the integral of the line pattern.
pub fn lines(x: f32, period: f32, width: f32, f: f32) -> f32 {
    let covered = |y: f32| {
        let y = y + 0.5 * width;
        let k = floor(y / period);
        k * width + (y - k * period).min(width)
    };
    let f = f.max(1e-4);
    ((covered(x + 0.5 * f) - covered(x - 0.5 * f)) / f).clamp(0.0, 1.0)
}

/// Fraction of the footprint around `x` inside [lo, hi].
pub fn band(x: f32, lo: f32, hi: f32, f: f32) -> f32 {
    let f = f.max(1e-4);
    ((x + 0.5 * f).min(hi) - (x - 0.5 * f).max(lo)).max(0.0) / f
}

pub fn mix(a: Rgb, b: Rgb, t: f32) -> Rgb {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

pub fn scaled(c: Rgb, s: f32) -> Rgb {
    [c[0] * s, c[1] * s, c[2] * s]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_coverage_is_the_box_filter() {
        // Point samples: inside a 0.2-wide line around 1.0, outside between lines.
        assert!((lines(1.05, 1.0, 0.2, 1e-3) - 1.0).abs() < 1e-3);
        assert!(lines(1.5, 1.0, 0.2, 1e-3).abs() < 1e-3);
        // A footprint of whole periods sees the mean, wherever it lies.
        for x in [0.0, 0.3, 7.77] {
            assert!((lines(x, 1.0, 0.2, 3.0) - 0.2).abs() < 1e-4);
        }
        // Half the footprint over the line's edge.
        assert!((lines(1.1, 1.0, 0.2, 0.1) - 0.5).abs() < 1e-4);
        assert!((band(0.5, 0.0, 1.0, 4.0) - 0.25).abs() < 1e-6);
    }

    #[test]
    fn fine_noise_fades_to_its_mean_far_away() {
        let near = Sample {
            a: 3.3,
            b: 1.7,
            fa: 0.001,
            fb: 0.001,
        };
        let far = Sample {
            fa: 10.0,
            fb: 10.0,
            ..near
        };
        assert_ne!(fbm(1, &near, [4.0; 2], 3), 0.0);
        assert_eq!(fbm(1, &far, [4.0; 2], 3), 0.0);
        // Streaks along b survive a long footprint along b.
        let grazing = Sample { fb: 2.0, ..near };
        assert_eq!(fbm(1, &grazing, [4.0; 2], 3), 0.0);
        assert_ne!(fbm(1, &grazing, [4.0, 0.05], 3), 0.0);
    }
}
