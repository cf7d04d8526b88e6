//! Parameter counts per component of the paper, for `s3m-train inspect`.

use crate::model::network::S3mNet;
use burn::store::ModuleSnapshot;

/// The component a parameter path belongs to: the paper's module names.
fn component(path: &str) -> &'static str {
    const PARTS: [(&str, &str); 9] = [
        ("stereo.encoder.matching", "matching head"),
        ("stereo.encoder.context", "context encoder"),
        ("stereo.encoder", "joint encoder"),
        ("encoder", "joint encoder"),
        ("stereo.update.motion", "motion encoder"),
        ("stereo.update", "GRU update operator"),
        ("ffa.disparity_encoder", "disparity encoder E^D"),
        ("ffa", "FFA remap/encode/fuse"),
        ("decoder", "dense-skip decoder"),
    ];
    PARTS
        .iter()
        .find(|(p, _)| path.starts_with(p))
        .map_or("other", |(_, name)| name)
}

/// Trainable parameters per component (BN running statistics are buffers, not counted), in
/// the order the network runs them, and the total.
pub fn parameters(model: &S3mNet) -> (Vec<(&'static str, usize)>, usize) {
    let mut rows: Vec<(&'static str, usize)> = Vec::new();
    for t in model.collect(None, None, false) {
        if t.name.ends_with("running_mean") || t.name.ends_with("running_var") {
            continue;
        }
        let n: usize = t.shape.iter().product();
        let c = component(&t.name);
        match rows.iter_mut().find(|(name, _)| *name == c) {
            Some(row) => row.1 += n,
            None => rows.push((c, n)),
        }
    }
    let total = rows.iter().map(|r| r.1).sum();
    (rows, total)
}
