//! The `__metadata__` values the core reads. `config` and `input_normalisation` are JSON
//! documents stored as JSON strings; they are read in place by the nested lexer, strictly:
//! every field once, no unknown keys (a key the core does not know could change what the
//! network computes).

use super::json::Lexer;
use super::{Normalisation, Precision};
use crate::Error;
use crate::config::{
    BlockKind, Config, CorrConfig, CorrImpl, DisparityEncoderConfig, EncoderConfig, FfaConfig,
    Fusion, Norm, Task, UpdateConfig,
};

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

/// `input_normalisation`: `{"layout": "rgb8", "scale": s, "offset": o}`, finite s and o.
pub fn normalisation(text: &str, base: usize) -> Result<Normalisation, Error> {
    let mut lx = Lexer::nested(text, base);
    let (mut layout, mut scale, mut offset) = (None, None, None);
    let read = object(&mut lx, |lx, key| match key {
        "layout" => set(&mut layout, choice(lx, &[("rgb8", ())])?),
        "scale" => set(&mut scale, float(lx)?),
        "offset" => set(&mut offset, float(lx)?),
        _ => None,
    });
    let n = read.and_then(|()| {
        lx.finish().ok()?;
        layout?;
        Some(Normalisation {
            scale: scale.filter(|s: &f32| s.is_finite())?,
            offset: offset.filter(|o: &f32| o.is_finite())?,
        })
    });
    n.ok_or(Error::BadMetadata {
        key: "input_normalisation",
    })
}

/// `config`: the trainer's `ModelConfig` as serde writes it (`preset` and the core's
/// [`Config`] flattened; enums as lowercase variant names). Not yet validated.
pub fn config(text: &str, base: usize) -> Result<Config, Error> {
    let mut lx = Lexer::nested(text, base);
    let c = read_config(&mut lx).filter(|_| lx.finish().is_ok());
    c.ok_or(Error::BadMetadata { key: "config" })
}

fn read_config(lx: &mut Lexer<'_>) -> Option<Config> {
    let (mut preset, mut task, mut encoder, mut corr) = (None, None, None, None);
    let (mut update, mut ffa, mut classes, mut max_disparity) = (None, None, None, None);
    object(lx, |lx, key| match key {
        "preset" => set(&mut preset, lx.string().ok()?),
        "task" => set(
            &mut task,
            choice(
                lx,
                &[
                    ("joint", Task::Joint),
                    ("stereoonly", Task::StereoOnly),
                    ("segmentationonly", Task::SegmentationOnly),
                ],
            )?,
        ),
        "encoder" => set(&mut encoder, read_encoder(lx)?),
        "corr" => set(&mut corr, read_corr(lx)?),
        "update" => set(&mut update, read_update(lx)?),
        "ffa" => set(&mut ffa, read_ffa(lx)?),
        "classes" => set(&mut classes, int(lx)?),
        "max_disparity" => set(&mut max_disparity, float(lx)?),
        _ => None,
    })?;
    preset?;
    Some(Config {
        task: task?,
        encoder: encoder?,
        corr: corr?,
        update: update?,
        ffa: ffa?,
        classes: classes?,
        max_disparity: max_disparity?,
    })
}

fn read_encoder(lx: &mut Lexer<'_>) -> Option<EncoderConfig> {
    let (mut widths, mut n_downsample, mut norm_) = (None, None, None);
    let (mut matching_norm, mut matching_channels) = (None, None);
    object(lx, |lx, key| match key {
        "widths" => set(&mut widths, ints(lx)?),
        "n_downsample" => set(&mut n_downsample, int(lx)?),
        "norm" => set(&mut norm_, norm(lx)?),
        "matching_norm" => set(&mut matching_norm, norm(lx)?),
        "matching_channels" => set(&mut matching_channels, int(lx)?),
        _ => None,
    })?;
    Some(EncoderConfig {
        widths: widths?,
        n_downsample: n_downsample?,
        norm: norm_?,
        matching_norm: matching_norm?,
        matching_channels: matching_channels?,
    })
}

