//! `s3m eval`, `s3m infer --data` and `s3m score` on the stereo-only formats the trainer reads
//! (KITTI 2012, FlyingThings3D): the bundled int8 model on the shared real frames, disparity
//! scored and segmentation not (these sets have no labels), and the same EPE whether the core's
//! output is scored directly (`eval`) or through KITTI result files (`infer` then `score`).

use s3m::eval::{EvalArgs, evaluate};
use s3m::infer::{InferArgs, run};
use s3m::score::{ScoreArgs, result_name, score};
use s3m_data::Format;
use s3m_tests::repo_root;
use std::path::Path;

fn eval(format: Format, data: &Path, error_maps: &Path) -> s3m::score::Scores {
    let (scores, _) = evaluate(&EvalArgs {
        model: repo_root().join("models/edge-synthetic-int8.safetensors"),
        data: data.to_path_buf(),
        format,
        max_disparity: 192.0,
        json: false,
        limit: None,
        jobs: Some(2),
        per_frame: true,
        error_maps: Some(error_maps.to_path_buf()),
    })
    .unwrap();
    scores
}

/// A frame's error picture: its (coloured, warm) pixel counts, checked to be the ground
/// truth's size; warm is KITTI's devkit colours from the D1 threshold up.
fn error_pixels(path: &Path, size: (u32, u32)) -> (u64, u64) {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8();
    assert_eq!(img.dimensions(), size, "{}", path.display());
    let warm = [
        [254, 224, 144],
        [253, 174, 97],
        [244, 109, 67],
        [215, 48, 39],
        [165, 0, 38],
    ];
    img.pixels().fold((0, 0), |(c, w), p| {
        (
            c + u64::from(p.0 != [0, 0, 0]),
            w + u64::from(warm.contains(&p.0)),
        )
    })
}

#[test]
fn stereo_only_sets_are_scored_on_disparity_through_eval_and_score_alike() {
    let Some(shared) = s3m_tests::shared_data("stereo_only_sets_are_scored") else {
        return;
    };
    for (format, root, frames) in [
        (Format::Kitti2012, shared.join("kitti2012/training"), 1),
        (Format::FlyingThings3d, shared.join("flyingthings3d"), 2),
    ] {
        let maps = tempfile::tempdir().unwrap();
        let direct = eval(format, &root, maps.path());
        assert_eq!(direct.frames, frames, "{format}");
        assert!(
            direct.segmentation.is_none(),
            "{format}: no labels to score"
        );
        let stereo = direct.stereo.expect("disparity scored");
        assert!(
            stereo.pixels > 100_000,
            "{format}: {} GT pixels",
            stereo.pixels
        );
        // Each frame's own metrics: they add up to the pooled pixels, and the pooled EPE lies
        // between the frames' (a pixel-weighted mean of them).
        assert_eq!(direct.per_frame.len(), frames, "{format}");
        let pixels: u64 = direct.per_frame.iter().map(|(_, m)| m.pixels).sum();
        assert_eq!(pixels, stereo.pixels, "{format}");
        let epes: Vec<f64> = direct.per_frame.iter().map(|(_, m)| m.epe).collect();
        let (lo, hi) = epes
            .iter()
            .fold((f64::MAX, 0.0f64), |(a, b), &e| (a.min(e), b.max(e)));
        assert!(
            lo - 1e-9 <= stereo.epe && stereo.epe <= hi + 1e-9,
            "{format}: {epes:?}"
        );
        let (mean_epe, _) = direct.frame_mean().unwrap();
        assert!((mean_epe - epes.iter().sum::<f64>() / frames as f64).abs() < 1e-12);
        let set = s3m_data::open(format, &root).unwrap();
        for (i, (name, m)) in direct.per_frame.iter().enumerate() {
            eprintln!("{format} {name}: EPE {:.3} px, D1 {:.2} %", m.epe, m.d1);
            // The error picture colours exactly the scored pixels, its warm ones are D1's
            // outliers (up to pixels on the threshold itself).
            let gt = set.ground_truth(i).unwrap().disparity.unwrap();
            let file = maps
                .path()
                .join(format!("{}.png", result_name(format, set.as_ref(), i)));
            let (coloured, warm) = error_pixels(&file, (gt.width, gt.height));
            assert_eq!(coloured, m.pixels, "{format} {name}");
            let outliers = m.d1 / 100.0 * m.pixels as f64;
            assert!(
                (warm as f64 - outliers).abs() <= 2.0,
                "{format} {name}: {warm} warm pixels, {outliers} outliers"
            );
        }
        let out = tempfile::tempdir().unwrap();
        run(&InferArgs {
            model: repo_root().join("models/edge-synthetic-int8.safetensors"),
            left: None,
            right: None,
            data: Some(root.clone()),
            format: Some(format),
            out: out.path().to_path_buf(),
            jobs: Some(2),
            threads: 1,
            disparity_max: None,
        })
        .unwrap();
        assert!(
            !out.path().join("semantic").exists(),
            "{format}: nothing to score labels against"
        );
        let scored = score(&ScoreArgs {
            pred: out.path().to_path_buf(),
            gt: root,
            format,
            max_disparity: 192.0,
            json: false,
            per_frame: true,
            error_maps: Some(out.path().join("errors")),
        })
        .unwrap();
        // Through the files, the same pictures of the same sizes.
        for i in 0..frames {
            let name = result_name(format, set.as_ref(), i);
            let gt = set.ground_truth(i).unwrap().disparity.unwrap();
            let files =
                |d: &Path| error_pixels(&d.join(format!("{name}.png")), (gt.width, gt.height));
            assert_eq!(
                files(&out.path().join("errors")).0,
                files(maps.path()).0,
                "{format} {name}"
            );
        }
        // Frame for frame the same rows, to KITTI's 1/256 px.
        assert_eq!(scored.per_frame.len(), direct.per_frame.len(), "{format}");
        for ((a, x), (b, y)) in scored.per_frame.iter().zip(&direct.per_frame) {
            assert_eq!((a, x.pixels), (b, y.pixels), "{format}");
            assert!((x.epe - y.epe).abs() < 1.0 / 256.0, "{format} {a}");
        }
        let through_files = scored.stereo.unwrap();
        eprintln!(
            "{format}: EPE {:.3} px, D1 {:.2} % (eval); {:.3} px, {:.2} % (infer + score)",
            stereo.epe, stereo.d1, through_files.epe, through_files.d1
        );
        assert_eq!(through_files.pixels, stereo.pixels, "{format}");
        // KITTI's files store disparity to 1/256 px.
        assert!(
            (through_files.epe - stereo.epe).abs() < 1.0 / 256.0,
            "{format}"
        );
    }
}

#[test]
fn a_list_file_is_refused_with_the_formats_taken() {
    let e = s3m::score::label_space("score", Format::List)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("--format list is not supported") && e.contains("flyingthings3d"),
        "{e}"
    );
    assert!(
        s3m::score::label_space("eval", Format::Middlebury)
            .unwrap()
            .is_empty()
    );
    assert_eq!(
        s3m::score::label_space("eval", Format::Kitti2015)
            .unwrap()
            .len(),
        19
    );
}
