//! The structure-aware weight-file target's input: one of the committed models and a
//! list of edits to its header (metadata values, the JSON documents inside them, tensor
//! entries), its raw header text and its tensor bytes. The header is edited as JSON and
//! written back, and the length prefix and the checksum are recomputed (unless the input
//! says otherwise), so that the reader gets past them to the checks behind.

use crate::{MICRO_F32, TINY_INT8};
use arbitrary::{Arbitrary, Unstructured};
use s3m_core::file::{METADATA_KEYS, crc32};
use serde_json::{Map, Value};
use std::sync::OnceLock;

/// A model split into its header (as JSON) and its data section.
struct Base {
    header: Map<String, Value>,
    data: Vec<u8>,
}

fn base(int8: bool) -> &'static Base {
    static BASES: OnceLock<[Base; 2]> = OnceLock::new();
    let [i, f] = BASES.get_or_init(|| [split(TINY_INT8), split(MICRO_F32)]);
    if int8 { i } else { f }
}

fn split(file: &[u8]) -> Base {
    let (len, rest) = file.split_at(8);
    let len = u64::from_le_bytes(len.try_into().expect("8 bytes")) as usize;
    let (header, data) = rest.split_at(len);
    match serde_json::from_slice(header) {
        Ok(Value::Object(mut header)) => {
            // The int8 file's host-only calibration record (13 KB of its 66 KB header): the
            // core skips it unread, so writing it back each time would only cost time (an
            // edit can add one again).
            if let Some(Value::Object(meta)) = header.get_mut("__metadata__") {
                meta.remove("quantisation");
            }
            Base {
                header,
                data: data.to_vec(),
            }
        }
        _ => panic!("a committed model's header is not a JSON object"),
    }
}

#[derive(Arbitrary, Debug)]
struct Input {
    int8: bool,
    edits: Vec<Edit>,
    /// Replaces `remove` bytes at `at` (modulo the length) of the written header text.
    splice: Option<(u32, u8, Vec<u8>)>,
    checksum: Checksum,
}

#[derive(Arbitrary, Debug)]
enum Checksum {
    Recompute,
    /// The base file's, now wrong unless nothing changed.
    Keep,
}

/// A metadata key: the format's, or any other.
#[derive(Arbitrary, Debug)]
enum Key {
    Known(u8),
    Other(String),
}

impl Key {
    fn name(&self) -> String {
        match self {
            Key::Known(i) => {
                // The format's keys, or the host-only `quantisation`.
                let i = usize::from(*i) % (METADATA_KEYS.len() + 1);
                METADATA_KEYS
                    .get(i)
                    .copied()
                    .unwrap_or("quantisation")
                    .into()
            }
            Key::Other(s) => s.clone(),
        }
    }
}

/// A JSON value to put somewhere: the kinds a document or an entry holds.
#[derive(Arbitrary, Debug)]
enum Json {
    Int(i64),
    Small(i8),
    Float(f64),
    Bool(bool),
    Str(String),
    Null,
    Ints(Vec<i64>),
    /// The place's member or element removed instead.
    Remove,
}

impl Json {
    fn value(&self) -> Option<Value> {
        Some(match self {
            Json::Int(i) => Value::from(*i),
            Json::Small(i) => Value::from(*i),
            // NaN and the infinities have no JSON number: null.
            Json::Float(f) => Value::from(*f),
            Json::Bool(b) => Value::from(*b),
            Json::Str(s) => Value::from(s.as_str()),
            Json::Null => Value::Null,
            Json::Ints(v) => Value::from(v.clone()),
            Json::Remove => return None,
        })
    }
}

#[derive(Arbitrary, Debug)]
enum Edit {
    /// A metadata value replaced by a string (or removed).
    Meta { key: Key, value: Option<String> },
    /// One node of a metadata value that is a JSON document (`config`, `classes`, ...),
    /// in depth-first order, replaced.
    Document { key: Key, node: u16, value: Json },
    /// One node of a tensor entry (`dtype`, `shape`, `data_offsets` or inside them) replaced.
    Entry { tensor: u16, node: u8, value: Json },
    /// A tensor renamed, possibly onto another's name.
    Rename { tensor: u16, to: String },
    /// A tensor's entry copied under another name.
    Copy { tensor: u16, to: String },
    /// A tensor's entry removed.
    Remove { tensor: u16 },
    /// Bytes of a tensor's data overwritten from `at` (modulo its length).
    Bytes {
        tensor: u16,
        at: u32,
        bytes: Vec<u8>,
    },
    /// The data section cut or extended to `len` bytes (modulo its length + 64 KiB + 1).
    Resize { len: u32 },
}

/// The file `data` describes, and whether tensor bytes were edited; `None` if `data` is
/// too short to say.
pub fn edited(data: &[u8]) -> Option<(Vec<u8>, bool)> {
    let input = Input::arbitrary_take_rest(Unstructured::new(data)).ok()?;
    let base = base(input.int8);
    let mut header = base.header.clone();
    let mut bytes = base.data.clone();
    let mut weights_edited = false;
    for edit in &input.edits {
        weights_edited |= apply(edit, &mut header, &mut bytes);
    }
    let mut text = Value::Object(header).to_string().into_bytes();
    if let Some((at, remove, insert)) = &input.splice {
        let at = *at as usize % (text.len() + 1);
        let end = text.len().min(at + usize::from(*remove));
        text.splice(at..end, insert.iter().copied());
    }
    // Padded to 8, as the exporters do.
    while !(8 + text.len()).is_multiple_of(8) {
        text.push(b' ');
    }
    let mut file = (text.len() as u64).to_le_bytes().to_vec();
    file.extend_from_slice(&text);
    file.extend_from_slice(&bytes);
    if let Checksum::Recompute = input.checksum {
        crc32::seal(&mut file);
    }
    Some((file, weights_edited))
}