fn read_corr(lx: &mut Lexer<'_>) -> Option<CorrConfig> {
    let (mut levels, mut radius, mut implementation) = (None, None, None);
    object(lx, |lx, key| match key {
        "levels" => set(&mut levels, int(lx)?),
        "radius" => set(&mut radius, int(lx)?),
        "implementation" => set(
            &mut implementation,
            choice(lx, &[("reg", CorrImpl::Reg), ("alt", CorrImpl::Alt)])?,
        ),
        _ => None,
    })?;
    Some(CorrConfig {
        levels: levels?,
        radius: radius?,
        implementation: implementation?,
    })
}

fn read_update(lx: &mut Lexer<'_>) -> Option<UpdateConfig> {
    let (mut gru_levels, mut hidden, mut motion, mut head_hidden) = (None, None, None, None);
    let (mut slow_fast, mut train_iters, mut test_iters) = (None, None, None);
    object(lx, |lx, key| match key {
        "gru_levels" => set(&mut gru_levels, int(lx)?),
        "hidden" => set(&mut hidden, int(lx)?),
        "motion" => set(&mut motion, ints(lx)?),
        "head_hidden" => set(&mut head_hidden, int(lx)?),
        "slow_fast" => set(&mut slow_fast, lx.boolean().ok()?),
        "train_iters" => set(&mut train_iters, int(lx)?),
        "test_iters" => set(&mut test_iters, int(lx)?),
        _ => None,
    })?;
    Some(UpdateConfig {
        gru_levels: gru_levels?,
        hidden: hidden?,
        motion: motion?,
        head_hidden: head_hidden?,
        slow_fast: slow_fast?,
        train_iters: train_iters?,
        test_iters: test_iters?,
    })
}

fn read_ffa(lx: &mut Lexer<'_>) -> Option<FfaConfig> {
    let (mut disparity_encoder, mut taps, mut fusion, mut detach) = (None, None, None, None);
    object(lx, |lx, key| match key {
        "disparity_encoder" => set(&mut disparity_encoder, read_disparity_encoder(lx)?),
        "taps" => set(&mut taps, ints(lx)?),
        "fusion" => set(
            &mut fusion,
            choice(lx, &[("add", Fusion::Add), ("concat", Fusion::Concat)])?,
        ),
        "detach_disparity" => set(&mut detach, lx.boolean().ok()?),
        _ => None,
    })?;
    Some(FfaConfig {
        disparity_encoder: disparity_encoder?,
        taps: taps?,
        fusion: fusion?,
        detach_disparity: detach?,
    })
}

fn read_disparity_encoder(lx: &mut Lexer<'_>) -> Option<DisparityEncoderConfig> {
    let (mut block, mut blocks, mut stem, mut widths) = (None, None, None, None);
    object(lx, |lx, key| match key {
        "block" => set(
            &mut block,
            choice(
                lx,
                &[
                    ("basic", BlockKind::Basic),
                    ("bottleneck", BlockKind::Bottleneck),
                ],
            )?,
        ),
        "blocks" => set(&mut blocks, ints(lx)?),
        "stem" => set(&mut stem, int(lx)?),
        "widths" => set(&mut widths, ints(lx)?),
        _ => None,
    })?;
    Some(DisparityEncoderConfig {
        block: block?,
        blocks: blocks?,
        stem: stem?,
        widths: widths?,
    })
}

/// Reads one object, calling `member` for each key with the cursor on its value; `None`
/// (an unknown key, a bad value, a repeated key) ends the read.
fn object<'a>(
    lx: &mut Lexer<'a>,
    mut member: impl FnMut(&mut Lexer<'a>, &str) -> Option<()>,
) -> Option<()> {
    lx.begin_object().ok()?;
    let mut first = true;
    while let Some((key, _)) = lx.next_key(&mut first).ok()? {
        member(lx, key)?;
    }
    Some(())
}

/// Fills `slot` once; a second value for the same key is an error.
fn set<T>(slot: &mut Option<T>, value: T) -> Option<()> {
    slot.is_none().then(|| *slot = Some(value))
}

