//! The header of an s3m weight file (docs/weights-format.md) on the host, read with the
//! `safetensors` crate: the metadata unescaped and the tensors in data-offset order. This is
//! the host side's one reader; the core has its own no-alloc one, and the two are independent
//! on purpose (a file both accept is read the same way by two implementations).

use s3m_core::classes::Class;
use safetensors::{Dtype, SafeTensors};
use std::collections::BTreeMap;
use std::path::Path;

/// One tensor entry of a safetensors header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TensorEntry {
    pub name: String,
    pub dtype: Dtype,
    pub shape: Vec<usize>,
    /// `[begin, end)` relative to the data section.
    pub offsets: [usize; 2],
}

impl TensorEntry {
    pub fn bytes(&self) -> usize {
        self.offsets[1].saturating_sub(self.offsets[0])
    }
}

/// A weight file's safetensors header.
#[derive(Debug, Clone)]
pub struct Header {
    /// N: the header's length; the data section starts at 8 + N.
    pub len: usize,
    pub metadata: BTreeMap<String, String>,
    pub tensors: Vec<TensorEntry>,
}

impl Header {
    /// Reads and checks the header of `bytes` (lengths, dtypes, offsets inside the file).
    pub fn parse(bytes: &[u8]) -> Result<Header, String> {
        let (len, meta) = SafeTensors::read_metadata(bytes).map_err(|e| e.to_string())?;
        let metadata = meta
            .metadata()
            .iter()
            .flatten()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        let mut tensors: Vec<TensorEntry> = meta
            .tensors()
            .into_iter()
            .map(|(name, info)| TensorEntry {
                name,
                dtype: info.dtype,
                shape: info.shape.clone(),
                offsets: [info.data_offsets.0, info.data_offsets.1],
            })
            .collect();
        tensors.sort_by(|a, b| a.offsets.cmp(&b.offsets).then(a.name.cmp(&b.name)));
        Ok(Header {
            len,
            metadata,
            tensors,
        })
    }

    /// [`Header::parse`] with the file's path in the error.
    pub fn read(path: &Path, bytes: &[u8]) -> Result<Header, String> {
        Header::parse(bytes).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Metadata value `key` (unescaped).
    pub fn meta(&self, key: &str) -> Result<&str, String> {
        self.metadata
            .get(key)
            .map(String::as_str)
            .ok_or_else(|| format!("__metadata__ has no `{key}` entry"))
    }

    /// Metadata value `key` parsed as JSON.
    pub fn meta_json<T: serde::de::DeserializeOwned>(&self, key: &str) -> Result<T, String> {
        serde_json::from_str(self.meta(key)?).map_err(|e| format!("__metadata__ `{key}`: {e}"))
    }

    /// The preset the stored config started from (the trainer's `ModelConfig.preset`).
    pub fn preset(&self) -> Result<String, String> {
        let config: serde_json::Value = self.meta_json("config")?;
        config["preset"]
            .as_str()
            .map(str::to_string)
            .ok_or_else(|| "__metadata__ `config` has no `preset` string".into())
    }

    /// The class names and colours, in logit order.
    pub fn classes(&self) -> Result<Vec<(String, [u8; 3])>, String> {
        let names: Vec<String> = self.meta_json("classes")?;
        let colors: Vec<[u8; 3]> = self.meta_json("class_colors")?;
        if names.len() != colors.len() {
            return Err(format!(
                "{} class names but {} class colours",
                names.len(),
                colors.len()
            ));
        }
        Ok(names.into_iter().zip(colors).collect())
    }

    /// The class colours as a table for [`crate::pictures::label_picture`] (names empty).
    pub fn color_table(&self) -> Result<Vec<Class>, String> {
        Ok(self
            .classes()?
            .into_iter()
            .map(|(_, color)| Class { name: "", color })
            .collect())
    }

    /// The bytes of tensor `t` inside `file`.
    pub fn data<'f>(&self, file: &'f [u8], t: &TensorEntry) -> Option<&'f [u8]> {
        let start = 8usize.checked_add(self.len)?;
        file.get(start.checked_add(t.offsets[0])?..start.checked_add(t.offsets[1])?)
    }
}
