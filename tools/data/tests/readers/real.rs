//! The real samples of `shared/data`. Every expected number below was computed independently
//! of this crate, in Python with numpy and Pillow, from the files themselves (the commands are
//! given next to the numbers).

use crate::fixtures::shared_data;
use s3m_core::classes::IGNORE;
use s3m_data::{DataError, Format, Labels};

/// Pixels per label id, ignore included.
fn histogram(labels: &Labels) -> Vec<(u8, usize)> {
    let mut counts = [0usize; 256];
    labels.ids.iter().for_each(|&id| counts[id as usize] += 1);
    (0..=255u8).zip(counts).filter(|&(_, n)| n > 0).collect()
}

#[test]
fn kitti2015_frame_disparity_and_train_ids() {
    let Some(shared) = shared_data("kitti2015_frame_disparity_and_train_ids") else {
        return;
    };
    let set = s3m_data::open(Format::Kitti2015, &shared.join("kitti2015/training")).unwrap();
    assert_eq!(set.len(), 1);
    assert_eq!(set.id(0), "000000_10");
    let s = set.sample(0).unwrap();
    assert_eq!(s.left.dimensions(), (1242, 375));
    assert_eq!(s.right.dimensions(), (1242, 375));

    // d = np.array(Image.open('disp_occ_0/000000_10.png')).astype(np.int64)
    // (d > 0).sum() == 88975; d[125, 873] == 8482; d[372, 1024] == 15929; d[300, 600] == 10406
    let disp = s.gt.disparity.as_ref().unwrap();
    assert_eq!(disp.valid_count(), 88975);
    assert_eq!(disp.get(873, 125), Some(8482.0 / 256.0)); // 33.1328125
    assert_eq!(disp.get(1024, 372), Some(62.222_656)); // 15929 / 256
    assert_eq!(disp.get(600, 300), Some(10406.0 / 256.0)); // 40.6484375
    assert_eq!(disp.get(0, 0), None); // d[0, 0] == 0: no LiDAR return at the top
    assert_eq!(disp.values[0], 0.0);

    // s = np.array(Image.open('semantic/000000_10.png')); label ids mapped with the trainId
    // column of architecture.md §8.2 typed into a Python dict (others -> 255);
    // np.unique(t, return_counts=True)
    let labels = s.gt.labels.as_ref().unwrap();
    #[rustfmt::skip]
    let expected = [
        (0, 116061), (1, 7789), (2, 98002), (3, 4610), (4, 17753), (5, 1636), (7, 1562), (8, 116762),
        (10, 14847), (11, 513), (13, 85390), (14, 47), (15, 55), (IGNORE, 723),
    ];
    assert_eq!(histogram(labels), expected);
    assert_eq!(labels.ids[300 * 1242 + 600], 0, "road under the car");

    // ground_truth() reads the same maps without the images.
    assert_eq!(set.ground_truth(0).unwrap(), s.gt);
}

#[test]
fn kitti2012_frame_disparity() {
    let Some(shared) = shared_data("kitti2012_frame_disparity") else {
        return;
    };
    // The root may be the parent of `training/`.
    let set = s3m_data::open(Format::Kitti2012, &shared.join("kitti2012")).unwrap();
    assert_eq!(set.id(0), "000000_10");
    let s = set.sample(0).unwrap();
    assert_eq!(s.left.dimensions(), (1226, 370));
    // d = np.array(Image.open('disp_occ/000000_10.png')).astype(np.int64)
    // (d > 0).sum() == 162583; d[253, 721] == 6995
    let disp = s.gt.disparity.unwrap();
    assert_eq!(disp.valid_count(), 162583);
    assert_eq!(disp.get(721, 253), Some(6995.0 / 256.0));
    assert_eq!(s.gt.labels, None, "KITTI 2012 has no semantics");
}

