//! Writes `models/micro-f32.safetensors`: an f32 model of the smallest network the config
//! allows (1–2 channels, one GRU level and iteration), so that an inference in the `infer`
//! and `weight_edit` targets costs well under a millisecond, where the tiny preset's costs
//! tens under coverage instrumentation. The trainer (which would need Burn) is not needed:
//! the core's own validation names each tensor the network reads and its shape, and the file
//! grows until it loads. Values are random (seed fixed), running variances positive.
//!
//! `cargo run --manifest-path fuzz/Cargo.toml --no-default-features --example micro_model -- OUT`

use s3m_core::{Error, Model};
use serde_json::{Map, Value, json};

const CONFIG: &str = r#"{"preset":"tiny","task":"joint","encoder":{"widths":[2,2,2,2],"n_downsample":2,"norm":"batch","matching_norm":"batch","matching_channels":2},"corr":{"levels":1,"radius":1,"implementation":"reg"},"update":{"gru_levels":1,"hidden":2,"motion":[2,2,2,2],"head_hidden":2,"slow_fast":false,"train_iters":1,"test_iters":1},"ffa":{"disparity_encoder":{"block":"basic","blocks":[1,1,1,1],"stem":2,"widths":[1,1,1,1]},"taps":[1,2,3],"fusion":"add","detach_disparity":false},"classes":2,"max_disparity":192.0}"#;

fn main() {
    let out = std::env::args().nth(1).expect("usage: micro_model OUT");
    let mut tensors: Vec<(String, Vec<usize>)> = Vec::new();
    let file = loop {
        let file = build(&tensors);
        match Model::new(&file, &mut s3m_core::TensorTable::new()) {
            Ok(_) => break file,
            Err(Error::TensorMissing { name }) => tensors.push((name.as_str().into(), vec![1])),
            Err(Error::TensorShape { name, expected, .. }) => {
                let t = tensors.iter_mut().find(|t| t.0 == name.as_str());
                t.expect("a tensor of this file").1 = expected.as_slice().to_vec();
            }
            Err(e) => panic!("{e}"),
        }
    };
    std::fs::write(&out, &file).expect("the output is writable");
    println!(
        "wrote {out} ({} bytes, {} tensors)",
        file.len(),
        tensors.len()
    );
}

/// The file of `tensors` (sorted by name, data in that order), checksum patched in.
fn build(tensors: &[(String, Vec<usize>)]) -> Vec<u8> {
    let mut sorted = tensors.to_vec();
    sorted.sort();
    let mut header = Map::new();
    header.insert(
        "__metadata__".into(),
        json!({
            "format": "s3m", "format_version": "1", "config": CONFIG,
            "classes": r#"["road","car"]"#, "class_colors": "[[128,64,128],[0,0,142]]",
            "input_normalisation": r#"{"layout":"rgb8","scale":0.007843138,"offset":-1.0}"#,
            "norm_epsilon": "0.00001", "precision": "f32", "integer_scheme": "none",
            "checksum": "crc32:00000000",
        }),
    );
    let mut data = Vec::new();
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    for (name, shape) in &sorted {
        let begin = data.len();
        for _ in 0..shape.iter().product::<usize>() {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let u = (seed >> 40) as f32 / (1u64 << 24) as f32;
            let v = match name.ends_with("running_var") {
                true => 0.5 + u,
                false => u - 0.5,
            };
            data.extend_from_slice(&v.to_le_bytes());
        }
        header.insert(
            name.clone(),
            json!({"dtype": "F32", "shape": shape, "data_offsets": [begin, data.len()]}),
        );
    }
    let mut text = Value::Object(header).to_string();
    while !(8 + text.len()).is_multiple_of(8) {
        text.push(' ');
    }
    let mut file = (text.len() as u64).to_le_bytes().to_vec();
    file.extend_from_slice(text.as_bytes());
    file.extend_from_slice(&data);
    s3m_core::file::crc32::seal(&mut file);
    file
}
