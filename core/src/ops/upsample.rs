//! The f32 convex combination of one neighbourhood (the walk is `net::upsample`): softmax of
//! the mask logits in f32 with libm's exp, as the trainer's Burn ops compute it.

/// −Σ_k softmax(logits)_k · f·nb_k.
pub fn convex(f: usize, nb: &[f32; 9], logits: &[f32; 9]) -> f32 {
    let scale = f as f32;
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut e = [0.0f32; 9];
    let mut sum = 0.0;
    for (e, &l) in e.iter_mut().zip(logits) {
        *e = libm::expf(l - max);
        sum += *e;
    }
    let up: f32 = e.iter().zip(nb).map(|(e, v)| e / sum * (v * scale)).sum();
    -up
}