fn int(lx: &mut Lexer<'_>) -> Option<usize> {
    lx.number().ok()?.parse().ok()
}

fn float(lx: &mut Lexer<'_>) -> Option<f32> {
    lx.number().ok()?.parse().ok()
}

/// An array of exactly `N` integers.
fn ints<const N: usize>(lx: &mut Lexer<'_>) -> Option<[usize; N]> {
    let mut out = [0; N];
    lx.begin_array().ok()?;
    let mut first = true;
    for v in &mut out {
        lx.next_item(&mut first).ok()?.then_some(())?;
        *v = int(lx)?;
    }
    (!lx.next_item(&mut first).ok()?).then_some(out)
}

/// A string that is one of `names`.
fn choice<T: Copy>(lx: &mut Lexer<'_>, names: &[(&str, T)]) -> Option<T> {
    let (text, _) = lx.string().ok()?;
    names.iter().find(|(n, _)| *n == text).map(|&(_, v)| v)
}

fn norm(lx: &mut Lexer<'_>) -> Option<Norm> {
    choice(
        lx,
        &[
            ("batch", Norm::Batch),
            ("instance", Norm::Instance),
            ("none", Norm::None),
        ],
    )
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// What serde_json writes for the `edge` preset, escaped as a metadata string.
    pub(crate) const EDGE: &str = r#"{\"preset\":\"edge\",\"task\":\"joint\",\"encoder\":{\"widths\":[32,48,64,64],\"n_downsample\":3,\"norm\":\"batch\",\"matching_norm\":\"batch\",\"matching_channels\":128},\"corr\":{\"levels\":4,\"radius\":4,\"implementation\":\"reg\"},\"update\":{\"gru_levels\":2,\"hidden\":64,\"motion\":[32,32,32,32],\"head_hidden\":128,\"slow_fast\":true,\"train_iters\":7,\"test_iters\":7},\"ffa\":{\"disparity_encoder\":{\"block\":\"basic\",\"blocks\":[2,2,2,2],\"stem\":32,\"widths\":[32,64,128,256]},\"taps\":[1,2,3],\"fusion\":\"add\",\"detach_disparity\":false},\"classes\":19,\"max_disparity\":192.0}"#;

    #[test]
    fn reads_the_edge_config() {
        let c = config(EDGE, 0).unwrap();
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

    #[test]
    fn rejects_unknown_missing_repeated_and_malformed_fields() {
        let bad = Err(Error::BadMetadata { key: "config" });
        let edits: [(&str, &str); 9] = [
            (r#"\"classes\":19"#, r#"\"classes\":19,\"extra\":1"#),
            (r#"\"classes\":19,"#, ""),
            (r#"\"classes\":19"#, r#"\"classes\":19,\"classes\":19"#),
            (r#"\"classes\":19"#, r#"\"classes\":19.0"#),
            (r#"\"classes\":19"#, r#"\"classes\":-19"#),
            (r#"[1,2,3]"#, r#"[1,2]"#),
            (r#"[1,2,3]"#, r#"[1,2,3,4]"#),
            (r#"\"joint\""#, r#"\"stereo-only\""#),
            (r#"\"edge\""#, r#"\"ed\\\\ge\""#),
        ];
        for (from, to) in edits {
            let mut buf = [0u8; 1024];
            let text = replace(EDGE, from, to, &mut buf);
            assert_eq!(config(text, 0), bad, "{text}");
        }
        assert_eq!(config(&EDGE[..EDGE.len() - 1], 0), bad);
    }

    #[test]
    fn reads_the_scalar_values() {
        let n = normalisation(
            r#"{\"layout\":\"rgb8\",\"scale\":0.007843138,\"offset\":-1.0}"#,
            0,
        );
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
        assert_eq!(normalisation(r#"{\"layout\":\"rgb8\"}"#, 0), bad_n);
        assert_eq!(
            normalisation(r#"{\"layout\":\"bgr8\",\"scale\":1,\"offset\":0}"#, 0),
            bad_n
        );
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
