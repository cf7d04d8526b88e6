//! Weight export: a trained [`S3mNet`] as one s3m weight file (safetensors with the metadata
//! of docs/weights-format.md), which the core reads in place and any safetensors reader opens.
//!
//! - [`export`] builds the file in memory (f32 or f16), [`export_file`] writes it atomically.
//! - [`class_table`] picks the class names and colours from the run's dataset format.
//! - [`round_to_f16`] rounds a model's parameters and buffers through f16, so the trainer can
//!   run exactly the weights an f16 file holds (parity tests against the core).
//! - [`random_model`] writes a randomly initialised preset (test models).
//! - [`onnx`] writes a float file's network as an ONNX graph.

pub mod onnx;
mod random;
mod weights;

pub use random::{random_model, random_net};
pub(crate) use weights::{CHECKSUM_PLACEHOLDER, FileTensor, assemble};
pub use weights::{Exported, FORMAT_VERSION, export, export_with_summary};

use crate::config::ModelConfig;
use crate::model::network::S3mNet;
use burn::module::{Module, ModuleMapper, Param};
use burn::tensor::{Tensor, TensorData};
use s3m_core::classes::{CITYSCAPES_TRAIN, Class, VKITTI2};
use s3m_data::Format;
use s3m_data::output::replace_durably;
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// The float precision of a weight file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Precision {
    F32,
    /// IEEE binary16, rounded to nearest-even from the trained f32.
    F16,
}

impl Precision {
    pub const ALL: [Precision; 2] = [Precision::F32, Precision::F16];

    /// The `precision` metadata value and the command-line spelling.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F16 => "f16",
        }
    }

    /// The safetensors dtype of every tensor of a file at this precision.
    pub fn dtype(self) -> &'static str {
        match self {
            Precision::F32 => "F32",
            Precision::F16 => "F16",
        }
    }

    pub fn element_bytes(self) -> usize {
        match self {
            Precision::F32 => 4,
            Precision::F16 => 2,
        }
    }
}

impl fmt::Display for Precision {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Precision {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Precision::ALL
            .into_iter()
            .find(|p| p.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| format!("unknown precision `{s}` (f32 or f16)"))
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The model's class count does not match the label space of its dataset format.
    #[error(
        "the model has {model} classes but the {table} class table of {format} data has {table_len}; \
         the weight file needs one name and colour per logit"
    )]
    ClassCount {
        format: Format,
        table: &'static str,
        table_len: usize,
        model: usize,
    },
    #[error(transparent)]
    Write(#[from] s3m_data::DataError),
}

/// The class names and colours (in logit order) of a model trained on `format` data:
/// vKITTI2 → [`VKITTI2`] (15); KITTI 2015 / 2012 → the 19 Cityscapes train classes
/// [`CITYSCAPES_TRAIN`]. Formats without a label space of their own (FlyingThings3D,
/// Middlebury, list files) also get [`CITYSCAPES_TRAIN`]: 19 classes is what the trainer gives
/// such runs. An error if the model has another class count than the table.
pub fn class_table(format: Format, config: &ModelConfig) -> Result<&'static [Class], ExportError> {
    let (table, name): (&'static [Class], _) = match format {
        Format::Vkitti2 => (&VKITTI2, "VKITTI2"),
        Format::Kitti2015
        | Format::Kitti2012
        | Format::FlyingThings3d
        | Format::Middlebury
        | Format::List => (&CITYSCAPES_TRAIN, "CITYSCAPES_TRAIN"),
    };
    if table.len() != config.classes {
        return Err(ExportError::ClassCount {
            format,
            table: name,
            table_len: table.len(),
            model: config.classes,
        });
    }
    Ok(table)
}

/// What [`export_file`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Written {
    pub path: PathBuf,
    pub tensors: usize,
    pub bytes: usize,
    pub checksum: u32,
}

/// Exports `model` and writes the file to `out` atomically: a temporary file in the same
/// folder, synced, then renamed over `out` (a reader never sees half a file).
pub fn export_file(
    model: &S3mNet,
    classes: &[Class],
    precision: Precision,
    out: &Path,
) -> Result<Written, ExportError> {
    let exported = export_with_summary(model, classes, precision);
    write_atomic(out, &exported.bytes)?;
    Ok(Written {
        path: out.to_path_buf(),
        tensors: exported.tensors,
        bytes: exported.bytes.len(),
        checksum: exported.checksum,
    })
}

/// Writes `bytes` to `out` durably through a temporary sibling ([`replace_durably`]).
pub fn write_atomic(out: &Path, bytes: &[u8]) -> Result<(), ExportError> {
    Ok(replace_durably(out, bytes)?)
}

