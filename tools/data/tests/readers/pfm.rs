//! PFM variants: byte order, channel count, row order, header spacing; and broken files.

use crate::fixtures::{names, pfm_bytes, raw_file};
use s3m_data::{DataError, read_pfm, read_pfm_disparity};

#[test]
fn byte_order_follows_the_sign_of_the_scale_and_rows_are_flipped() {
    let dir = tempfile::tempdir().unwrap();
    // Stored bottom row first: (1, 2, 3) is the bottom row.
    let stored = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    for (header, little) in [
        ("Pf\n3 2\n-1.0\n", true),
        ("Pf\n3 2\n1.0\n", false),
        ("Pf 3\n2 -0.5\n", true),
    ] {
        let path = dir.path().join("d.pfm");
        raw_file(&path, &pfm_bytes(header, &stored, little));
        assert_eq!(
            read_pfm(&path).unwrap(),
            (3, 2, vec![4.0, 5.0, 6.0, 1.0, 2.0, 3.0]),
            "header {header:?}"
        );
    }
}

#[test]
fn colour_pfm_gives_channel_zero() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.pfm");
    // 2x1 RGB: pixels (10, 11, 12) and (20, 21, 22).
    raw_file(
        &path,
        &pfm_bytes("PF\n2 1\n-1\n", &[10.0, 11.0, 12.0, 20.0, 21.0, 22.0], true),
    );
    assert_eq!(read_pfm(&path).unwrap(), (2, 1, vec![10.0, 20.0]));
}

#[test]
fn non_finite_and_non_positive_values_are_not_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("g.pfm");
    let values = [f32::INFINITY, 250.5, f32::NAN, 0.0, -3.0, 0.25];
    raw_file(&path, &pfm_bytes("Pf\n6 1\n-1\n", &values, true));
    let d = read_pfm_disparity(&path).unwrap();
    assert_eq!(d.valid, [false, true, false, false, false, true]);
    assert_eq!(
        d.values,
        [0.0, 250.5, 0.0, 0.0, 0.0, 0.25],
        "≥ 192 stays: the loss applies the cut"
    );
}

#[test]
fn bad_headers_are_format_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.pfm");
    for (header, complaint) in [
        ("P7\n1 1\n-1\n", "magic \"P7\""),
        ("Pf\nwide 1\n-1\n", "width \"wide\""),
        ("Pf\n1 0\n-1\n", "height \"0\""),
        ("Pf\n1 1\n0\n", "scale \"0\""),
        ("Pf\n1 1\n", "scale"),
        ("", "magic"),
    ] {
        raw_file(&path, &pfm_bytes(header, &[1.0], true));
        let err = read_pfm(&path).unwrap_err();
        assert!(
            matches!(err, DataError::Format { .. }),
            "{header:?}: {err:?}"
        );
        let message = names(&err, &path);
        assert!(
            message.contains("bad PFM header") && message.contains(complaint),
            "{header:?}: {message}"
        );
    }
}

#[test]
fn truncated_or_overlong_data_says_how_many_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("short.pfm");
    let mut bytes = pfm_bytes("Pf\n4 2\n-1\n", &[1.0; 8], true);
    bytes.truncate(bytes.len() - 3);
    raw_file(&path, &bytes);
    let err = read_pfm(&path).unwrap_err();
    assert!(matches!(err, DataError::Format { .. }), "{err:?}");
    let message = names(&err, &path);
    assert!(message.contains("needs 32 bytes, found 29"), "{message}");

    raw_file(&path, &pfm_bytes("Pf\n4 2\n-1\n", &[1.0; 9], true));
    assert!(names(&read_pfm(&path).unwrap_err(), &path).contains("needs 32 bytes, found 36"));
    // A header claiming more than memory can hold is refused, not allocated.
    raw_file(
        &path,
        &pfm_bytes("PF\n4294967295 4294967295\n-1\n", &[1.0], true),
    );
    assert!(matches!(
        read_pfm(&path).unwrap_err(),
        DataError::Format { .. }
    ));
}
