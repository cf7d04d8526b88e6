//! The s3m weight file (docs/weights-format.md): safetensors with the `__metadata__` the
//! core needs and a CRC-32 over everything but the checksum's own digits.

use super::Precision;
use crate::model::network::S3mNet;
use burn::nn::BatchNormConfig;
use burn::store::ModuleSnapshot;
use burn::tensor::TensorData;
use s3m_core::classes::Class;
use serde::Serialize;
use std::collections::BTreeMap;

/// `format_version` written (and the only one the core reads).
pub const FORMAT_VERSION: &str = "1";

/// The checksum's value before it is computed; the 8 zeros are patched in place.
pub(crate) const CHECKSUM_PLACEHOLDER: &str = "crc32:00000000";

/// A file as written, with what `s3m-train export` reports about it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Exported {
    pub bytes: Vec<u8>,
    pub tensors: usize,
    /// The CRC-32 stored in the file's `checksum` entry.
    pub checksum: u32,
}

/// The network input is `f32(byte) · scale + offset`, as the trainer's batches compute it
/// (`train/batch.rs`: `f32::from(p) * (2.0 / 255.0) - 1.0`).
#[derive(Serialize)]
struct Normalisation {
    layout: &'static str,
    scale: f32,
    offset: f32,
}

/// One tensor's header entry (field order as safetensors writes it).
#[derive(Serialize)]
struct Entry {
    dtype: &'static str,
    shape: Vec<usize>,
    data_offsets: [usize; 2],
}

/// The header object: `__metadata__` first, then the tensors in name order. Both maps are
/// `BTreeMap`s, so the text does not depend on serde_json's `preserve_order` feature.
#[derive(Serialize)]
struct Header<'a> {
    #[serde(rename = "__metadata__")]
    metadata: &'a BTreeMap<&'static str, String>,
    #[serde(flatten)]
    tensors: BTreeMap<&'a str, Entry>,
}

/// The model's parameters and buffers by module path, as f32, in ascending byte-wise name
/// order. Panics if a tensor cannot be read back from its device or is not a float tensor
/// (S3mNet holds only float tensors).
pub(crate) fn tensors(model: &S3mNet) -> Vec<(String, Vec<usize>, Vec<f32>)> {
    let mut out: Vec<_> = model
        .collect(None, None, false)
        .into_iter()
        .map(|t| {
            let name = t.name.clone();
            let (_, dtype, shape, _, bytes) = t
                .into_parts()
                .unwrap_or_else(|e| panic!("tensor {name}: cannot read it back: {e}"));
            assert!(
                dtype.is_float(),
                "tensor {name}: {dtype:?} is not a float tensor"
            );
            let dims = shape.to_vec();
            let values = TensorData::from_bytes(bytes, shape, dtype)
                .try_into_vec_as::<f32>()
                .unwrap_or_else(|e| panic!("tensor {name}: cannot read it as f32: {e:?}"));
            (name, dims, values)
        })
        .collect();
    // `String`'s order is byte-wise.
    out.sort_by(|a, b| a.0.cmp(&b.0));
    if let Some(w) = out.windows(2).find(|w| w[0].0 == w[1].0) {
        panic!("tensor {} appears twice in the model", w[0].0);
    }
    out
}

/// The batch-norm ε of the model: every norm layer is built with Burn's default
/// (`NormLayer::new`), so the stem's is read, or the default where the stem has no norm.
pub(crate) fn norm_epsilon(model: &S3mNet) -> f64 {
    let encoder = model
        .stereo
        .as_ref()
        .map(|s| &s.encoder)
        .or(model.encoder.as_ref());
    encoder
        .and_then(|e| {
            let norm = &e.stem.norm;
            norm.batch
                .as_ref()
                .map(|b| b.epsilon)
                .or_else(|| norm.instance.as_ref().map(|i| i.epsilon))
        })
        .unwrap_or_else(|| BatchNormConfig::new(1).epsilon)
}

fn json<T: Serialize + ?Sized>(value: &T) -> String {
    serde_json::to_string(value).expect("plain values always serialise")
}