/// The model's tensor names as the weight file holds them (ascending byte-wise order).
pub fn tensor_names(model: &S3mNet) -> Vec<String> {
    use burn::store::ModuleSnapshot;
    let mut names: Vec<String> = model
        .collect(None, None, false)
        .into_iter()
        .map(|t| t.name)
        .collect();
    names.sort();
    names
}

/// Rounds one value through IEEE f16 (nearest-even), as an f16 weight file stores it.
pub fn f16_round(v: f32) -> f32 {
    half::f16::from_f32(v).to_f32()
}

/// Rounds every float parameter and buffer (batch-norm running statistics included) through
/// f16, keeping ids, dtypes, devices and gradient requirements: the trainer then computes
/// with exactly the weights of the model's f16 file.
pub fn round_to_f16(model: S3mNet) -> S3mNet {
    model.map(&mut F16Rounder)
}

struct F16Rounder;

impl ModuleMapper for F16Rounder {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        param.map(|t| {
            let (device, dtype, shape) = (t.device(), t.dtype(), t.shape());
            let grad = t.is_require_grad();
            let values: Vec<f32> = t
                .into_data()
                .try_into_vec_as::<f32>()
                .expect("a float tensor reads as f32")
                .into_iter()
                .map(f16_round)
                .collect();
            let out = Tensor::<D>::from_data(TensorData::new(values, shape), (&device, dtype));
            if grad { out.require_grad() } else { out }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Preset;
    use burn::tensor::Device;
    use std::collections::HashSet;
    use std::fs;

    /// The format's metadata keys, as the core reads them.
    const KEYS: [&str; 10] = s3m_core::file::METADATA_KEYS;

    fn tiny(classes: usize) -> S3mNet {
        S3mNet::new(&Preset::Tiny.config(classes), &Device::flex()).unwrap()
    }

    /// Adds 1/3 to every parameter and buffer, so that (almost) none is f16-representable,
    /// the batch-norm statistics (0 and 1 at init) included.
    struct Shift;
    impl ModuleMapper for Shift {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            param.map(|t| t.add_scalar(1.0 / 3.0))
        }
    }

    fn values_f32(model: &S3mNet) -> Vec<(String, Vec<usize>, Vec<f32>)> {
        weights::tensors(model)
    }

    fn metadata(file: &[u8]) -> std::collections::HashMap<String, String> {
        let (_, meta) = ::safetensors::SafeTensors::read_metadata(file).unwrap();
        meta.metadata().clone().unwrap()
    }

    /// The checksum recomputed independently: the digits located after `crc32:` in the
    /// header, the CRC of the file without them.
    fn check_crc(file: &[u8]) {
        let stored = metadata(file)["checksum"].clone();
        let hex = stored.strip_prefix("crc32:").unwrap();
        assert_eq!(hex.len(), 8);
        assert!(
            hex.bytes()
                .all(|b| b.is_ascii_hexdigit() && !b.is_ascii_uppercase())
        );
        let needle = format!("\"crc32:{hex}\"");
        let at = file
            .windows(needle.len())
            .position(|w| w == needle.as_bytes())
            .unwrap()
            + "\"crc32:".len();
        let mut h = crc32fast::Hasher::new();
        h.update(&file[..at]);
        h.update(&file[at + 8..]);
        assert_eq!(format!("{:08x}", h.finalize()), hex);
    }

    fn check_file(model: &S3mNet, file: &[u8], precision: Precision) {
        let n = u64::from_le_bytes(file[..8].try_into().unwrap()) as usize;
        assert!((8 + n).is_multiple_of(8), "header length {n}");
        let header = std::str::from_utf8(&file[8..8 + n]).unwrap();
        assert!(header.starts_with("{\"__metadata__\":{\"checksum\":\"crc32:"));
        let st = ::safetensors::SafeTensors::deserialize(file).unwrap();
        let expected = values_f32(model);
        assert_eq!(st.len(), expected.len());
        let mut names: Vec<&str> = st.names();
        names.sort();
        assert_eq!(
            names,
            expected.iter().map(|t| t.0.as_str()).collect::<Vec<_>>()
        );
        assert_eq!(
            tensor_names(model),
            expected.iter().map(|t| t.0.clone()).collect::<Vec<_>>()
        );

        // Offsets: ascending name order, contiguous, ending at the file's end.
        let (_, meta) = ::safetensors::SafeTensors::read_metadata(file).unwrap();
        let mut end = 0;
        for (name, _, _) in &expected {
            let info = meta.info(name).unwrap();
            assert_eq!(info.data_offsets.0, end, "{name}");
            end = info.data_offsets.1;
        }
        assert_eq!(8 + n + end, file.len());

        for (name, shape, values) in &expected {
            let view = st.tensor(name).unwrap();
            assert_eq!(view.shape(), shape.as_slice(), "{name}");
            let bytes: Vec<u8> = match precision {
                Precision::F32 => {
                    assert_eq!(view.dtype(), ::safetensors::Dtype::F32);
                    values.iter().flat_map(|v| v.to_le_bytes()).collect()
                }
                Precision::F16 => {
                    assert_eq!(view.dtype(), ::safetensors::Dtype::F16);
                    values
                        .iter()
                        .flat_map(|&v| half::f16::from_f32(v).to_le_bytes())
                        .collect()
                }
            };
            assert!(view.data() == bytes.as_slice(), "{name}");
        }

        let meta = metadata(file);
        assert_eq!(
            meta.keys().map(String::as_str).collect::<HashSet<_>>(),
            HashSet::from(KEYS)
        );
        assert_eq!(meta["format"], "s3m");
        assert_eq!(meta["format_version"], "1");
        assert_eq!(meta["precision"], precision.name());
        assert_eq!(meta["integer_scheme"], "none");
        let config: ModelConfig = serde_json::from_str(&meta["config"]).unwrap();
        assert_eq!(&config, model.config());
        let classes: Vec<String> = serde_json::from_str(&meta["classes"]).unwrap();
        assert_eq!(classes.len(), model.config().classes);
        let colors: Vec<[u8; 3]> = serde_json::from_str(&meta["class_colors"]).unwrap();
        assert_eq!(colors.len(), classes.len());
        let norm: serde_json::Value = serde_json::from_str(&meta["input_normalisation"]).unwrap();
        assert_eq!(norm["layout"], "rgb8");
        assert_eq!(norm["scale"].as_f64().unwrap() as f32, 2.0f32 / 255.0);
        assert_eq!(norm["offset"].as_f64().unwrap(), -1.0);
        assert_eq!(meta["norm_epsilon"].parse::<f64>().unwrap(), 1e-5);
        check_crc(file);
    }

    #[test]
    fn export_files_open_with_the_reference_reader_and_hold_the_model() {
        let model = tiny(15).map(&mut Shift);
        for precision in Precision::ALL {
            let file = export(&model, &VKITTI2, precision);
            check_file(&model, &file, precision);
            assert_eq!(export(&model, &VKITTI2, precision), file, "deterministic");
            if precision == Precision::F32 {
                let meta = metadata(&file);
                for k in KEYS {
                    println!("{k} = {}", meta[k]);
                }
            }
        }
        let names = tensor_names(&model);
        for name in [
            "stereo.encoder.stem.conv.weight",
            "stereo.encoder.stem.norm.batch.gamma",
            "stereo.encoder.stem.norm.batch.running_var",
        ] {
            assert!(names.iter().any(|n| n == name), "{name} in {names:?}");
        }
    }

    #[test]
    fn every_single_bit_flip_is_detected_by_the_checksum() {
        let file = export(&tiny(19), &CITYSCAPES_TRAIN, Precision::F16);
        let stored = metadata(&file)["checksum"].clone();
        let at = file
            .windows(stored.len())
            .position(|w| w == stored.as_bytes())
            .unwrap()
            + "crc32:".len();
        let stored = u32::from_str_radix(&stored["crc32:".len()..], 16).unwrap();
        // Flips outside the digits (a sample of positions across the length prefix, the
        // header and the data) change the recomputed CRC.
        for pos in (0..file.len())
            .step_by(97)
            .filter(|p| !(at..at + 8).contains(p))
        {
            let mut bad = file.clone();
            bad[pos] ^= 1 << (pos % 8);
            assert_ne!(weights::crc_without(&bad, at), stored, "byte {pos}");
        }
    }

    #[test]
    fn round_to_f16_makes_every_value_f16_representable() {
        let model = tiny(5).map(&mut Shift);
        let before = values_f32(&model);
        let rounded = round_to_f16(model.clone());
        let after = values_f32(&rounded);
        assert_eq!(before.len(), after.len());
        let mut changed = 0;
        for ((name, shape, b), (name2, shape2, a)) in before.iter().zip(&after) {
            assert_eq!((name, shape), (name2, shape2));
            for (&b, &a) in b.iter().zip(a) {
                assert_eq!(a, f16_round(b), "{name}");
                assert_eq!(f16_round(a), a, "{name}");
                changed += usize::from(a != b);
            }
        }
        assert!(changed > 0);
        let running: Vec<_> = after
            .iter()
            .filter(|t| t.0.ends_with("running_var"))
            .collect();
        assert!(!running.is_empty());
        assert!(
            running
                .iter()
                .all(|t| t.2.iter().all(|&v| v == f16_round(4.0 / 3.0)))
        );
        // The f16 file of the rounded model is the f16 file of the model, and the rounded
        // model's f32 file holds exactly those values.
        let classes = &VKITTI2[..5];
        assert_eq!(
            export(&rounded, classes, Precision::F16),
            export(&model, classes, Precision::F16)
        );
        check_file(
            &rounded,
            &export(&rounded, classes, Precision::F32),
            Precision::F32,
        );
    }

    #[test]
    fn the_class_table_follows_the_format_and_must_match_the_model() {
        let t = |format, classes| class_table(format, &Preset::Tiny.config(classes));
        assert_eq!(t(Format::Vkitti2, 15).unwrap(), &VKITTI2);
        assert_eq!(t(Format::Kitti2015, 19).unwrap(), &CITYSCAPES_TRAIN);
        assert_eq!(t(Format::Kitti2012, 19).unwrap(), &CITYSCAPES_TRAIN);
        assert_eq!(t(Format::FlyingThings3d, 19).unwrap(), &CITYSCAPES_TRAIN);
        let e = t(Format::Vkitti2, 19).unwrap_err().to_string();
        assert!(
            e.contains("19 classes") && e.contains("VKITTI2") && e.contains("15"),
            "{e}"
        );
        let e = t(Format::Kitti2015, 15).unwrap_err().to_string();
        assert!(e.contains("15 classes") && e.contains("has 19"), "{e}");
    }

    #[test]
    fn export_file_writes_atomically_and_names_the_file_on_errors() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("model.safetensors");
        let model = tiny(15);
        fs::write(&out, b"old").unwrap();
        let w = export_file(&model, &VKITTI2, Precision::F32, &out).unwrap();
        let file = fs::read(&out).unwrap();
        assert_eq!(file, export(&model, &VKITTI2, Precision::F32));
        assert_eq!(
            (w.bytes, w.tensors),
            (file.len(), tensor_names(&model).len())
        );
        assert_eq!(
            metadata(&file)["checksum"],
            format!("crc32:{:08x}", w.checksum)
        );
        let entries: Vec<_> = fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(entries.len(), 1, "no temporary file is left");

        let missing = dir.path().join("no-such-folder").join("m.safetensors");
        let e = export_file(&model, &VKITTI2, Precision::F16, &missing)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no-such-folder/m.safetensors"), "{e}");
    }

