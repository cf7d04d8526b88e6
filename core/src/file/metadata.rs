//! The `__metadata__` values the core reads.
//!
//! `config` and `input_normalisation` are JSON documents stored as JSON strings. They are read
//! with `serde-json-core` (no allocation) into the serde `Deserialize` derives of
//! [`crate::config`]: the one schema the trainer writes with serde_json. Strictly: every
//! field once, none missing, no unknown keys (a key the core does not know could change what
//! the network computes), so a file is refused with [`Error::BadMetadata`] naming the key.
//!
//! Two small steps stay hand-written, because serde-json-core cannot do them:
//! - The document is the *content* of a JSON string: `\"` is its quote. serde-json-core
//!   unescapes a string into a string, not into a document it then parses, so [`unescape`]
//!   writes the document into a fixed stack buffer of [`MAX_DOCUMENT`] bytes, accepting only
//!   the escapes a serialised document needs (`\"`, and `\n` `\r` `\t` as whitespace).
//! - serde-json-core is more lenient than JSON, and so than this format: it reads floats with
//!   `f32::from_str` (`+1`, `.5`, `1.`, `01.5` pass), reads `null` as a NaN float and a unit
//!   enum variant from `{"name": null}`, and lets control characters through inside strings.
//!   [`check_tokens`] first holds the document to JSON's grammar for its literals and strings.

use super::{Normalisation, Precision};
use crate::Error;
use crate::config::{Config, CorrConfig, EncoderConfig, FfaConfig, Task, UpdateConfig};
use serde::Deserialize;

/// Every `__metadata__` key of the format, all required; others are rejected.
pub const KEYS: [&str; 10] = [
    "format",
    "format_version",
    "config",
    "classes",
    "class_colors",
    "input_normalisation",
    "norm_epsilon",
    "precision",
    "integer_scheme",
    "checksum",
];

/// Optional `__metadata__` keys for host tools, which the core accepts (the checksum covers
/// them) and never interprets: `quantisation` (an int8 file's calibration record and every
/// tap's real meaning, docs/int8-scheme.md) changes nothing the device computes.
pub const HOST_KEYS: [&str; 1] = ["quantisation"];

/// The length of the checksum value's `crc32:` prefix.
pub const CHECKSUM_PREFIX: usize = 6;

/// Longest unescaped `config` or `input_normalisation` document (the trainer's compact JSON
/// of the largest preset is about 600 bytes). The buffer lives on the stack only while one
/// value is read; a longer document is [`Error::BadMetadata`].
pub const MAX_DOCUMENT: usize = 4096;

/// `format_version`: decimal digits only.
pub fn version(text: &str) -> Result<u32, Error> {
    let digits = !text.is_empty() && text.bytes().all(|b| b.is_ascii_digit());
    digits
        .then(|| text.parse().ok())
        .flatten()
        .ok_or(Error::BadMetadata {
            key: "format_version",
        })
}

/// `checksum`: `crc32:` and 8 lowercase hex digits.
pub fn checksum(text: &str) -> Result<u32, Error> {
    let hex = text
        .strip_prefix("crc32:")
        .filter(|h| h.len() == 8 && h.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f')));
    hex.and_then(|h| u32::from_str_radix(h, 16).ok())
        .ok_or(Error::BadMetadata { key: "checksum" })
}

pub fn precision(text: &str) -> Result<Precision, Error> {
    match text {
        "f32" => Ok(Precision::F32),
        "f16" => Ok(Precision::F16),
        "int8" => Ok(Precision::Int8),
        _ => Err(Error::BadMetadata { key: "precision" }),
    }
}

/// `norm_epsilon`: a positive finite decimal such as `1e-5`.
pub fn epsilon(text: &str) -> Result<f32, Error> {
    text.parse::<f32>()
        .ok()
        .filter(|e| e.is_finite() && *e > 0.0)
        .ok_or(Error::BadMetadata {
            key: "norm_epsilon",
        })
}

/// `input_normalisation` as stored.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StoredNormalisation {
    layout: Layout,
    scale: f32,
    offset: f32,
}

/// The one input layout of format version 1.
#[derive(Deserialize)]
enum Layout {
    #[serde(rename = "rgb8")]
    Rgb8,
}

