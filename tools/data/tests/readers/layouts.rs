//! Each layout on a small tree made here: what is found, in which order, and how ground truth
//! is decoded.

use crate::fixtures::{pfm, png_gray, png_u16, raw_file, rgb, rgb_pixels};
use s3m_core::classes::IGNORE;
use s3m_data::{
    self, DataError, DisparityMap, FlyingThings3d, Format, Kitti2015, Pass, StereoDataset,
};
use std::path::Path;

/// A vKITTI2 frame of 4×2 pixels: both RGB images and, where given, the depth map.
fn vkitti2_frame(variation: &Path, frame: &str, depth: Option<&[u16]>) {
    let frames = variation.join("frames");
    rgb(&frames.join(format!("rgb/Camera_0/rgb_{frame}.jpg")), 4, 2);
    rgb(&frames.join(format!("rgb/Camera_1/rgb_{frame}.jpg")), 4, 2);
    if let Some(depth) = depth {
        png_u16(
            &frames.join(format!("depth/Camera_0/depth_{frame}.png")),
            4,
            2,
            depth,
        );
    }
}

#[test]
fn vkitti2_depth_to_disparity_with_the_published_calibration() {
    let dir = tempfile::tempdir().unwrap();
    vkitti2_frame(
        &dir.path().join("Scene02/clone"),
        "00000",
        Some(&[1, 100, 1000, 5234, 65534, 65535, 0, 1000]),
    );
    let set = s3m_data::open(Format::Vkitti2, dir.path()).unwrap();
    assert_eq!(set.id(0), "Scene02/clone/00000");
    let s = set.sample(0).unwrap();
    assert_eq!(s.gt.labels, None, "no classSegmentation folder");
    let d = s.gt.disparity.unwrap();
    // numpy float32: k = (np.float32(725.0087) * np.float32(0.532725)) * np.float32(100)
    // = 38623.027 (38623.03 rounded), then str(k / np.float32(cm)) for each depth.
    let want = [
        Some(38623.027),
        Some(386.2303),
        Some(38.623028),
        Some(7.3792562),
        Some(0.5893586),
        None,
        None,
    ];
    let got: Vec<_> = (0..7).map(|k| d.get(k % 4, k / 4)).collect();
    assert_eq!(got, want, "65535 (far cap) and 0 are no ground truth");
}

#[test]
fn vkitti2_calibration_and_colours_come_from_the_text_files() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("Scene06");
    let fog = scene.join("fog");
    vkitti2_frame(
        &fog,
        "00003",
        Some(&[1000, 700, 35000, 65535, 1000, 1000, 1000, 1000]),
    );
    vkitti2_frame(&scene.join("clone"), "00000", None);
    raw_file(
        &fog.join("intrinsic.txt"),
        b"frame cameraID K[0,0] K[1,1] K[0,2] K[1,2]\n0 0 700.0 700.0 2.0 1.0\n0 1 700.0 700.0 2.0 1.0\n",
    );
    // World-to-camera: camera 1 sits 0.5 m to the right of camera 0, so its t1 is 0.5 smaller.
    raw_file(
        &fog.join("extrinsic.txt"),
        b"frame cameraID r1,1 r1,2 r1,3 t1 r2,1 r2,2 r2,3 t2 r3,1 r3,2 r3,3 t3 0 0 0 1\n\
          0 0 1 0 0 0.25 0 1 0 -1.5 0 0 1 3 0 0 0 1\n\
          0 1 1 0 0 -0.25 0 1 0 -1.5 0 0 1 3 0 0 0 1\n",
    );
    // Another order than the table and a colour of its own for Car: ids follow the names.
    raw_file(
        &fog.join("colors.txt"),
        b"Category r g b\nRoad 100 60 100\nSky 90 200 255\nUndefined 0 0 0\nCar 1 2 3\n",
    );
    let (road, sky, undefined, car) = ([100, 60, 100], [90, 200, 255], [0, 0, 0], [1, 2, 3]);
    // Folder capitalisation differs between copies of the dataset.
    let classes = fog.join("frames/classsegmentation/camera_0/classgt_00003.png");
    rgb_pixels(
        &classes,
        4,
        2,
        &[road, sky, undefined, car, road, road, road, road],
    );

    let set = s3m_data::open(Format::Vkitti2, &scene).unwrap();
    assert_eq!(
        (set.len(), set.id(0), set.id(1)),
        (2, "Scene06/clone/00000", "Scene06/fog/00003")
    );
    assert_eq!(
        set.ground_truth(0).unwrap(),
        Default::default(),
        "clone has no ground truth here"
    );
    let gt = set.ground_truth(1).unwrap();
    let d = gt.disparity.unwrap();
    // f·B·100 = 700 · 0.5 · 100 = 35000, exact in f32.
    assert_eq!(&d.values[..4], &[35.0, 50.0, 1.0, 0.0]);
    assert_eq!(&d.valid[..4], &[true, true, true, false]);
    assert_eq!(&gt.labels.unwrap().ids[..4], &[5, 1, IGNORE, 12]);
}