#[test]
fn flyingthings3d_dense_pfm_disparity() {
    let Some(shared) = shared_data("flyingthings3d_dense_pfm_disparity") else {
        return;
    };
    let set = s3m_data::open(Format::FlyingThings3d, &shared.join("flyingthings3d")).unwrap();
    assert_eq!(
        (set.len(), set.id(0), set.id(1)),
        (2, "TRAIN/A/0000/0006", "TRAIN/B/0749/0015")
    );
    // The PFM parsed by hand in Python: tokens 'Pf', 960, 540, -1.0, one newline, then
    // np.frombuffer(data, '<f4').reshape(540, 960)[::-1] (rows stored bottom to top);
    // img.min(), img.max(), img[y, x] printed with repr(float(...)).
    let expected = [
        (
            1.206_091_5,
            152.118_9,
            [
                ((0, 0), 1.649_290_4),
                ((959, 0), 1.321_709_4),
                ((0, 539), 14.187_054),
            ],
        ),
        (
            1.251_091,
            94.879,
            [
                ((0, 0), 21.868_933),
                ((959, 0), 1.425_134_5),
                ((480, 270), 66.254_654),
            ],
        ),
    ];
    for (i, (min, max, pixels)) in expected.into_iter().enumerate() {
        let s = set.sample(i).unwrap();
        assert_eq!(s.left.dimensions(), (960, 540));
        let d = s.gt.disparity.unwrap();
        assert_eq!((d.width, d.height), (960, 540));
        assert_eq!(
            d.valid_count(),
            960 * 540,
            "dense: every value is finite and positive"
        );
        let lo = d.values.iter().copied().fold(f32::INFINITY, f32::min);
        let hi = d.values.iter().copied().fold(0.0, f32::max);
        assert_eq!((lo, hi), (min, max), "sample {i}");
        for ((x, y), v) in pixels {
            assert_eq!(d.get(x, y), Some(v), "sample {i} at ({x}, {y})");
        }
    }
}

#[test]
fn vkitti2_labels_through_the_colour_table() {
    let Some(shared) = shared_data("vkitti2_labels_through_the_colour_table") else {
        return;
    };
    let set = s3m_data::open(Format::Vkitti2, &shared.join("vkitti2")).unwrap();
    assert_eq!((set.len(), set.id(0)), (1, "Scene01/15-deg-left/00000"));
    let s = set.sample(0).unwrap();
    assert_eq!(s.left.dimensions(), (1242, 375));
    assert_eq!(s.gt.disparity, None, "the sample has no depth");
    // a = np.array(Image.open('classgt_00000.png').convert('RGB')); each colour looked up in
    // the data README's table (ids in colors.txt order, Undefined -> 255); np.unique counts.
    // No pixel has an unknown colour or is Undefined.
    #[rustfmt::skip]
    let expected = [
        (0, 30194), (1, 90789), (2, 62323), (3, 1977), (4, 9143), (5, 80202), (7, 5), (9, 4700),
        (10, 129745), (11, 2), (12, 56273), (13, 397),
    ];
    let labels = s.gt.labels.unwrap();
    assert_eq!(histogram(&labels), expected);
    assert_eq!(labels.ids[0], 1, "a[0, 0] is (90, 200, 255): Sky");
    assert_eq!(
        labels.ids[300 * 1242 + 600],
        5,
        "a[300, 600] is (100, 60, 100): Road"
    );

    // One variation folder as the root names the sample the same way.
    let one = s3m_data::open(Format::Vkitti2, &shared.join("vkitti2/Scene01/15-deg-left")).unwrap();
    assert_eq!(one.id(0), "Scene01/15-deg-left/00000");
}

#[test]
fn kitti_semantics_folder_has_no_stereo_pairs() {
    let Some(shared) = shared_data("kitti_semantics_folder_has_no_stereo_pairs") else {
        return;
    };
    let root = shared.join("kitti_semantics");
    let Err(err) = s3m_data::open(Format::Kitti2015, &root) else {
        panic!("left images only must not open")
    };
    assert!(matches!(err, DataError::Empty { .. }), "{err:?}");
    let message = crate::fixtures::names(&err, &root.join("training/image_3"));
    assert!(message.contains("left images only"), "{message}");
}

#[test]
fn missing_samples_fail_under_ci_and_are_skipped_aloud_elsewhere() {
    let absent = std::path::PathBuf::from("/nonexistent/shared/data");
    assert_eq!(
        crate::fixtures::samples_at("t", absent.clone(), false),
        None
    );
    let ci = std::panic::catch_unwind(|| crate::fixtures::samples_at("t", absent, true));
    assert!(ci.is_err(), "CI=true without the samples must fail");
}