/// `input_normalisation`: `{"layout": "rgb8", "scale": s, "offset": o}`, finite s and o.
/// `raw` is the value's text between its quotes, still escaped.
pub fn normalisation(raw: &str) -> Result<Normalisation, Error> {
    let mut buf = [0; MAX_DOCUMENT];
    let n = read::<StoredNormalisation>(raw, &mut buf).and_then(|stored| {
        let StoredNormalisation {
            layout: Layout::Rgb8,
            scale,
            offset,
        } = stored;
        (scale.is_finite() && offset.is_finite()).then_some(Normalisation { scale, offset })
    });
    n.ok_or(Error::BadMetadata {
        key: "input_normalisation",
    })
}

/// `config` as stored: the trainer's `ModelConfig`, which is `preset` and the core's
/// [`Config`] flattened. serde's `flatten` needs an allocator, so the top level is spelled
/// out here; every field has [`Config`]'s type and derive, and the struct literal in
/// [`config`] fails to compile if [`Config`] gains a field this list lacks.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StoredConfig<'a> {
    /// The preset the trainer started from, for people: required, never interpreted.
    #[expect(dead_code, reason = "required by the format, never read by the core")]
    preset: &'a str,
    task: Task,
    encoder: EncoderConfig,
    corr: CorrConfig,
    update: UpdateConfig,
    ffa: FfaConfig,
    classes: usize,
    max_disparity: f32,
}

/// `config`: the trainer's `ModelConfig` as serde writes it (enums as lowercase variant
/// names). Not yet validated. `raw` is the value's text between its quotes, still escaped.
pub fn config(raw: &str) -> Result<Config, Error> {
    let mut buf = [0; MAX_DOCUMENT];
    // The preset only names where the config came from; the network is the rest.
    let c = read::<StoredConfig<'_>>(raw, &mut buf).map(|s| Config {
        task: s.task,
        encoder: s.encoder,
        corr: s.corr,
        update: s.update,
        ffa: s.ffa,
        classes: s.classes,
        max_disparity: s.max_disparity,
    });
    c.ok_or(Error::BadMetadata { key: "config" })
}

/// `classes` (a JSON array of names) and `class_colors` (of `[r, g, b]` triples of 0..=255):
/// one of each per class of the config, so that every tool that names or colours a class id
/// reads the same table the core accepted. `names` and `colors` are the values' text between
/// their quotes, still escaped.
pub fn class_table(names: &str, colors: &str, classes: usize) -> Result<(), Error> {
    let mut buf = [0; MAX_DOCUMENT];
    let n = read::<Count<&str>>(names, &mut buf).filter(|n| n.0 == classes);
    n.ok_or(Error::BadMetadata { key: "classes" })?;
    let n = read::<Count<[u8; 3]>>(colors, &mut buf).filter(|n| n.0 == classes);
    n.ok_or(Error::BadMetadata {
        key: "class_colors",
    })?;
    Ok(())
}

/// A JSON array whose every element is a `T`, counted without being kept (no allocator).
struct Count<T>(usize, core::marker::PhantomData<T>);

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Count<T> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Elements<T>(core::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de>> serde::de::Visitor<'de> for Elements<T> {
            type Value = Count<T>;
            fn expecting(&self, f: &mut core::fmt::Formatter) -> core::fmt::Result {
                f.write_str("an array")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<Self::Value, A::Error> {
                let mut n = 0;
                while seq.next_element::<T>()?.is_some() {
                    n += 1;
                }
                Ok(Count(n, core::marker::PhantomData))
            }
        }
        d.deserialize_seq(Elements(core::marker::PhantomData))
    }
}

/// Unescapes `raw` into `buf`, checks its tokens and deserializes the whole document.
fn read<'b, T: Deserialize<'b>>(raw: &str, buf: &'b mut [u8; MAX_DOCUMENT]) -> Option<T> {
    let doc = unescape(raw, buf)?;
    check_tokens(doc)?;
    serde_json_core::from_slice::<T>(doc).ok().map(|(v, _)| v)
}