/// Applies `edit`; whether it changed tensor bytes.
fn apply(edit: &Edit, header: &mut Map<String, Value>, data: &mut Vec<u8>) -> bool {
    // Tensor `i` (modulo their number) in name order.
    let count = header.len().saturating_sub(1).max(1);
    let name = |i: &u16| {
        let mut names = header.keys().filter(|k| *k != "__metadata__");
        names.nth(usize::from(*i) % count).cloned()
    };
    match edit {
        Edit::Meta { key, value } => {
            if let Some(Value::Object(meta)) = header.get_mut("__metadata__") {
                match value {
                    Some(v) => meta.insert(key.name(), Value::from(v.as_str())),
                    None => meta.remove(&key.name()),
                };
            }
        }
        Edit::Document { key, node, value } => {
            let Some(Value::Object(meta)) = header.get_mut("__metadata__") else {
                return false;
            };
            let Some(Value::String(text)) = meta.get_mut(&key.name()) else {
                return false;
            };
            if let Ok(mut doc) = serde_json::from_str::<Value>(text) {
                set_node(&mut doc, usize::from(*node), value);
                *text = doc.to_string();
            }
        }
        Edit::Entry {
            tensor,
            node,
            value,
        } => {
            if let Some(entry) = name(tensor).and_then(|n| header.get_mut(&n)) {
                set_node(entry, usize::from(*node), value);
            }
        }
        Edit::Rename { tensor, to } => {
            if let Some(entry) = name(tensor).and_then(|n| header.remove(&n)) {
                header.insert(to.clone(), entry);
            }
        }
        Edit::Copy { tensor, to } => {
            if let Some(entry) = name(tensor).and_then(|n| header.get(&n)).cloned() {
                header.insert(to.clone(), entry);
            }
        }
        Edit::Remove { tensor } => {
            if let Some(n) = name(tensor) {
                header.remove(&n);
            }
        }
        Edit::Bytes { tensor, at, bytes } => {
            let offsets = name(tensor)
                .and_then(|n| header.get(&n)?.get("data_offsets")?.as_array().cloned())
                .and_then(|o| Some((o.first()?.as_u64()?, o.get(1)?.as_u64()?)));
            let Some((begin, end)) = offsets else {
                return false;
            };
            let span = data
                .get_mut(begin as usize..end as usize)
                .unwrap_or_default();
            if span.is_empty() || bytes.is_empty() {
                return false;
            }
            let at = *at as usize % span.len();
            for (d, b) in span[at..].iter_mut().zip(bytes) {
                *d = *b;
            }
            return true;
        }
        // At most 64 KiB longer: the reader never reads past the table's offsets, and a
        // gigabyte of zeros would only exhaust the fuzzer's memory.
        Edit::Resize { len } => data.resize(*len as usize % (data.len() + (64 << 10) + 1), 0),
    }
    false
}

/// Replaces node `index` (depth-first, the root first) of `doc` by `value`, or removes it;
/// the index is taken modulo the number of nodes.
fn set_node(doc: &mut Value, index: usize, value: &Json) {
    let mut pointers = Vec::new();
    nodes(doc, String::new(), &mut pointers);
    let pointer = &pointers[index % pointers.len()];
    match value.value() {
        Some(v) => {
            if let Some(node) = doc.pointer_mut(pointer) {
                *node = v;
            }
        }
        None => {
            let (parent, last) = pointer.rsplit_once('/').unwrap_or_default();
            match doc.pointer_mut(parent) {
                Some(Value::Object(m)) => {
                    m.remove(&last.replace("~1", "/").replace("~0", "~"));
                }
                Some(Value::Array(a)) => {
                    if let Ok(i) = last.parse::<usize>()
                        && i < a.len()
                    {
                        a.remove(i);
                    }
                }
                _ => {}
            }
        }
    }
}

/// The JSON pointers of `v` and everything inside it, depth-first.
fn nodes(v: &Value, at: String, out: &mut Vec<String>) {
    out.push(at.clone());
    match v {
        Value::Object(m) => {
            for (k, child) in m {
                let k = k.replace('~', "~0").replace('/', "~1");
                nodes(child, format!("{at}/{k}"), out);
            }
        }
        Value::Array(a) => {
            for (i, child) in a.iter().enumerate() {
                nodes(child, format!("{at}/{i}"), out);
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    /// Without edits the target writes back each base model such that it loads: the header's
    /// rewriting and the checksum's recomputation are right, so edits start from valid files.
    #[test]
    fn no_edits_give_back_files_that_load() {
        for int8 in [0, 1] {
            let (file, weights_edited) = super::edited(&[int8]).expect("an input");
            assert!(!weights_edited);
            if let Err(e) = s3m_core::Model::new(&file, &mut s3m_core::TensorTable::new()) {
                panic!("int8 {int8}: {e}");
            }
        }
    }
}
