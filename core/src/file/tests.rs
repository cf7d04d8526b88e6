//! Hand-built weight files: a valid one, and every way of breaking it the format names.

extern crate std;

use super::*;
use crate::config::ConfigError;
use crate::name::MAX_NAME;
use std::format;
use std::string::String;
use std::vec::Vec;

/// The 19 class names and colours of the `edge` config, as stored (escaped).
fn class_table() -> (String, String) {
    let names: Vec<String> = (0..19).map(|i| format!(r#"\"class {i}\""#)).collect();
    let colors: Vec<String> = (0..19).map(|i| format!("[{i},64,255]")).collect();
    (
        format!("[{}]", names.join(",")),
        format!("[{}]", colors.join(",")),
    )
}

/// The metadata of a valid file at `precision` (`"f32"`/`"f16"`).
fn metadata(precision: &str) -> String {
    let (names, colors) = class_table();
    format!(
        concat!(
            r#""__metadata__":{{"format":"s3m","format_version":"1","config":"{}","#,
            r#""classes":"{}","class_colors":"{}","#,
            r#""input_normalisation":"{{\"layout\":\"rgb8\",\"scale\":0.007843138,\"offset\":-1.0}}","#,
            r#""norm_epsilon":"1e-5","precision":"{}","integer_scheme":"none","#,
            r#""checksum":"crc32:00000000"}}"#
        ),
        metadata::tests::EDGE,
        names,
        colors,
        precision
    )
}

/// Three tensors, listed out of name order: b.bias [3], a.weight [2, 3], c.scalar [].
fn tensors(dtype: &str) -> String {
    let s = if dtype == "F32" { 4 } else { 2 };
    format!(
        r#""b.bias":{{"dtype":"{dtype}","shape":[3],"data_offsets":[{},{}]}},"a.weight":{{"dtype":"{dtype}","shape":[2,3],"data_offsets":[0,{}]}},"c.scalar":{{"dtype":"{dtype}","shape":[],"data_offsets":[{},{}]}}"#,
        6 * s,
        9 * s,
        6 * s,
        9 * s,
        10 * s
    )
}

/// Values of a.weight, b.bias, c.scalar in data order (all exact in f16).
const VALUES: [f32; 10] = [-1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, -3.0];

fn data(dtype: &str) -> Vec<u8> {
    let mut d = Vec::new();
    for v in VALUES {
        if dtype == "F32" {
            d.extend_from_slice(&v.to_le_bytes());
        } else {
            d.extend_from_slice(&half::f16::from_f32(v).to_le_bytes());
        }
    }
    d
}

/// A file from a header body and data: padded, length-prefixed, checksum patched in.
fn build(body: &str, data: &[u8]) -> Vec<u8> {
    let mut header = format!("{{{body}}}");
    while (8 + header.len()) % 8 != 0 {
        header.push(' ');
    }
    let mut file = Vec::new();
    file.extend_from_slice(&(header.len() as u64).to_le_bytes());
    file.extend_from_slice(header.as_bytes());
    file.extend_from_slice(data);
    crc32::seal(&mut file).expect("the header holds the checksum entry");
    file
}

fn valid(dtype: &str) -> Vec<u8> {
    let precision = if dtype == "F32" { "f32" } else { "f16" };
    build(
        &format!("{},{}", metadata(precision), tensors(dtype)),
        &data(dtype),
    )
}

/// The valid f32 file with its header edited.
fn edited(from: &str, to: &str) -> Vec<u8> {
    let body = format!("{},{}", metadata("f32"), tensors("F32"));
    assert!(body.contains(from), "{from}");
    build(&body.replacen(from, to, 1), &data("F32"))
}

fn error(file: &[u8]) -> Error {
    WeightFile::parse(file, &mut TensorTable::new()).unwrap_err()
}

fn name(s: &str) -> Name {
    Name::from(s)
}

#[test]
fn parses_a_valid_file_and_reads_its_tensors() {
    for dtype in ["F32", "F16"] {
        let bytes = valid(dtype);
        let mut table = TensorTable::new();
        let f = WeightFile::parse(&bytes, &mut table).unwrap();
        assert_eq!(f.tensor_count(), 3);
        assert_eq!(f.config().classes, 19);
        assert_eq!(f.config().encoder.n_downsample, 3);
        assert_eq!(f.precision().dtype().name(), dtype);
        assert_eq!(f.norm_epsilon(), 1e-5);
        assert_eq!(f.normalisation().apply(255), 1.0);
        assert_eq!(f.normalisation().apply(0), -1.0);
        assert_eq!((8 + f.header_len()) % 8, 0);
        assert_eq!(f.metadata("format"), Some("s3m"));
        assert_eq!(f.metadata("classes"), Some(class_table().0.as_str()));
        assert_eq!(f.metadata("nope"), None);
        let stored = f.metadata("checksum").unwrap();
        assert_eq!(format!("crc32:{:08x}", f.checksum()), stored);

        let w = f.tensor("a.weight", &[2, 3]).unwrap();
        assert_eq!((w.dtype.name(), w.elements()), (dtype, 6));
        let mut out = [0.0; 6];
        w.read(0, &mut out).unwrap();
        assert_eq!(out, VALUES[..6]);
        let mut two = [0.0; 2];
        f.tensor("b.bias", &[3]).unwrap().read(1, &mut two).unwrap();
        assert_eq!(two, [2.5, 3.0]);
        let mut one = [0.0; 1];
        f.tensor("c.scalar", &[])
            .unwrap()
            .read(0, &mut one)
            .unwrap();
        assert_eq!(one, [-3.0]);
        assert_eq!(
            w.read(5, &mut two),
            Err(Error::LengthMismatch {
                expected: 6,
                got: 7
            })
        );
        assert!(w.read(usize::MAX, &mut two).is_err());

        let names: Vec<&str> = f.tensors().map(|t| t.name).collect();
        assert_eq!(names, ["a.weight", "b.bias", "c.scalar"]);
        let total: usize = f.tensors().map(|t| t.data.len()).sum();
        assert_eq!(8 + f.header_len() + total, bytes.len());
    }
}

#[test]
fn reports_missing_tensors_and_wrong_shapes() {
    let bytes = valid("F32");
    let mut table = TensorTable::new();
    let f = WeightFile::parse(&bytes, &mut table).unwrap();
    assert_eq!(
        f.tensor("a.weight", &[3, 2]).unwrap_err(),
        Error::TensorShape {
            name: name("a.weight"),
            expected: Shape::new(&[3, 2]),
            found: Shape::new(&[2, 3]),
        }
    );
    assert!(matches!(
        f.tensor("a.weight", &[2, 3, 1]),
        Err(Error::TensorShape { .. })
    ));
    assert_eq!(
        f.tensor("a.bias", &[3]).unwrap_err(),
        Error::TensorMissing {
            name: name("a.bias")
        }
    );
    assert!(f.get("").is_none() && f.get("d").is_none());
}

#[test]
fn rejects_truncated_files() {
    let bytes = valid("F32");
    let n = 8 + f_header_len(&bytes);
    assert_eq!(error(&bytes[..5]), Error::Truncated { needed: 8, len: 5 });
    assert_eq!(
        error(&bytes[..n - 1]),
        Error::Truncated {
            needed: n as u64,
            len: n - 1
        }
    );
    let mut huge = bytes.clone();
    huge[..8].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(matches!(error(&huge), Error::Truncated { .. }));
    // Cutting the data keeps the header readable: the offsets say how long it should be.
    assert!(matches!(
        error(&bytes[..bytes.len() - 4]),
        Error::Truncated { len, .. } if len == bytes.len() - 4
    ));
}

fn f_header_len(bytes: &[u8]) -> usize {
    u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize
}

#[test]
fn rejects_malformed_headers_at_their_offset() {
    let at = |file: &[u8], needle: &str| {
        let header = &file[8..8 + f_header_len(file)];
        8 + std::str::from_utf8(header).unwrap().find(needle).unwrap()
    };
    let file = edited(r#""c.scalar":"#, r#","c.scalar":"#);
    assert_eq!(
        error(&file),
        Error::HeaderSyntax {
            offset: at(&file, r#","c.scalar":"#)
        }
    );
    let file = edited(r#""shape":[3]"#, r#""shape":[3"#);
    assert_eq!(
        error(&file),
        Error::HeaderSyntax {
            offset: at(&file, r#""shape":[3,"#) + 11
        }
    );
    for (from, to) in [
        (r#""shape":[3]"#, r#""shape":[3],"extra":1"#),
        (r#""shape":[3]"#, r#""shape":[1,1,1,1,3]"#),
        (r#""shape":[3]"#, r#""shape":[3.0]"#),
        (r#""shape":[3]"#, r#""shape":[3],"shape":[3]"#),
        (r#""dtype":"F32","shape":[3]"#, r#""shape":[3]"#),
        (r#""b.bias""#, r#""b\u002ebias""#),
        (r#""format":"s3m""#, r#""format":3"#),
    ] {
        assert!(
            matches!(error(&edited(from, to)), Error::HeaderSyntax { .. }),
            "{to}"
        );
    }
    let mut bad_utf8 = valid("F32");
    bad_utf8[10] = 0xff;
    assert_eq!(error(&bad_utf8), Error::HeaderSyntax { offset: 10 });
}

#[test]
fn rejects_other_versions_and_bad_metadata() {
    assert_eq!(
        error(&edited(
            r#""format_version":"1""#,
            r#""format_version":"2""#
        )),
        Error::FormatVersion {
            found: 2,
            supported: 1
        }
    );
    let cases: [(&str, &str, Error); 9] = [
        (
            r#""format":"s3m""#,
            r#""format":"s3n""#,
            Error::BadMetadata { key: "format" },
        ),
        (
            r#""norm_epsilon":"1e-5","#,
            "",
            Error::MissingMetadata {
                key: "norm_epsilon",
            },
        ),
        (
            r#""norm_epsilon":"1e-5","#,
            r#""norm_epsilon":"1e-5","extra":"x","#,
            Error::BadMetadata {
                key: "__metadata__",
            },
        ),
        (
            r#""norm_epsilon":"1e-5","#,
            r#""norm_epsilon":"1e-5","norm_epsilon":"1e-5","#,
            Error::BadMetadata {
                key: "norm_epsilon",
            },
        ),
        (
            r#""precision":"f32""#,
            r#""precision":"i8""#,
            Error::BadMetadata { key: "precision" },
        ),
        // An int8 file must name the integer scheme ("none" is for float files).
        (
            r#""precision":"f32""#,
            r#""precision":"int8""#,
            Error::IntegerScheme {
                found: name("none"),
                supported: INTEGER_SCHEME,
            },
        ),
        (
            r#""integer_scheme":"none""#,
            r#""integer_scheme":"per-channel""#,
            Error::BadMetadata {
                key: "integer_scheme",
            },
        ),
        (
            r#"\"classes\":19"#,
            r#"\"classes\":19,\"dropout\":0.1"#,
            Error::BadMetadata { key: "config" },
        ),
        (
            r#"\"n_downsample\":3"#,
            r#"\"n_downsample\":5"#,
            Error::Config(ConfigError::OutOfRange {
                field: "encoder.n_downsample",
                value: 5,
                min: 2,
                max: 3,
            }),
        ),
    ];
    for (from, to, e) in cases {
        assert_eq!(error(&edited(from, to)), e, "{to}");
    }
    // The class table: one name and one colour of 0..=255 per class of the config.
    let (names, colors) = class_table();
    let classes = Error::BadMetadata { key: "classes" };
    let class_colors = Error::BadMetadata {
        key: "class_colors",
    };
    for (from, to, e) in [
        (names.as_str(), "[]", &classes),
        (names.as_str(), "null", &classes),
        (names.as_str(), r#"[\"road\""#, &classes),
        (r#"\"class 18\""#, r#"\"class 18\",\"class 19\""#, &classes),
        (r#"\"class 3\""#, "3", &classes),
        (colors.as_str(), "[]", &class_colors),
        ("[3,64,255]", "[300,64,255]", &class_colors),
        ("[3,64,255]", "[3,64]", &class_colors),
        ("[3,64,255]", "[3,-1,255]", &class_colors),
        ("[18,64,255]", "[18,64,255],[0,0,0]", &class_colors),
    ] {
        assert_eq!(&error(&edited(from, to)), e, "{to}");
    }
    let mut upper = valid("F32");
    let p = upper.windows(6).position(|w| w == b"crc32:").unwrap() + 6;
    upper[p..p + 8].copy_from_slice(b"ABCDEF12");
    assert_eq!(error(&upper), Error::BadMetadata { key: "checksum" });
}

#[test]
fn rejects_wrong_dtypes() {
    assert_eq!(
        error(&edited(r#""dtype":"F32""#, r#""dtype":"BF16""#)),
        Error::TensorDtype {
            name: name("b.bias")
        }
    );
    // An f16 tensor in an f32 file (offsets adjusted so that only the dtype is wrong).
    let body = format!("{},{}", metadata("f32"), tensors("F16"));
    assert_eq!(
        error(&build(&body, &data("F16"))),
        Error::TensorDtype {
            name: name("b.bias")
        }
    );
}

#[test]
fn detects_corruption() {
    let bytes = valid("F32");
    let mut flipped = bytes.clone();
    let last = flipped.len() - 1;
    flipped[last] ^= 0x10;
    assert!(matches!(error(&flipped), Error::Checksum { .. }));
    // Every single-bit flip anywhere is rejected, whatever error it gives.
    for bit in 0..bytes.len() * 8 {
        let mut f = bytes.clone();
        f[bit / 8] ^= 1 << (bit % 8);
        assert!(
            WeightFile::parse(&f, &mut TensorTable::new()).is_err(),
            "bit {bit} undetected"
        );
    }
}

#[test]
fn rejects_overlaps_holes_and_duplicates() {
    let overlap = edited(r#""data_offsets":[24,36]"#, r#""data_offsets":[20,32]"#);
    assert_eq!(
        error(&overlap),
        Error::TensorOffsets {
            name: name("b.bias")
        }
    );
    let wrong_size = edited(r#""data_offsets":[24,36]"#, r#""data_offsets":[24,40]"#);
    assert_eq!(
        error(&wrong_size),
        Error::TensorOffsets {
            name: name("b.bias")
        }
    );
    let outside = edited(r#""data_offsets":[36,40]"#, r#""data_offsets":[40,44]"#);
    assert_eq!(
        error(&outside),
        Error::TensorOffsets {
            name: name("c.scalar")
        }
    );
    // A hole at the end: data the table does not cover.
    let body = format!("{},{}", metadata("f32"), tensors("F32"));
    let mut more = data("F32");
    more.extend_from_slice(&[0; 4]);
    assert_eq!(
        error(&build(&body, &more)),
        Error::TensorOffsets {
            name: name("c.scalar")
        }
    );
    let body = format!(
        concat!(
            r#"{},"a.weight":{{"dtype":"F32","shape":[2,3],"data_offsets":[0,24]}},"#,
            r#""b.bias":{{"dtype":"F32","shape":[3],"data_offsets":[24,36]}},"#,
            r#""b.bias":{{"dtype":"F32","shape":[1],"data_offsets":[36,40]}}"#
        ),
        metadata("f32")
    );
    let duplicate = build(&body, &data("F32"));
    assert_eq!(
        error(&duplicate),
        Error::DuplicateTensor {
            name: name("b.bias")
        }
    );
}

#[test]
fn bounds_names_and_the_table() {
    let long = "x".repeat(MAX_NAME + 1);
    assert!(matches!(
        error(&edited(r#""c.scalar""#, &format!("\"{long}\""))),
        Error::NameTooLong { .. }
    ));
    // Zero-size tensors: a full table parses, one more does not.
    for (n, ok) in [(MAX_TENSORS, true), (MAX_TENSORS + 1, false)] {
        let mut body = metadata("f32");
        for i in 0..n {
            body.push_str(&format!(
                r#","t{i:05}":{{"dtype":"F32","shape":[0],"data_offsets":[0,0]}}"#
            ));
        }
        let file = build(&body, &[]);
        match WeightFile::parse(&file, &mut TensorTable::new()) {
            Ok(f) => {
                assert!(ok);
                assert_eq!(f.tensor_count(), n);
                assert!(f.tensor("t00017", &[0]).is_ok());
                assert_eq!(f.tensors().count(), n);
            }
            Err(e) => {
                assert!(!ok);
                assert_eq!(e, Error::TooManyTensors { max: MAX_TENSORS });
            }
        }
    }
}

/// An int8 file: one tensor of each integer dtype, listed out of order.
fn int8_file(scheme: &str, extra: &str) -> Vec<u8> {
    let meta = metadata("int8").replace(
        r#""integer_scheme":"none""#,
        &format!(r#""integer_scheme":"{scheme}""#),
    );
    let body = format!(
        concat!(
            r#"{},"w.weight":{{"dtype":"I8","shape":[2,2],"data_offsets":[0,4]}},"#,
            r#""w.bias":{{"dtype":"I32","shape":[3],"data_offsets":[6,18]}},"#,
            r#""t.table":{{"dtype":"I16","shape":[1],"data_offsets":[4,6]}},"#,
            r#""u.labels":{{"dtype":"U8","shape":[2],"data_offsets":[18,20]}}{}"#
        ),
        meta, extra
    );
    let mut data = Vec::new();
    data.extend_from_slice(&[0x80, 0xff, 0x00, 0x7f]);
    data.extend_from_slice(&(-2i16).to_le_bytes());
    for v in [i32::MIN, -1, 1 << 30] {
        data.extend_from_slice(&v.to_le_bytes());
    }
    data.extend_from_slice(&[7, 255]);
    build(&body, &data)
}

#[test]
fn reads_int8_files_and_their_integer_tensors() {
    let bytes = int8_file(INTEGER_SCHEME, "");
    let mut table = TensorTable::new();
    let f = WeightFile::parse(&bytes, &mut table).unwrap();
    assert_eq!(f.precision(), Precision::Int8);
    let w = f.tensor("w.weight", &[2, 2]).unwrap();
    assert_eq!(w.i8s().unwrap(), &[-128, -1, 0, 127]);
    // The I32 data starts at byte 6 of the data section: unaligned, read byte-wise.
    let b = f.tensor("w.bias", &[3]).unwrap();
    let all: Vec<i32> = b.i32s().unwrap().collect();
    assert_eq!(all, [i32::MIN, -1, 1 << 30]);
    assert_eq!(b.i32_at(2), Ok(1 << 30));
    assert_eq!(
        b.i32_at(3),
        Err(Error::LengthMismatch {
            expected: 3,
            got: 4
        })
    );
    assert!(b.i32_at(usize::MAX).is_err());
    let t = f.tensor("t.table", &[1]).unwrap();
    assert_eq!((t.i16_at(0), t.i16s().unwrap().len()), (Ok(-2), 1));
    assert_eq!(
        f.tensor("u.labels", &[2]).unwrap().u8s(),
        Ok(&[7u8, 255][..])
    );
    // Every accessor checks the dtype; integer tensors are never widened to f32.
    let wrong = Err(Error::TensorDtype {
        name: name("w.bias"),
    });
    assert_eq!(b.i8s().map(|_| ()), wrong);
    assert_eq!(b.i16_at(0).map(|_| ()), wrong);
    assert_eq!(b.read(0, &mut [0.0]), wrong);
    assert!(w.i32s().is_err() && w.u8s().is_err() && t.i32_at(0).is_err());
}

#[test]
fn int8_files_name_the_scheme_and_hold_integers_only() {
    assert_eq!(
        error(&int8_file("s3m-int8/2", "")),
        Error::IntegerScheme {
            found: name("s3m-int8/2"),
            supported: INTEGER_SCHEME,
        }
    );
    let float = r#","x.weight":{"dtype":"F32","shape":[0],"data_offsets":[20,20]}"#;
    assert_eq!(
        error(&int8_file(INTEGER_SCHEME, float)),
        Error::TensorDtype {
            name: name("x.weight")
        }
    );
    // A float file stays "none"; an integer tensor in it is refused.
    assert_eq!(
        error(&edited(
            r#""integer_scheme":"none""#,
            r#""integer_scheme":"s3m-int8/1""#
        )),
        Error::BadMetadata {
            key: "integer_scheme"
        }
    );
    let body = format!(
        r#"{},"a":{{"dtype":"I8","shape":[4],"data_offsets":[0,4]}}"#,
        metadata("f32")
    );
    assert_eq!(
        error(&build(&body, &[0; 4])),
        Error::TensorDtype { name: name("a") }
    );
}