/// The JSON document whose escaped text is `raw`, written into `buf`. Only the escapes a
/// serialised document needs are accepted: `\"` (its quotes) and `\n`, `\r`, `\t` (whitespace
/// between tokens; [`check_tokens`] refuses them inside strings). A document's own strings
/// are keys and enum names and hold no escapes, so `\\` and every other escape is refused.
fn unescape<'b>(raw: &str, buf: &'b mut [u8; MAX_DOCUMENT]) -> Option<&'b [u8]> {
    let mut n = 0;
    let mut bytes = raw.bytes();
    while let Some(b) = bytes.next() {
        let b = match b {
            b'\\' => match bytes.next()? {
                b'"' => b'"',
                b'n' => b'\n',
                b'r' => b'\r',
                b't' => b'\t',
                _ => return None,
            },
            b => b,
        };
        *buf.get_mut(n)? = b;
        n += 1;
    }
    buf.get(..n)
}

/// Holds `doc` to JSON's grammar where serde-json-core is lenient: outside strings, every
/// token but punctuation and whitespace is `true`, `false` or a JSON number (no `null`, no
/// `+1`, `.5`, `1.` or leading zeros); strings hold no escapes and no control characters.
/// The structure (nesting, commas, colons, types) is left to serde-json-core.
fn check_tokens(doc: &[u8]) -> Option<()> {
    let delimiter = |b: u8| matches!(b, b'{' | b'}' | b'[' | b']' | b':' | b',' | b'"');
    let space = |b: u8| matches!(b, b' ' | b'\n' | b'\r' | b'\t');
    let mut rest = doc;
    while let Some((&b, tail)) = rest.split_first() {
        rest = if b == b'"' {
            let end = tail
                .iter()
                .position(|&c| c == b'"' || c == b'\\' || c < 0x20)?;
            (tail.get(end) == Some(&b'"')).then_some(())?;
            tail.get(end + 1..)?
        } else if delimiter(b) || space(b) {
            tail
        } else {
            let end = rest
                .iter()
                .position(|&c| delimiter(c) || space(c))
                .unwrap_or(rest.len());
            let (token, after) = rest.split_at_checked(end)?;
            (token == b"true" || token == b"false" || is_number(token)).then_some(())?;
            after
        };
    }
    Some(())
}

/// Whether `t` is a JSON number: `-? (0 | [1-9][0-9]*) (. [0-9]+)? ([eE] [+-]? [0-9]+)?`.
fn is_number(t: &[u8]) -> bool {
    fn digits(t: &[u8]) -> Option<&[u8]> {
        let n = t.iter().take_while(|b| b.is_ascii_digit()).count();
        (n > 0).then(|| t.get(n..)).flatten()
    }
    let t = t.strip_prefix(b"-").unwrap_or(t);
    let Some(rest) = t.strip_prefix(b"0").or_else(|| {
        t.first()
            .is_some_and(|&b| b != b'0')
            .then(|| digits(t))
            .flatten()
    }) else {
        return false;
    };
    let rest = match rest.strip_prefix(b".") {
        Some(frac) => digits(frac),
        None => Some(rest),
    };
    let rest = rest.and_then(
        |r| match r.strip_prefix(b"e").or_else(|| r.strip_prefix(b"E")) {
            Some(exp) => {
                let exp = exp
                    .strip_prefix(b"+")
                    .or_else(|| exp.strip_prefix(b"-"))
                    .unwrap_or(exp);
                digits(exp)
            }
            None => Some(r),
        },
    );
    rest.is_some_and(<[u8]>::is_empty)
}

#[cfg(test)]
pub(crate) mod tests {
    extern crate std;

    use super::*;
    use crate::config::{CorrImpl, Norm};

    /// What serde_json writes for the `edge` preset, escaped as a metadata string.
    pub(crate) const EDGE: &str = r#"{\"preset\":\"edge\",\"task\":\"joint\",\"encoder\":{\"widths\":[32,48,64,64],\"n_downsample\":3,\"norm\":\"batch\",\"matching_norm\":\"batch\",\"matching_channels\":128},\"corr\":{\"levels\":4,\"radius\":4,\"implementation\":\"reg\"},\"update\":{\"gru_levels\":2,\"hidden\":64,\"motion\":[32,32,32,32],\"head_hidden\":128,\"slow_fast\":true,\"train_iters\":7,\"test_iters\":7},\"ffa\":{\"disparity_encoder\":{\"block\":\"basic\",\"blocks\":[2,2,2,2],\"stem\":32,\"widths\":[32,64,128,256]},\"taps\":[1,2,3],\"fusion\":\"add\",\"detach_disparity\":false},\"classes\":19,\"max_disparity\":192.0}"#;