/// The `__metadata__` entries (the checksum still the placeholder).
fn metadata(
    model: &S3mNet,
    classes: &[Class],
    precision: Precision,
) -> BTreeMap<&'static str, String> {
    let names: Vec<&str> = classes.iter().map(|c| c.name).collect();
    let colors: Vec<[u8; 3]> = classes.iter().map(|c| c.color).collect();
    let normalisation = Normalisation {
        layout: "rgb8",
        scale: 2.0 / 255.0,
        offset: -1.0,
    };
    BTreeMap::from([
        ("format", "s3m".to_string()),
        ("format_version", FORMAT_VERSION.to_string()),
        ("config", json(model.config())),
        ("classes", json(&names)),
        ("class_colors", json(&colors)),
        ("input_normalisation", json(&normalisation)),
        ("norm_epsilon", json(&norm_epsilon(model))),
        ("precision", precision.name().to_string()),
        ("integer_scheme", "none".to_string()),
        ("checksum", CHECKSUM_PLACEHOLDER.to_string()),
    ])
}

/// CRC-32 (ISO-HDLC) of `file` without the 8 bytes at `digits`.
pub(crate) fn crc_without(file: &[u8], digits: usize) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(&file[..digits]);
    h.update(&file[digits + 8..]);
    h.finalize()
}

/// The weight file of `model` at `precision`, with `classes` (names and colours, one per
/// logit, in logit order). Deterministic: the same model gives the same bytes.
///
/// Panics if `classes` has another length than the model's `classes` (pick the table with
/// [`class_table`](super::class_table), which checks it).
pub fn export(model: &S3mNet, classes: &[Class], precision: Precision) -> Vec<u8> {
    export_with_summary(model, classes, precision).bytes
}

/// [`export`], with the tensor count and the checksum.
pub fn export_with_summary(model: &S3mNet, classes: &[Class], precision: Precision) -> Exported {
    let expected = model.config().classes;
    assert_eq!(
        classes.len(),
        expected,
        "the class table has {} entries but the model has {expected} classes",
        classes.len()
    );
    let tensors = tensors(model)
        .into_iter()
        .map(|(name, shape, values)| {
            let data = match precision {
                Precision::F32 => values.iter().flat_map(|v| v.to_le_bytes()).collect(),
                Precision::F16 => values
                    .iter()
                    .flat_map(|&v| half::f16::from_f32(v).to_le_bytes())
                    .collect(),
            };
            FileTensor {
                name,
                dtype: precision.dtype(),
                shape,
                data,
            }
        })
        .collect();
    assemble(&metadata(model, classes, precision), tensors)
}

/// One tensor of a weight file: its safetensors dtype and little-endian bytes.
pub(crate) struct FileTensor {
    pub name: String,
    pub dtype: &'static str,
    pub shape: Vec<usize>,
    pub data: Vec<u8>,
}

/// The file of `tensors` (any order; written in name order, contiguous) with `metadata`,
/// whose `checksum` entry is the placeholder: the header padded to 8 bytes, the CRC patched in.
pub(crate) fn assemble(
    metadata: &BTreeMap<&'static str, String>,
    mut tensors: Vec<FileTensor>,
) -> Exported {
    tensors.sort_by(|a, b| a.name.cmp(&b.name));
    let mut data = Vec::with_capacity(tensors.iter().map(|t| t.data.len()).sum());
    let mut entries = BTreeMap::new();
    for t in &tensors {
        let begin = data.len();
        data.extend_from_slice(&t.data);
        entries.insert(
            t.name.as_str(),
            Entry {
                dtype: t.dtype,
                shape: t.shape.clone(),
                data_offsets: [begin, data.len()],
            },
        );
    }
    let mut header = json(&Header {
        metadata,
        tensors: entries,
    })
    .into_bytes();
    while !(8 + header.len()).is_multiple_of(8) {
        header.push(b' ');
    }
    // `checksum` is the first key of the first object, so its first occurrence is the entry.
    let marker = br#""checksum":"crc32:"#;
    let at = header
        .windows(marker.len())
        .position(|w| w == marker)
        .expect("the header holds the checksum entry");
    let digits = 8 + at + marker.len();

    let mut file = Vec::with_capacity(8 + header.len() + data.len());
    file.extend_from_slice(&(header.len() as u64).to_le_bytes());
    file.extend_from_slice(&header);
    file.extend_from_slice(&data);
    debug_assert_eq!(&file[digits..digits + 8], b"00000000");
    let checksum = crc_without(&file, digits);
    file[digits..digits + 8].copy_from_slice(format!("{checksum:08x}").as_bytes());
    Exported {
        bytes: file,
        tensors: tensors.len(),
        checksum,
    }
}
