//! docs/results.md quotes `s3m eval`'s tables for the bundled int8 model on the held-out
//! synthetic street scenes (`s3m synth --seed 1000 --frames 40 --size 640x192 --variation all`;
//! the model was trained on seed 1). This renders those scenes again, evaluates the committed
//! model on the core and checks that the quoted text is what it prints, and that its disparity
//! beats OpenCV SGBM's on the same scenes. The int8 network is integer arithmetic end to end,
//! so the figures are the same on every machine.

use s3m::eval::{EvalArgs, evaluate};
use s3m::score::Tables;
use s3m_data::Format;
use s3m_synth::{Layout, Scenes, SynthArgs, ThingsConfig};
use s3m_tests::repo_root;
use std::path::Path;

/// OpenCV SGBM on these 40 frames (`scripts/sgbm.py` + `s3m score`, docs/results.md): EPE px,
/// PEP>3 %.
const SGBM: (f64, f64) = (2.542, 23.22);

fn held_out_scenes(out: &Path) {
    s3m_synth::run(&SynthArgs {
        out: out.to_path_buf(),
        seed: 1000,
        frames: 40,
        start: 0,
        layout: Layout::Kitti2015,
        kind: Scenes::Streets,
        max_disparity: ThingsConfig::default().max_disparity,
        size: Some((640, 192)),
        variation: "all".into(),
        scene: 1,
        fx: None,
        fy: None,
        cx: None,
        cy: None,
        baseline: None,
        camera_height: None,
        preview: false,
        camera_effects: false,
        rectification_error: 0.0,
    })
    .unwrap();
}

#[test]
fn results_md_quotes_what_eval_prints_for_the_bundled_model() {
    let dir = tempfile::tempdir().unwrap();
    held_out_scenes(dir.path());
    let (scores, _) = evaluate(&EvalArgs {
        model: repo_root().join("models/edge-synthetic-int8.safetensors"),
        data: dir.path().join("training"),
        format: Format::Kitti2015,
        max_disparity: 192.0,
        json: false,
        limit: None,
        jobs: Some(2),
        per_frame: false,
        error_maps: None,
    })
    .unwrap();
    // The README's pair is frame 6 of these scenes (samples/README.md).
    for (sample, rendered) in [("left", "image_2"), ("right", "image_3")] {
        let bundled =
            std::fs::read(repo_root().join(format!("samples/street/{sample}.png"))).unwrap();
        let path = dir
            .path()
            .join(format!("training/{rendered}/000006_10.png"));
        assert!(
            bundled == std::fs::read(path).unwrap(),
            "samples/street/{sample}.png"
        );
    }
    let text = Tables(&scores).to_string();
    let results = std::fs::read_to_string(repo_root().join("docs/results.md")).unwrap();
    assert!(
        results.contains(&text),
        "docs/results.md does not quote what s3m eval prints for the bundled int8 model:\n{text}"
    );
    let stereo = scores.stereo.expect("joint model: stereo scored");
    assert!(
        stereo.epe < SGBM.0 && stereo.pep3 < SGBM.1,
        "bundled model EPE {} px, PEP>3 {} % vs SGBM {:?}",
        stereo.epe,
        stereo.pep3,
        SGBM
    );
}
