//! `s3m synth` output through the trainer's readers of the real formats.

use s3m_core::classes::{IGNORE, cityscapes_train_id};
use s3m_data::{self as data, Format};
use s3m_synth::{Layout, Rig, Variation, render_frame, write_frame};

fn small_rig() -> Rig {
    // Half the vKITTI2 resolution keeps the test quick; intrinsics scaled to the same view.
    Rig {
        width: 621,
        height: 188,
        fx: 362.50435,
        fy: 362.50435,
        cx: 310.25,
        cy: 93.25,
        ..Rig::default()
    }
}

#[test]
fn kitti2015_round_trip_disparity_and_labels() {
    let rig = small_rig();
    let dir = tempfile::tempdir().unwrap();
    let frames: Vec<_> = (0..2)
        .map(|i| render_frame(&rig, 7, i, Variation::Clone))
        .collect();
    for (i, f) in frames.iter().enumerate() {
        write_frame(
            Layout::Kitti2015,
            dir.path(),
            1,
            i as u32,
            Variation::Clone,
            &rig,
            f,
        )
        .unwrap();
    }
    let set = data::open(Format::Kitti2015, &dir.path().join("training")).unwrap();
    assert_eq!(set.len(), 2);
    for (i, f) in frames.iter().enumerate() {
        let s = set.sample(i).unwrap();
        assert_eq!(s.id, format!("{i:06}_10"));
        assert_eq!(s.left, f.left, "PNG is lossless");
        assert_eq!(s.right, f.right);
        let disp = s.gt.disparity.expect("disp_occ_0 written");
        let mut valid = 0;
        for (k, (&want, (&got, &ok))) in f
            .disparity
            .iter()
            .zip(disp.values.iter().zip(&disp.valid))
            .enumerate()
        {
            assert_eq!(ok, want > 0.0, "pixel {k}: validity follows GT presence");
            if ok {
                valid += 1;
                assert!(
                    (got - want).abs() <= 0.5 / 256.0 + 1e-6,
                    "pixel {k}: {got} vs {want}"
                );
            }
        }
        assert!(
            valid > (rig.width * rig.height / 2) as usize,
            "most pixels are not sky"
        );
        let labels = s.gt.labels.expect("semantic written");
        let expected: Vec<u8> = f
            .cityscapes_label_ids(0)
            .iter()
            .map(|&id| cityscapes_train_id(id))
            .collect();
        assert_eq!(labels.ids, expected);
    }
}

#[test]
fn kitti2015_noc_is_subset_of_occ() {
    let rig = small_rig();
    let dir = tempfile::tempdir().unwrap();
    let f = render_frame(&rig, 3, 0, Variation::Overcast);
    write_frame(
        Layout::Kitti2015,
        dir.path(),
        1,
        0,
        Variation::Overcast,
        &rig,
        &f,
    )
    .unwrap();
    let occ =
        data::read_kitti_disparity(&dir.path().join("training/disp_occ_0/000000_10.png")).unwrap();
    let noc =
        data::read_kitti_disparity(&dir.path().join("training/disp_noc_0/000000_10.png")).unwrap();
    let (mut n_occ, mut n_noc) = (0, 0);
    for k in 0..occ.valid.len() {
        n_occ += occ.valid[k] as usize;
        n_noc += noc.valid[k] as usize;
        if noc.valid[k] {
            assert!(occ.valid[k], "pixel {k} in noc but not in occ");
            assert_eq!(noc.values[k], occ.values[k]);
        }
        assert_eq!(noc.valid[k], occ.valid[k] && !f.occluded[k]);
    }
    assert!(
        n_noc < n_occ,
        "a street scene has occluded pixels ({n_noc} noc, {n_occ} occ)"
    );
}

