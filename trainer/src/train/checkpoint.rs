//! Checkpoints that survive a kill at any moment: each one is written into a temporary folder,
//! renamed into place, and only then named by the `latest` file (itself replaced by rename).
//! A run killed mid-write resumes from the previous complete checkpoint.

use super::precision::LossScale;
use burn::module::Module;
use burn::optim::ModuleOptimizer;
use serde::{Deserialize, Serialize};
use std::fs;
use std::path::{Path, PathBuf};

/// Checkpoints kept on disk (older ones are pruned).
const KEEP: usize = 2;

/// What a checkpoint records besides the weights and the optimiser state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Steps completed.
    pub step: usize,
    /// f16 training's loss scale after that step (checkpoints of other runs, and those
    /// written before mixed precision, have none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_scale: Option<LossScale>,
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Format { path: PathBuf, message: String },
    #[error(transparent)]
    Write(#[from] s3m_data::DataError),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn format_err(path: &Path, message: impl ToString) -> CheckpointError {
    CheckpointError::Format {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

/// Writes `bytes` to `path` durably through a temporary sibling and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CheckpointError> {
    Ok(s3m_data::output::replace_durably(path, bytes)?)
}

fn dir_name(step: usize) -> String {
    format!("step_{step:08}")
}

/// Saves model, optimiser and state as checkpoint `state.step` of the run in `run`.
pub fn save<M: Module>(
    run: &Path,
    model: &M,
    optim: &ModuleOptimizer,
    state: &State,
) -> Result<PathBuf, CheckpointError> {
    let root = run.join("checkpoints");
    let name = dir_name(state.step);
    let tmp = root.join(format!(".{name}.partial"));
    let _ = fs::remove_dir_all(&tmp);
    fs::create_dir_all(&tmp).map_err(io(&tmp))?;
    let model_path = tmp.join("model.bpk");
    // valid() folds the batch norms' pending running-statistics update into the stored value
    // first; saved without it, a resumed run would lose one batch's statistics.
    model
        .valid()
        .save_file(&model_path)
        .map_err(|e| format_err(&model_path, e))?;
    let optim_path = tmp.join("optim.bpk");
    optim
        .save(&optim_path)
        .map_err(|e| format_err(&optim_path, e))?;
    let state_path = tmp.join("state.json");
    let json = serde_json::to_vec_pretty(state).map_err(|e| format_err(&state_path, e))?;
    write_atomic(&state_path, &json)?;
    let dir = root.join(&name);
    let _ = fs::remove_dir_all(&dir);
    fs::rename(&tmp, &dir).map_err(io(&dir))?;
    write_atomic(&run.join("latest"), name.as_bytes())?;
    prune(&root, &name)?;
    Ok(dir)
}

fn prune(root: &Path, newest: &str) -> Result<(), CheckpointError> {
    let mut done: Vec<String> = fs::read_dir(root)
        .map_err(io(root))?
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with("step_") && n.as_str() <= newest)
        .collect();
    done.sort();
    for old in done.iter().rev().skip(KEEP) {
        let _ = fs::remove_dir_all(root.join(old));
    }
    Ok(())
}

/// The newest complete checkpoint of a run, or `None` when it has none yet.
pub fn latest(run: &Path) -> Result<Option<PathBuf>, CheckpointError> {
    let pointer = run.join("latest");
    match fs::read_to_string(&pointer) {
        Ok(name) => {
            let dir = run.join("checkpoints").join(name.trim());
            if dir.join("state.json").is_file() {
                Ok(Some(dir))
            } else {
                Err(format_err(
                    &pointer,
                    format!("names {} which is incomplete or missing", dir.display()),
                ))
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(io(&pointer)(e)),
    }
}

/// Loads a checkpoint folder into `model` and `optim`.
pub fn load<M: Module>(
    dir: &Path,
    model: M,
    optim: ModuleOptimizer,
) -> Result<(M, ModuleOptimizer, State), CheckpointError> {
    let state_path = dir.join("state.json");
    let text = fs::read_to_string(&state_path).map_err(io(&state_path))?;
    let state: State = serde_json::from_str(&text).map_err(|e| format_err(&state_path, e))?;
    let model_path = dir.join("model.bpk");
    let model = model
        .try_load_file(&model_path)
        .map_err(|e| format_err(&model_path, e))?;
    let optim_path = dir.join("optim.bpk");
    let optim = optim
        .load(&optim_path)
        .map_err(|e| format_err(&optim_path, e))?;
    Ok((model, optim, state))
}
