//! run.sh's verdict on the aarch64 image (firmware-sim/image-decision.sh): a failed build
//! fails everywhere; a target or QEMU that cannot be installed is a skip on a user's machine
//! and a failure under CI=true. run.sh used to print SKIPPED and pass for all three.

use std::process::Command;

fn decision(build_status: u8, qemu: &str, ci: bool) -> String {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../image-decision.sh");
    let out = Command::new("bash")
        .arg("-c")
        .arg(format!(
            ". {script} && image_decision {build_status} {qemu}"
        ))
        .env("CI", if ci { "true" } else { "" })
        .output()
        .expect("bash runs");
    assert!(out.status.success());
    String::from_utf8(out.stdout).unwrap().trim().to_string()
}

#[test]
fn a_failed_image_build_fails_and_ci_never_skips() {
    for ci in [false, true] {
        assert_eq!(decision(0, "yes", ci), "run");
        let failed = decision(1, "yes", ci);
        assert!(
            failed.starts_with("fail: the aarch64 image does not build"),
            "{failed}"
        );
    }
    assert!(decision(3, "yes", false).starts_with("skip: the Rust target"));
    assert!(decision(0, "no", false).starts_with("skip: QEMU"));
    assert!(decision(3, "yes", true).starts_with("fail: the Rust target"));
    assert!(decision(0, "no", true).starts_with("fail: QEMU"));
}