    /// What `s3m-train export` does, from a run folder written by the trainer's checkpointing:
    /// the burnpack round trip keeps every value, so the file equals the in-memory export.
    #[test]
    fn a_saved_checkpoint_exports_the_same_file() {
        use crate::train::checkpoint::{self, State};
        use crate::train::precision::TrainPrecision;
        use crate::train::run::{OptimConfig, TrainConfig, load_model};
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("run");
        let cfg = TrainConfig {
            model: Preset::Tiny.config(19),
            loss: crate::loss::LossConfig::default(),
            augment: None,
            optim: OptimConfig::default(),
            batch_statistics: crate::model::blocks::BatchStatistics::Matching,
            init: None,
            raft_stereo: None,
            ed_init: None,
            steps: 1,
            batch: 1,
            accumulate: 1,
            precision: TrainPrecision::F32,
            seed: 0,
            data: dir.path().join("data"),
            format: Format::Kitti2015,
            val_fraction: 0.1,
            val_every: 0,
            val_frames: 1,
            checkpoint_every: 1,
        };
        let mut stored = serde_json::to_value(&cfg).unwrap();
        stored.as_object_mut().unwrap().remove("batch_statistics");
        let stored: TrainConfig = serde_json::from_value(stored).unwrap();
        assert_eq!(
            stored.batch_statistics,
            crate::model::blocks::BatchStatistics::Fixed,
            "a run stored before the field resumes the way it trained"
        );
        fs::create_dir_all(&run).unwrap();
        fs::write(run.join("config.json"), serde_json::to_vec(&cfg).unwrap()).unwrap();
        let model = S3mNet::new(&cfg.model, &Device::flex())
            .unwrap()
            .map(&mut Shift);
        let optim = burn::optim::AdamWConfig::new().init();
        let ckpt = checkpoint::save(
            &run,
            &model,
            &optim,
            &State {
                step: 1,
                loss_scale: None,
            },
        )
        .unwrap();
        for path in [&run, &ckpt] {
            let (loaded, cfg) = load_model(path, &Device::flex()).unwrap();
            let classes = class_table(cfg.format, loaded.config()).unwrap();
            assert_eq!(classes, &CITYSCAPES_TRAIN);
            for precision in Precision::ALL {
                assert_eq!(
                    export(&loaded, classes, precision),
                    export(&model, classes, precision)
                );
            }
        }
    }

    #[test]
    fn precisions_parse_and_print() {
        for p in Precision::ALL {
            assert_eq!(p.name().parse::<Precision>(), Ok(p));
            assert_eq!(p.to_string(), p.name());
        }
        assert_eq!("F16".parse::<Precision>(), Ok(Precision::F16));
        assert!(
            "int8"
                .parse::<Precision>()
                .unwrap_err()
                .contains("f32 or f16")
        );
    }
}
