//! Broken files give the specific error, naming the file; nothing panics.

use crate::fixtures::{names, png_gray, png_u16, raw_file, rgb, rgb_pixels};
use s3m_data::{DataError, Format, read_kitti_disparity, read_png_u16, read_rgb};
use std::path::Path;

#[test]
fn missing_file_is_an_io_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nothing.png");
    let err = read_rgb(&path).unwrap_err();
    assert!(
        matches!(&err, DataError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound),
        "{err:?}"
    );
    names(&err, &path);
}

#[test]
fn truncated_png_is_a_decode_error() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.png");
    rgb(&good, 64, 48);
    let bytes = std::fs::read(&good).unwrap();
    let path = dir.path().join("cut.png");
    raw_file(&path, &bytes[..bytes.len() / 2]);
    for err in [
        read_rgb(&path).unwrap_err(),
        read_kitti_disparity(&path).unwrap_err(),
    ] {
        assert!(matches!(err, DataError::Decode { .. }), "{err:?}");
        names(&err, &path);
    }
    let garbage = dir.path().join("garbage.png");
    raw_file(&garbage, b"\x89PNG\r\n\x1a\nnot really");
    assert!(matches!(
        read_rgb(&garbage).unwrap_err(),
        DataError::Decode { .. }
    ));
}

#[test]
fn eight_bit_png_where_sixteen_bit_is_expected() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("disp.png");
    rgb(&path, 4, 3);
    let err = read_kitti_disparity(&path).unwrap_err();
    assert!(matches!(err, DataError::BitDepth { .. }), "{err:?}");
    assert!(
        names(&err, &path).ends_with("expected 16-bit grayscale PNG, found 8-bit RGB"),
        "{err}"
    );
    png_gray(&path, 4, 3, &[0; 12]);
    assert!(
        read_png_u16(&path)
            .unwrap_err()
            .to_string()
            .ends_with("found 8-bit gray")
    );
    // And the other way round: a disparity map passed as an image.
    png_u16(&path, 4, 3, &[0; 12]);
    let err = read_rgb(&path).unwrap_err();
    assert!(names(&err, &path).ends_with("found 16-bit gray"), "{err}");
}

/// A one-frame KITTI 2015 tree of w×h images with optional right size and disparity size.
fn kitti(root: &Path, right: (u32, u32), disparity: (u32, u32)) {
    rgb(&root.join("image_2/000000_10.png"), 4, 3);
    rgb(&root.join("image_3/000000_10.png"), right.0, right.1);
    let n = (disparity.0 * disparity.1) as usize;
    png_u16(
        &root.join("disp_occ_0/000000_10.png"),
        disparity.0,
        disparity.1,
        &vec![256; n],
    );
}

#[test]
fn left_right_size_mismatch_names_the_right_image() {
    let dir = tempfile::tempdir().unwrap();
    kitti(dir.path(), (4, 2), (4, 3));
    let set = s3m_data::open(Format::Kitti2015, dir.path()).unwrap();
    let err = set.sample(0).unwrap_err();
    let DataError::SizeMismatch {
        path,
        expected,
        found,
    } = &err
    else {
        panic!("{err:?}")
    };
    assert_eq!(
        (path.as_path(), *expected, *found),
        (
            dir.path().join("image_3/000000_10.png").as_path(),
            (4, 3),
            (4, 2)
        )
    );
    assert!(
        names(&err, path).contains("size 4x2 does not match the rest of the sample (4x3)"),
        "{err}"
    );
}

#[test]
fn disparity_size_mismatch_names_the_disparity_map() {
    let dir = tempfile::tempdir().unwrap();
    kitti(dir.path(), (4, 3), (5, 3));
    let set = s3m_data::open(Format::Kitti2015, dir.path()).unwrap();
    let err = set.sample(0).unwrap_err();
    let DataError::SizeMismatch {
        path,
        expected: (4, 3),
        found: (5, 3),
    } = &err
    else {
        panic!("{err:?}")
    };
    names(&err, &dir.path().join("disp_occ_0/000000_10.png"));
    assert!(path.ends_with("disp_occ_0/000000_10.png"));
    // Without reading the images, the left image's header still sets the size: the disparity
    // map is blamed, not the labels that are right.
    png_gray(&dir.path().join("semantic/000000_10.png"), 4, 3, &[7; 12]);
    let set = s3m_data::open(Format::Kitti2015, dir.path()).unwrap(); // files are found when opening
    let err = set.ground_truth(0).unwrap_err();
    assert!(
        matches!(
            err,
            DataError::SizeMismatch {
                expected: (4, 3),
                found: (5, 3),
                ..
            }
        ),
        "{err:?}"
    );
    names(&err, &dir.path().join("disp_occ_0/000000_10.png"));
}

#[test]
fn missing_right_image_fails_when_opening() {
    let dir = tempfile::tempdir().unwrap();
    kitti(dir.path(), (4, 3), (4, 3));
    rgb(&dir.path().join("image_2/000001_10.png"), 4, 3);
    let err = s3m_data::open(Format::Kitti2015, dir.path()).err().unwrap();
    assert!(
        matches!(
            err,
            DataError::Missing {
                what: "right image",
                ..
            }
        ),
        "{err:?}"
    );
    names(&err, &dir.path().join("image_3/000001_10.png"));
}

