//! Test helpers: a seeded PRNG (SplitMix64) and random maps with the edge values the scheme
//! tests need (−128, 127, zero points).

/// Runs `n` cases on one seeded generator, each told its number (for failure messages).
pub fn cases(seed: u64, n: usize, mut case: impl FnMut(&mut Rng, usize)) {
    let mut rng = Rng::new(seed);
    for i in 0..n {
        case(&mut rng, i);
    }
}

/// SplitMix64: small, seeded, good enough to draw shapes and values.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xD1B5_4A32_D192_ED03)
    }

    pub fn u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A [c, h, w] shape, each side drawn from its inclusive range.
    pub fn dims(&mut self, c: [i64; 2], h: [i64; 2], w: [i64; 2]) -> (usize, usize, usize) {
        let mut side = |[lo, hi]: [i64; 2]| self.range(lo, hi) as usize;
        (side(c), side(h), side(w))
    }

    pub fn i64(&mut self) -> i64 {
        self.u64() as i64
    }

    /// Uniform in 0..n (n > 0).
    pub fn below(&mut self, n: u64) -> u64 {
        self.u64() % n
    }

    /// Uniform in lo..=hi.
    pub fn range(&mut self, lo: i64, hi: i64) -> i64 {
        lo + (self.u64() % ((hi - lo) as u64 + 1)) as i64
    }

    /// An i8 that is an edge value (−128, 127, −127, 0, `zero`) a quarter of the time.
    pub fn i8_edgy(&mut self, zero: i32) -> i8 {
        match self.below(8) {
            0 => -128,
            1 => 127,
            2 => zero as i8,
            3 => [-127, 0, 1, -1][self.below(4) as usize],
            _ => self.u64() as i8,
        }
    }

    pub fn i16_edgy(&mut self) -> i16 {
        match self.below(8) {
            0 => i16::MIN,
            1 => i16::MAX,
            2 => 0,
            _ => self.u64() as i16,
        }
    }
}
