//! `s3m score` on the shared real KITTI 2015 frame.

use s3m::score::{ScoreArgs, score};
use s3m_data::{Format, read_kitti_disparity};

/// Prediction = 1.1 × GT on the sparse LiDAR pixels (stored to 1/256 px): the error is
/// 10 % of the GT everywhere, so D1 (> 3 px and > 5 %) counts the GT above 30 px and PEP>1 the
/// GT above 10 px — both strict subsets of this frame, so pooling and thresholds are exercised.
#[test]
fn scaled_ground_truth_on_the_real_frame() {
    let Some(data) = s3m_tests::shared_data("scaled_ground_truth_on_the_real_frame") else {
        return;
    };
    let training = data.join("kitti2015/training");
    let gt = read_kitti_disparity(&training.join("disp_occ_0/000000_10.png")).unwrap();
    let stored = |d: f32| (f64::from(d) * 1.1 * 256.0).round() / 256.0;
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("disp_0")).unwrap();
    let scaled: Vec<u16> = gt
        .values
        .iter()
        .zip(&gt.valid)
        .map(|(&d, &v)| if v { (stored(d) * 256.0) as u16 } else { 0 })
        .collect();
    image::ImageBuffer::<image::Luma<u16>, _>::from_raw(gt.width, gt.height, scaled)
        .unwrap()
        .save(dir.path().join("disp_0/000000_10.png"))
        .unwrap();
    let args = ScoreArgs {
        pred: dir.path().to_path_buf(),
        gt: training,
        format: Format::Kitti2015,
        max_disparity: 192.0,
        json: true,
        per_frame: false,
        error_maps: None,
    };
    let s = score(&args).unwrap();
    let m = s.stereo.unwrap();
    assert_eq!(
        m.pixels, 88975,
        "valid LiDAR pixels of 000000_10 (all below 192 px)"
    );
    let errors: Vec<f64> = gt
        .values
        .iter()
        .zip(&gt.valid)
        .filter(|p| *p.1)
        .map(|(&d, _)| stored(d) - f64::from(d))
        .collect();
    let n = errors.len() as f64;
    let share = |t: f64| 100.0 * errors.iter().filter(|&&e| e > t).count() as f64 / n;
    assert!(
        (m.epe - errors.iter().sum::<f64>() / n).abs() < 1e-4,
        "{}",
        m.epe
    );
    assert!(
        (m.pep1 - share(1.0)).abs() < 1e-9 && m.pep1 > 50.0 && m.pep1 < 100.0,
        "{}",
        m.pep1
    );
    assert!(
        (m.pep3 - share(3.0)).abs() < 1e-9 && m.pep3 > 10.0 && m.pep3 < 90.0,
        "{}",
        m.pep3
    );
    assert_eq!(m.d1, m.pep3, "a 10 % error is always above 5 %");
    assert!(
        s.segmentation.is_none(),
        "no semantic/ predictions, so no segmentation table"
    );
}