#[test]
fn vkitti2_round_trip_depth_and_labels() {
    let rig = small_rig();
    let dir = tempfile::tempdir().unwrap();
    let f = render_frame(&rig, 11, 4, Variation::Fog);
    write_frame(Layout::Vkitti2, dir.path(), 2, 4, Variation::Fog, &rig, &f).unwrap();
    let set = data::open(Format::Vkitti2, dir.path()).unwrap();
    assert_eq!(set.len(), 1);
    assert_eq!(set.id(0), "Scene02/fog/00004");
    let s = set.sample(0).unwrap();
    let disp = s.gt.disparity.expect("depth written");
    let fb_cm = (rig.fx * rig.baseline * 100.0) as f32;
    for (k, &z) in f.depth_left.iter().enumerate() {
        let cm = (z * 100.0).round();
        if z.is_finite() && cm < 65535.0 {
            assert!(disp.valid[k]);
            // the file holds whole centimetres; the reader divides f·B by them
            let want = fb_cm / cm;
            assert!(
                (disp.values[k] - want).abs() <= want * 1e-6,
                "pixel {k}: {} vs {want}",
                disp.values[k]
            );
        } else {
            assert!(!disp.valid[k], "pixel {k}: far cap must be invalid");
        }
    }
    let labels = s.gt.labels.expect("classgt written");
    assert_eq!(labels.ids, f.vkitti2_labels(0));
    assert!(
        !labels.ids.contains(&IGNORE),
        "the renderer labels every pixel"
    );
}

/// Warping the right image by the ground-truth disparity reproduces the left image on
/// non-occluded pixels.
///
/// Bound and why: both views shade the same world-space texture with view-independent
/// (Lambertian) light, and non-occluded pixels see the same surface at both right-image columns
/// around x − d, so the only difference is linear interpolation of a texture sampled at pixel
/// centres: zero for smooth texture, up to the full contrast at a hard texture edge (lane
/// markings, mortar lines, window frames) that falls between the two columns. So the mean
/// error must be small (≤ 1 of 255) and only edge pixels may differ by more than 24 levels
/// (≤ 0.5 % of the values). A wrong disparity sign, scale or a one-pixel offset breaks both.
#[test]
fn warping_right_by_gt_disparity_reproduces_left() {
    let rig = small_rig();
    let dir = tempfile::tempdir().unwrap();
    let f = render_frame(&rig, 0, 1, Variation::Clone);
    write_frame(
        Layout::Kitti2015,
        dir.path(),
        1,
        0,
        Variation::Clone,
        &rig,
        &f,
    )
    .unwrap();
    let root = dir.path().join("training");
    let set = data::open_kitti2015_noc(&root).unwrap();
    let s = set.sample(0).unwrap();
    let noc = s.gt.disparity.unwrap();
    let (w, h) = (noc.width, noc.height);
    let err = |shift: f32| {
        let (mut sum, mut big, mut n) = (0.0f64, 0usize, 0usize);
        for y in 0..h {
            for x in 0..w {
                let k = (y * w + x) as usize;
                if !noc.valid[k] {
                    continue;
                }
                let xr = x as f32 - noc.values[k] + shift;
                if xr < 0.0 || xr > (w - 1) as f32 {
                    continue;
                }
                let (x0, t) = (xr.floor() as u32, xr - xr.floor());
                let x1 = (x0 + 1).min(w - 1);
                for c in 0..3 {
                    let a = s.right.get_pixel(x0, y)[c] as f32;
                    let b = s.right.get_pixel(x1, y)[c] as f32;
                    let e = ((a * (1.0 - t) + b * t) - s.left.get_pixel(x, y)[c] as f32).abs();
                    sum += e as f64;
                    big += (e > 24.0) as usize;
                    n += 1;
                }
            }
        }
        (sum / n as f64, big as f64 / n as f64, n)
    };
    let (mean, frac_big, n) = err(0.0);
    let (mean_off, _, _) = err(1.0);
    eprintln!(
        "warp error on {n} values: mean {mean:.3}, {:.3} % > 24; shifted by 1 px: mean {mean_off:.3}",
        100.0 * frac_big
    );
    assert!(
        n > 3 * (w * h / 3) as usize,
        "most pixels are non-occluded ground truth"
    );
    assert!(mean <= 1.0, "mean warp error {mean:.3}");
    assert!(
        frac_big <= 0.005,
        "{:.2} % of values off by more than 24",
        100.0 * frac_big
    );
    assert!(
        mean_off > 2.0 * mean,
        "a one-pixel error must be visible: {mean_off:.3} vs {mean:.3}"
    );
}