#[test]
fn kitti2015_options_and_ground_truth_folders_whole_or_absent() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("training");
    for name in ["000001_10", "000000_10", "000000_11"] {
        rgb(&t.join(format!("image_2/{name}.png")), 4, 3);
        rgb(&t.join(format!("image_3/{name}.png")), 4, 3);
    }
    png_u16(
        &t.join("disp_occ_0/000000_10.png"),
        4,
        3,
        &[0, 256, 512, 64, 0, 0, 0, 0, 0, 0, 0, 65535],
    );
    png_u16(
        &t.join("disp_noc_0/000000_10.png"),
        4,
        3,
        &[0, 256, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
    );
    png_gray(
        &t.join("semantic/000001_10.png"),
        4,
        3,
        &[7, 26, 14, 0, 7, 7, 7, 7, 7, 7, 7, 200],
    );
    // A ground-truth folder that lacks a frame's file is an error naming that file: scoring
    // the rest only would report the whole set.
    let err = Kitti2015::open(dir.path()).unwrap_err();
    assert!(
        matches!(&err, DataError::Missing { path, .. } if path.ends_with("semantic/000000_10.png")),
        "{err:?}"
    );
    png_gray(&t.join("semantic/000000_10.png"), 4, 3, &[255; 12]);
    let err = Kitti2015::open(dir.path()).unwrap_err();
    assert!(
        matches!(&err, DataError::Missing { path, .. } if path.ends_with("disp_occ_0/000001_10.png")),
        "{err:?}"
    );
    png_u16(&t.join("disp_occ_0/000001_10.png"), 4, 3, &[0; 12]);
    png_u16(&t.join("disp_noc_0/000001_10.png"), 4, 3, &[0; 12]);

    let occ = Kitti2015::open(dir.path()).unwrap();
    assert_eq!(
        (occ.len(), occ.id(0), occ.id(1)),
        (2, "000000_10", "000001_10"),
        "sorted, `_11` frames skipped"
    );
    let gt = occ.ground_truth(0).unwrap();
    let d = gt.disparity.unwrap();
    assert_eq!(&d.values[..4], &[0.0, 1.0, 2.0, 0.25]);
    assert_eq!(d.valid_count(), 4, "sparse stays sparse");
    assert_eq!(d.get(3, 2), Some(65535.0 / 256.0));
    assert_eq!(gt.labels.unwrap().ids, [IGNORE; 12]);
    let gt = occ.ground_truth(1).unwrap();
    assert_eq!(gt.disparity.unwrap().valid_count(), 0);
    // Cityscapes label ids → train ids: road 0, car 13, guard rail and unlabeled ignored, 200 unknown.
    assert_eq!(
        gt.labels.unwrap().ids,
        [0, 13, IGNORE, IGNORE, 0, 0, 0, 0, 0, 0, 0, IGNORE]
    );

    let noc = Kitti2015::open_with(&t, DisparityMap::Noc).unwrap();
    assert_eq!(
        noc.ground_truth(0)
            .unwrap()
            .disparity
            .unwrap()
            .valid_count(),
        1
    );
    let noc = s3m_data::open_kitti2015_noc(&t).unwrap();
    assert_eq!(
        noc.sample(0).unwrap().gt.disparity.unwrap().valid_count(),
        1
    );
    // Without the folders there is no ground truth, for every frame alike.
    std::fs::remove_dir_all(t.join("disp_occ_0")).unwrap();
    std::fs::remove_dir_all(t.join("semantic")).unwrap();
    let bare = Kitti2015::open(dir.path()).unwrap();
    assert_eq!(bare.ground_truth(1).unwrap(), Default::default());
}

#[test]
fn kitti2012_pairs_without_semantics() {
    let dir = tempfile::tempdir().unwrap();
    rgb(&dir.path().join("colored_0/000003_10.png"), 4, 3);
    rgb(&dir.path().join("colored_1/000003_10.png"), 4, 3);
    png_gray(&dir.path().join("semantic/000003_10.png"), 4, 3, &[7; 12]);
    let set = s3m_data::open(Format::Kitti2012, dir.path()).unwrap();
    assert_eq!(set.id(0), "000003_10");
    assert_eq!(
        set.ground_truth(0).unwrap(),
        Default::default(),
        "no disp_occ; semantic/ is not KITTI 2012's"
    );
}

