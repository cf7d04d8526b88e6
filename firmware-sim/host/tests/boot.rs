//! The host build's boot self-check and its defmt log, decoded with defmt-decoder, without a
//! model (this package's tests run without the trainer; firmware-sim/tool's tests run real
//! models end to end).

use std::process::Command;

fn run(dir: &std::path::Path, weights: &[u8], extra: &[&str]) -> (i32, Vec<s3m_ecu_host::LogLine>) {
    let w = dir.join("weights.safetensors");
    std::fs::write(&w, weights).unwrap();
    let status = Command::new(env!("CARGO_BIN_EXE_s3m-ecu-host"))
        .current_dir(dir)
        .arg("--weights")
        .arg(&w)
        .args(["--width", "96", "--height", "64"])
        .args(extra)
        .status()
        .expect("runs");
    let elf = std::fs::read(env!("CARGO_BIN_EXE_s3m-ecu-host")).unwrap();
    let log = std::fs::read(dir.join("defmt.bin")).unwrap();
    let lines = s3m_ecu_host::decode_log(&elf, &log).expect("every frame decodes");
    (status.code().unwrap(), lines)
}

fn temp() -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!(
        "s3m-ecu-host-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn weights_that_are_no_weight_file_are_refused_with_an_error_line() {
    let d = temp();
    let (status, lines) = run(&d, b"not a weight file at all", &["--scratch-len", "1000"]);
    assert_eq!(status, 2);
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert_eq!(lines[0].level, "error");
    assert!(
        lines[0]
            .message
            .starts_with("boot: FAILED: linked weights (24 B) rejected: "),
        "{}",
        lines[0]
    );
    assert!(!d.join("results.bin").exists());
    std::fs::remove_dir_all(d).unwrap();
}

#[test]
fn a_log_cut_mid_frame_is_not_decoded_as_a_line() {
    let d = temp();
    let (_, lines) = run(&d, &[0u8; 64], &[]);
    assert_eq!(lines.len(), 1);
    let elf = std::fs::read(env!("CARGO_BIN_EXE_s3m-ecu-host")).unwrap();
    let log = std::fs::read(d.join("defmt.bin")).unwrap();
    // Without its last byte (the frame delimiter) the frame is incomplete: no line.
    let cut = s3m_ecu_host::decode_log(&elf, &log[..log.len() - 1]).unwrap();
    assert!(cut.is_empty(), "{cut:?}");
    std::fs::remove_dir_all(d).unwrap();
}