#[test]
fn empty_folder_says_what_was_looked_for() {
    let dir = tempfile::tempdir().unwrap();
    for format in Format::ALL.into_iter().filter(|&f| f != Format::List) {
        let err = s3m_data::open(format, dir.path()).err().unwrap();
        assert!(matches!(err, DataError::Empty { .. }), "{format}: {err:?}");
        names(&err, dir.path());
    }
    let err = s3m_data::open(Format::Kitti2015, dir.path())
        .err()
        .unwrap()
        .to_string();
    let r = dir.path().display();
    assert_eq!(
        err,
        format!(
            "no KITTI 2015 pairs under {r}: expected {r}/image_2/*_10.png or {r}/training/image_2/*_10.png"
        )
    );
}

#[test]
fn unknown_vkitti2_colour_names_pixel_and_colour() {
    let dir = tempfile::tempdir().unwrap();
    let v = dir.path().join("Scene01/clone/frames");
    rgb(&v.join("rgb/Camera_0/rgb_00000.jpg"), 3, 2);
    rgb(&v.join("rgb/Camera_1/rgb_00000.jpg"), 3, 2);
    let (sky, road) = ([90, 200, 255], [100, 60, 100]);
    let path = v.join("classSegmentation/Camera_0/classgt_00000.png");
    rgb_pixels(&path, 3, 2, &[sky, sky, sky, road, road, [1, 2, 3]]);
    let set = s3m_data::open(Format::Vkitti2, dir.path()).unwrap();
    let err = set.sample(0).unwrap_err();
    assert!(matches!(err, DataError::Format { .. }), "{err:?}");
    let message = names(&err, &path);
    assert!(
        message.contains("unknown class colour (1, 2, 3) at pixel (2, 1)"),
        "{message}"
    );
}

#[test]
fn malformed_list_lines_name_the_list_and_the_line() {
    let dir = tempfile::tempdir().unwrap();
    rgb(&dir.path().join("l.png"), 4, 3);
    rgb(&dir.path().join("r.png"), 4, 3);
    raw_file(&dir.path().join("d.exr"), b"");
    let list = dir.path().join("set.txt");
    for (text, line, complaint) in [
        (
            "# pairs\nl.png r.png\n\nl.png\n",
            4,
            "expected `left right [disparity] [labels]`, found \"l.png\"",
        ),
        ("l.png r.png a b c\n", 1, "expected `left right"),
        (
            "l.png, r.png, nope.pfm\n",
            1,
            "nope.pfm: disparity not found",
        ),
        ("l.png r.png d.exr\n", 1, "expected a .pfm or .png file"),
        (
            "l.png missing.png\n",
            1,
            "missing.png: right image not found",
        ),
    ] {
        raw_file(&list, text.as_bytes());
        let err = s3m_data::open(Format::List, &list).err().unwrap();
        assert!(matches!(err, DataError::Format { .. }), "{text:?}: {err:?}");
        let message = names(&err, &list);
        assert!(
            message.contains(&format!("line {line}: ")) && message.contains(complaint),
            "{text:?}: {message}"
        );
    }
    raw_file(&list, b"# nothing\n\n");
    assert!(matches!(
        s3m_data::open(Format::List, &list).err().unwrap(),
        DataError::Empty { .. }
    ));
}

#[test]
fn bad_vkitti2_text_files_name_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let v = dir.path().join("Scene01/clone");
    rgb(&v.join("frames/rgb/Camera_0/rgb_00000.jpg"), 2, 1);
    rgb(&v.join("frames/rgb/Camera_1/rgb_00000.jpg"), 2, 1);
    png_u16(
        &v.join("frames/depth/Camera_0/depth_00000.png"),
        2,
        1,
        &[100, 100],
    );
    rgb_pixels(
        &v.join("frames/classSegmentation/Camera_0/classgt_00000.png"),
        2,
        1,
        &[[0, 0, 0]; 2],
    );
    for (file, text, complaint) in [
        (
            "colors.txt",
            "Category r g b\nSky 90 200 255\nLava 255 0 0\n",
            "line 3: unknown class \"Lava\"",
        ),
        (
            "colors.txt",
            "Category r g b\nSky 90 200 300\n",
            "line 2: blue (field 4) is \"300\"",
        ),
        (
            "intrinsic.txt",
            "frame cameraID K[0,0] K[1,1] K[0,2] K[1,2]\n0 1 725 725 620 187\n",
            "no row for camera 0",
        ),
        (
            "extrinsic.txt",
            "frame cameraID r1,1 r1,2 r1,3 t1\n0 0 1 0 0 0.5\n0 1 1 0 0 0.5\n",
            "line 3: baseline",
        ),
    ] {
        let path = v.join(file);
        raw_file(&path, text.as_bytes());
        let err = s3m_data::open(Format::Vkitti2, dir.path()).err().unwrap();
        assert!(matches!(err, DataError::Format { .. }), "{text:?}: {err:?}");
        assert!(names(&err, &path).contains(complaint), "{err}");
        std::fs::remove_file(&path).unwrap();
    }
}