#[test]
fn flyingthings3d_final_pass_and_missing_disparity() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("frames_finalpass/TEST/C/0101");
    for frame in ["0007", "0006"] {
        rgb(&seq.join(format!("left/{frame}.png")), 3, 2);
        rgb(&seq.join(format!("right/{frame}.png")), 3, 2);
    }
    pfm(
        &dir.path().join("disparity/TEST/C/0101/left/0006.pfm"),
        3,
        2,
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
    );
    let err = FlyingThings3d::open(dir.path()).unwrap_err();
    assert!(
        matches!(&err, DataError::Missing { path, .. } if path.ends_with("TEST/C/0101/left/0007.pfm")),
        "{err:?}"
    );
    std::fs::remove_dir_all(seq.join("left")).unwrap();
    std::fs::remove_dir_all(seq.join("right")).unwrap();
    rgb(&seq.join("left/0006.png"), 3, 2);
    rgb(&seq.join("right/0006.png"), 3, 2);
    let other = dir.path().join("frames_finalpass/TEST/C/0102");
    rgb(&other.join("left/0001.png"), 3, 2);
    rgb(&other.join("right/0001.png"), 3, 2);
    let set = s3m_data::open(Format::FlyingThings3d, dir.path()).unwrap();
    assert_eq!(
        (set.len(), set.id(0), set.id(1)),
        (2, "TEST/C/0101/0006", "TEST/C/0102/0001")
    );
    assert_eq!(
        set.sample(0).unwrap().gt.disparity.unwrap().values,
        [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    );
    assert_eq!(
        set.sample(1).unwrap().gt.disparity,
        None,
        "a sequence without a disparity folder has none"
    );
    assert!(
        FlyingThings3d::open_with(dir.path(), Pass::Clean).is_err(),
        "no clean pass here"
    );
}

#[test]
fn middlebury_scenes_at_depth_two_with_inf_as_unknown() {
    let dir = tempfile::tempdir().unwrap();
    for scene in [
        "trainingQ/Jadeplant",
        "trainingQ/Adirondack",
        "testQ/Australia",
    ] {
        rgb(&dir.path().join(scene).join("im0.png"), 2, 2);
        rgb(&dir.path().join(scene).join("im1.png"), 2, 2);
    }
    pfm(
        &dir.path().join("trainingQ/Adirondack/disp0GT.pfm"),
        2,
        2,
        &[f32::INFINITY, 12.5, 13.0, 14.0],
    );
    let set = s3m_data::open(Format::Middlebury, dir.path()).unwrap();
    let ids: Vec<_> = (0..set.len()).map(|i| set.id(i)).collect();
    assert_eq!(
        ids,
        [
            "testQ/Australia",
            "trainingQ/Adirondack",
            "trainingQ/Jadeplant"
        ]
    );
    let d = set.sample(1).unwrap().gt.disparity.unwrap();
    assert_eq!(
        (d.get(0, 0), d.get(1, 0), d.get(1, 1)),
        (None, Some(12.5), Some(14.0))
    );
    assert_eq!(
        set.ground_truth(0).unwrap().disparity,
        None,
        "test scenes have no GT"
    );
    // The root may also be a scene folder itself.
    let one = s3m_data::open(Format::Middlebury, &dir.path().join("trainingQ/Adirondack")).unwrap();
    assert_eq!((one.len(), one.id(0)), (1, "Adirondack"));
}

#[test]
fn list_file_with_comments_commas_and_relative_paths() {
    let dir = tempfile::tempdir().unwrap();
    let data_dir = dir.path().join("data");
    for name in ["a_l.png", "a_r.png", "b_l.png", "b_r.png"] {
        rgb(&data_dir.join(name), 2, 1);
    }
    pfm(&data_dir.join("a.pfm"), 2, 1, &[3.5, f32::NAN]);
    png_u16(&data_dir.join("b_disp.png"), 2, 1, &[0, 1280]);
    png_gray(&data_dir.join("b_lab.png"), 2, 1, &[4, 255]);
    let list = dir.path().join("lists/val.txt");
    raw_file(
        &list,
        b"# left, right, disparity, labels\n\
          ../data/a_l.png, ../data/a_r.png, ../data/a.pfm\n\
          \n\
          ../data/b_l.png ../data/b_r.png ../data/b_disp.png ../data/b_lab.png\n\
          ../data/b_l.png\t../data/b_r.png - ../data/b_lab.png\n",
    );
    let set = s3m_data::open(Format::List, &list).unwrap();
    assert_eq!(
        (set.len(), set.id(0), set.root()),
        (3, "../data/a_l.png", list.as_path())
    );
    let a = set.sample(0).unwrap().gt;
    assert_eq!(
        (a.disparity.unwrap().valid, a.labels),
        (vec![true, false], None)
    );
    let b = set.ground_truth(1).unwrap();
    assert_eq!(b.disparity.unwrap().values, [0.0, 5.0]);
    assert_eq!(
        b.labels.as_ref().unwrap().ids,
        [4, 255],
        "label ids are used as they are"
    );
    let c = set.ground_truth(2).unwrap();
    assert_eq!((c.disparity, c.labels), (None, b.labels));
}

#[test]
fn eight_bit_gray_and_rgba_images_are_read_as_rgb() {
    let dir = tempfile::tempdir().unwrap();
    let gray = dir.path().join("gray.png");
    png_gray(&gray, 2, 1, &[10, 200]);
    assert_eq!(
        s3m_data::read_rgb(&gray).unwrap().into_raw(),
        [10, 10, 10, 200, 200, 200]
    );
    let rgba = dir.path().join("rgba.png");
    image::RgbaImage::from_raw(1, 1, vec![1, 2, 3, 0])
        .unwrap()
        .save(&rgba)
        .unwrap();
    assert_eq!(
        s3m_data::read_rgb(&rgba).unwrap().into_raw(),
        [1, 2, 3],
        "alpha is dropped"
    );
}