    #[test]
    fn reads_the_edge_config() {
        let c = config(EDGE).unwrap();
        assert_eq!(c.task, Task::Joint);
        assert_eq!(c.encoder.widths, [32, 48, 64, 64]);
        assert_eq!(c.encoder.matching_norm, Norm::Batch);
        assert_eq!(c.corr.implementation, CorrImpl::Reg);
        assert_eq!(c.update.motion, [32; 4]);
        assert!(c.update.slow_fast);
        assert_eq!(c.ffa.disparity_encoder.widths, [32, 64, 128, 256]);
        assert_eq!(c.ffa.taps, [1, 2, 3]);
        assert!(!c.ffa.detach_disparity);
        assert_eq!((c.classes, c.max_disparity), (19, 192.0));
        c.validate().unwrap();
    }

    /// Each edit of the edge config is refused as a bad `config`.
    fn refused(edits: &[(&str, &str)]) {
        for (from, to) in edits {
            let mut buf = [0u8; 1024];
            let text = replace(EDGE, from, to, &mut buf);
            assert_eq!(
                config(text),
                Err(Error::BadMetadata { key: "config" }),
                "{text}"
            );
        }
    }

    #[test]
    fn rejects_unknown_missing_repeated_and_malformed_fields() {
        let bad = Err(Error::BadMetadata { key: "config" });
        let edits: [(&str, &str); 26] = [
            (r#"\"classes\":19"#, r#"\"classes\":19,\"extra\":1"#),
            (r#"\"classes\":19,"#, ""),
            (r#"\"classes\":19"#, r#"\"classes\":19,\"classes\":19"#),
            (r#"\"classes\":19"#, r#"\"classes\":19.0"#),
            (r#"\"classes\":19"#, r#"\"classes\":-19"#),
            (r#"[1,2,3]"#, r#"[1,2]"#),
            (r#"[1,2,3]"#, r#"[1,2,3,4]"#),
            (r#"\"joint\""#, r#"\"stereo-only\""#),
            (r#"\"edge\""#, r#"\"ed\\\\ge\""#),
            // What serde-json-core alone would let through (the hand-checked tokens).
            // Numbers outside JSON's grammar (serde-json-core reads floats with from_str).
            (r#"192.0"#, r#"+192.0"#),
            (r#"192.0"#, r#"192."#),
            (r#"192.0"#, r#"0192.0"#),
            (r#"192.0"#, r#"1e"#),
            (r#"192.0"#, r#"null"#),
            (r#"\"classes\":19"#, r#"\"classes\":019"#),
            // `{"variant": null}`, which serde reads as a unit variant.
            (r#"\"joint\""#, r#"{\"joint\":null}"#),
            // Escapes and control characters inside the document's strings.
            (r#"\"edge\""#, r#"\"ed\nge\""#),
            (r#"\"edge\""#, r#"\"ed\tge\""#),
            (r#"\"edge\""#, r#"\"ed\u0041ge\""#),
            (r#"\"edge\""#, r#"\"ed\/ge\""#),
            (r#"\"edge\""#, r#"\"edge\\\"\""#),
            // Escaped structure other than the quote, and bare words.
            (r#"\"classes\":19"#, r#"\"classes\"\u003a19"#),
            (r#"\"slow_fast\":true"#, r#"\"slow_fast\":True"#),
            (r#"\"slow_fast\":true"#, r#"\"slow_fast\":truex"#),
            // Trailing data and a second document.
            (r#"192.0}"#, r#"192.0},"#),
            (r#"192.0}"#, r#"192.0}{}"#),
        ];
        refused(&edits);
        assert_eq!(config(&EDGE[..EDGE.len() - 1]), bad);
    }

    /// JSON forms the format allows, and the document's size limit.
    #[test]
    fn takes_json_number_forms_and_documents_up_to_the_limit() {
        // Whitespace escapes between tokens, JSON's number forms and a long document pass.
        for (from, to) in [
            (r#"\"classes\":19"#, "\\n\\t\\\"classes\\\" :\\r\\n 19 "),
            (r#"192.0"#, r#"1.92E+2"#),
            (r#"192.0"#, r#"19200e-2"#),
            (r#"192.0"#, r#"192"#),
        ] {
            let mut buf = [0u8; 1024];
            let text = replace(EDGE, from, to, &mut buf);
            assert_eq!(config(text).map(|c| c.max_disparity), Ok(192.0), "{text}");
        }
        // Exactly MAX_DOCUMENT bytes once unescaped (each `\"` is one byte), then one more.
        let unescaped = EDGE.len() - EDGE.matches('\\').count();
        let mut long = std::string::String::from(EDGE);
        long.insert_str(1, &" ".repeat(MAX_DOCUMENT - unescaped));
        assert!(config(&long).is_ok());
        long.insert(1, ' ');
        assert_eq!(config(&long), Err(Error::BadMetadata { key: "config" }));
    }

    #[test]
    fn unescapes_only_quotes_and_whitespace() {
        let mut buf = [0; MAX_DOCUMENT];
        let doc = unescape(r#"{\"k\":\n[1.0]}"#, &mut buf);
        assert_eq!(doc, Some(&b"{\"k\":\n[1.0]}"[..]));
        assert_eq!(check_tokens(doc.unwrap()), Some(()));
        assert_eq!(unescape(r#"\"a\\\"b\""#, &mut buf), None);
        assert_eq!(unescape(r#"\"a\u0041\""#, &mut buf), None);
        assert_eq!(unescape(r#"\"a\"#, &mut buf), None);
        for ok in ["0", "-0", "1.5", "-0.25e-3", "10E5", "7"] {
            assert!(is_number(ok.as_bytes()), "{ok}");
        }
        for bad in [
            "", "-", "01", "1.", ".5", "+1", "1e", "1e+", "0x1", "1.5.2", "--1",
        ] {
            assert!(!is_number(bad.as_bytes()), "{bad}");
        }
    }

    #[test]
    fn reads_the_scalar_values() {
        let n = normalisation(r#"{\"layout\":\"rgb8\",\"scale\":0.007843138,\"offset\":-1.0}"#);
        assert_eq!(
            n,
            Ok(Normalisation {
                scale: 2.0 / 255.0,
                offset: -1.0
            })
        );
        let bad_n = Err(Error::BadMetadata {
            key: "input_normalisation",
        });
        assert_eq!(normalisation(r#"{\"layout\":\"rgb8\"}"#), bad_n);
        assert_eq!(
            normalisation(r#"{\"layout\":\"bgr8\",\"scale\":1,\"offset\":0}"#),
            bad_n
        );
        assert_eq!(
            normalisation(r#"{\"layout\":\"rgb8\",\"scale\":1,\"offset\":0}"#),
            Ok(Normalisation {
                scale: 1.0,
                offset: 0.0
            })
        );
        for bad in [
            r#"{\"layout\":\"rgb8\",\"scale\":1,\"offset\":1e39}"#,
            r#"{\"layout\":\"rgb8\",\"scale\":null,\"offset\":0}"#,
            r#"{\"layout\":\"rgb8\",\"scale\":1,\"offset\":0,\"scale\":1}"#,
            r#"{\"layout\":\"rgb8\",\"scale\":1,\"offset\":0,\"gamma\":1}"#,
            r#"[\"rgb8\",1,0]"#,
        ] {
            assert_eq!(normalisation(bad), bad_n, "{bad}");
        }
        assert_eq!(epsilon("1e-5"), Ok(1e-5));
        assert!(epsilon("-1").is_err() && epsilon("inf").is_err() && epsilon("").is_err());
        assert_eq!(checksum("crc32:cbf43926"), Ok(0xCBF4_3926));
        assert!(checksum("crc32:CBF43926").is_err() && checksum("crc32:cbf4392").is_err());
        assert_eq!(version("1"), Ok(1));
        assert!(version("+1").is_err() && version("").is_err());
        assert_eq!(precision("f16"), Ok(Precision::F16));
        assert_eq!(precision("int8"), Ok(Precision::Int8));
        assert!(precision("i8").is_err() && precision("F32").is_err());
    }

    /// `text` with its first `from` replaced by `to`, in `buf`.
    fn replace<'b>(text: &str, from: &str, to: &str, buf: &'b mut [u8]) -> &'b str {
        let at = text.find(from).unwrap();
        let parts = [&text[..at], to, &text[at + from.len()..]];
        let mut n = 0;
        for p in parts {
            buf[n..n + p.len()].copy_from_slice(p.as_bytes());
            n += p.len();
        }
        core::str::from_utf8(&buf[..n]).unwrap()
    }
}
