//! The code as `cargo build --workspace` builds it: serde_json with `arbitrary_precision`
//! (firmware-sim/host's defmt-decoder asks for it, and features are unified over a build).
//! Reading the model config through serde's `flatten` failed under it ("invalid type: map,
//! expected f32"), so a workspace-built trainer could not read its own weight files.

use s3m_trainer::config::ModelConfig;

#[test]
fn this_build_has_the_workspace_builds_serde_json() {
    // Only arbitrary precision keeps a number's text as written.
    let v: serde_json::Value = serde_json::from_str("1.10").unwrap();
    assert_eq!(
        v.to_string(),
        "1.10",
        "tests/Cargo.toml asks for arbitrary_precision"
    );
}

#[test]
fn the_trainer_reads_the_config_of_a_bundled_model_as_the_core_does() {
    let path = s3m_tests::repo_root().join("models/edge-synthetic-f16.safetensors");
    let bytes = std::fs::read(&path).unwrap();
    let header = s3m_data::weights::Header::read(&path, &bytes).unwrap();
    let text = header.meta("config").unwrap();
    let cfg: ModelConfig = serde_json::from_str(text).unwrap_or_else(|e| panic!("{e}"));
    let mut table = s3m_core::TensorTable::new();
    let core = s3m_core::Model::new(&bytes, &mut table).unwrap();
    assert_eq!(&cfg.net, core.config());
    assert_eq!(cfg.preset, "edge");
    // And back: what the trainer writes, it reads.
    let again: ModelConfig = serde_json::from_str(&serde_json::to_string(&cfg).unwrap()).unwrap();
    assert_eq!(again, cfg);
}
