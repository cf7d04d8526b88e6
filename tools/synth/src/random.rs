//! Deterministic randomness: the scene generator's stream and the textures' lattice hashes.
//! Both derive from one integer mixer, so a (seed, frame) pair fixes every pixel.

/// SplitMix64's finaliser: a bijective mix with full avalanche.
pub const fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Random value of a 2-D integer lattice point under a texture seed, uniform in [0, 1).
/// Textures call this a dozen times per pixel, so it is table look-ups rather than a full
/// hash; the field repeats every 256 cells, metres to kilometres at texture frequencies.
pub fn lattice(seed: u32, i: i32, j: i32) -> f32 {
    VALUES[PERM[column(seed, i) + row(seed, j)] as usize]
}

/// The values at the corners (i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1) of a lattice cell,
/// as [`lattice`] gives them.
pub fn cell(seed: u32, i: i32, j: i32) -> [f32; 4] {
    let (c0, c1) = (column(seed, i), column(seed, i.wrapping_add(1)));
    let (r0, r1) = (row(seed, j), row(seed, j.wrapping_add(1)));
    [c0 + r0, c1 + r0, c0 + r1, c1 + r1].map(|k| VALUES[PERM[k] as usize])
}

fn column(seed: u32, i: i32) -> usize {
    PERM[(i as u32 ^ seed) as u8 as usize] as usize
}

fn row(seed: u32, j: i32) -> usize {
    (j as u32).wrapping_add(seed >> 8) as u8 as usize
}

/// A fixed shuffle of 0..=255, twice, so that `PERM[a] + b` needs no wrap.
static PERM: [u8; 512] = {
    let mut p = [0u8; 512];
    let mut i = 0;
    while i < 256 {
        p[i] = i as u8;
        i += 1;
    }
    // Fisher–Yates with the mixer as the random source.
    let mut i = 255;
    while i > 0 {
        let j = (mix64(i as u64) % (i as u64 + 1)) as usize;
        let t = p[i];
        p[i] = p[j];
        p[j] = t;
        i -= 1;
    }
    let mut i = 0;
    while i < 256 {
        p[256 + i] = p[i];
        i += 1;
    }
    p
};

static VALUES: [f32; 256] = {
    let mut v = [0f32; 256];
    let mut i = 0;
    while i < 256 {
        v[i] = (mix64(i as u64 ^ 0x5851_f42d_4c95_7f2d) >> 40) as f32 / (1u64 << 24) as f32;
        i += 1;
    }
    v
};

/// The random stream of one scene.
pub struct Rng(u64);

impl Rng {
    /// Stream of frame `index` under `seed`; frames are independent of each other.
    pub fn new(seed: u64, index: u32) -> Rng {
        Rng(mix64(seed ^ mix64(index as u64 + 0x632b_e59b_d9b4_e019)))
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        mix64(self.0)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// Uniform integer in lo..=hi.
    pub fn int(&mut self, lo: u32, hi: u32) -> u32 {
        lo + (self.next_u64() % (hi - lo + 1) as u64) as u32
    }

    pub fn pick<T: Copy>(&mut self, items: &[T]) -> T {
        items[(self.next_u64() % items.len() as u64) as usize]
    }

    pub fn seed32(&mut self) -> u32 {
        (self.next_u64() >> 32) as u32
    }
}
