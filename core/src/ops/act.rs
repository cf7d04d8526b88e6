//! The activations of the f32 network (applied in place with `Arena::map` / `Arena::zip`).

pub fn relu(v: f32) -> f32 {
    v.max(0.0)
}

/// burn-flex's form: exp of a non-positive argument only, so neither side overflows.
pub fn sigmoid(v: f32) -> f32 {
    if v >= 0.0 {
        1.0 / (1.0 + libm::expf(-v))
    } else {
        let e = libm::expf(v);
        e / (1.0 + e)
    }
}

pub fn tanh(v: f32) -> f32 {
    libm::tanhf(v)
}
