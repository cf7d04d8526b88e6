//! `s3m-train import`: public weights written as a run at step 0, which `train --init`,
//! `export`, `eval` and the core take like any trained one. The run names no dataset and
//! cannot be continued with `--resume`; its `format` fixes the class table of its exports.

use crate::config::ModelConfig;
use crate::loss::LossConfig;
use crate::model::blocks::BatchStatistics;
use crate::model::network::S3mNet;
use crate::train::checkpoint::{self, State};
use crate::train::precision::TrainPrecision;
use crate::train::run::{Imports, OptimConfig, TrainConfig, TrainError, create_run};
use burn::optim::AdamWConfig;
use burn::tensor::Device;
use s3m_data::Format;
use std::path::{Path, PathBuf};

/// What an import reads.
#[derive(Debug, Clone)]
pub struct Import {
    /// The network the files are mapped onto (the preset's, with E^D in the ResNet file's
    /// geometry when there is one).
    pub model: ModelConfig,
    /// The label layout whose classes the semantic head predicts.
    pub format: Format,
    /// The weights no file gives (the semantic side, for a RAFT-Stereo file alone).
    pub seed: u64,
    pub raft_stereo: Option<PathBuf>,
    pub ed_init: Option<PathBuf>,
}

impl Import {
    /// The run's stored configuration: 0 steps, otherwise the trainer's defaults.
    fn config(&self) -> TrainConfig {
        TrainConfig {
            model: self.model.clone(),
            loss: LossConfig::default(),
            augment: None,
            optim: OptimConfig::default(),
            batch_statistics: BatchStatistics::Matching,
            init: None,
            raft_stereo: self.raft_stereo.clone(),
            ed_init: self.ed_init.clone(),
            steps: 0,
            batch: 1,
            accumulate: 1,
            precision: TrainPrecision::F32,
            seed: self.seed,
            data: PathBuf::new(),
            format: self.format,
            val_fraction: 0.0,
            val_every: 0,
            val_frames: 0,
            checkpoint_every: 0,
        }
    }
}

/// Maps the files onto the network and writes the run into `out`; its checkpoint folder.
pub fn write(import: &Import, out: &Path, device: &Device) -> Result<PathBuf, TrainError> {
    if import.raft_stereo.is_none() && import.ed_init.is_none() {
        return Err(TrainError::Config(
            "nothing to import: give --raft-stereo FILE, --ed-init FILE or both".into(),
        ));
    }
    let mut cfg = import.config();
    cfg.model
        .validate()
        .map_err(|e| TrainError::Config(e.to_string()))?;
    let imports = Imports::open(&mut cfg)?;
    device.seed(cfg.seed);
    let model = S3mNet::new(&cfg.model, device).map_err(|e| TrainError::Config(e.to_string()))?;
    // Mapped before the folder exists: a file that does not fit leaves nothing behind.
    let model = imports.load(model, &cfg)?;
    create_run(out, &cfg)?;
    let optim = AdamWConfig::new().init();
    Ok(checkpoint::save(
        out,
        &model,
        &optim,
        &State {
            step: 0,
            loss_scale: None,
        },
    )?)
}
