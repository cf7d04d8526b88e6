//! The things scenes: disparity range, exact and consistent ground truth, shadows, and the
//! FlyingThings3D layout read back by the real dataset's reader.

use super::{run_synth, synth_cli, warp_error};
use crate::frame::render_things;
use crate::kind::Kind;
use crate::light::Light;
use crate::primitives::Shape;
use crate::random::Rng;
use crate::rig::Rig;
use crate::scene::{Prim, Scene};
use crate::shadow::Casters;
use crate::texture::{Material, Pattern};
use crate::things::ThingsConfig;
use crate::vec3::v3;
use s3m_data::{FlyingThings3d, StereoDataset};

#[test]
fn disparities_cover_the_range_up_to_the_maximum_and_every_pixel_has_ground_truth() {
    let rig = Rig::default().resized(621, 188);
    let cfg = ThingsConfig::default();
    let (mut max, mut min, mut over_192) = (0f32, f32::INFINITY, 0usize);
    for index in 0..6 {
        let f = render_things(&rig, &cfg, 0, index);
        assert!(
            f.depth_left.iter().all(|z| z.is_finite()),
            "the backdrop fills frame {index}"
        );
        for &d in &f.disparity {
            (max, min) = (max.max(d), min.min(d));
            over_192 += usize::from(d > 192.0);
        }
        assert!(
            f.vkitti2_labels(0)
                .iter()
                .all(|&c| c == Kind::Unlabeled.vkitti2_id())
        );
        assert!(f.cityscapes_label_ids(1).iter().all(|&c| c == 0));
    }
    eprintln!("things disparities {min:.2}..{max:.2} px, {over_192} pixels over 192 px");
    assert!(
        max <= cfg.max_disparity as f32 + 1e-3,
        "nothing nearer than the maximum: {max}"
    );
    assert!(
        max > 192.0 && over_192 > 100,
        "beyond the loss's 192 px: {max}, {over_192}"
    );
    assert!(min > 0.0 && min < 6.0, "the backdrop is far: {min}");
}

#[test]
fn right_image_warped_by_ground_truth_matches_left() {
    let rig = Rig::default().resized(621, 188);
    for index in [1, 2] {
        let f = render_things(&rig, &ThingsConfig::default(), 3, index);
        let (exact, off) = (warp_error(&f, 0.0), warp_error(&f, 1.0));
        eprintln!("things frame {index}: warp error {exact:.3}, one pixel off {off:.3}");
        assert!(
            exact < 4.0 && off > 1.5 * exact,
            "frame {index}: {exact:.2} vs {off:.2}"
        );
    }
}

#[test]
fn scenes_are_deterministic_and_not_the_streets_of_their_seed() {
    let rig = Rig::default().resized(160, 64);
    let cfg = ThingsConfig::default();
    assert_eq!(
        render_things(&rig, &cfg, 5, 2),
        render_things(&rig, &cfg, 5, 2)
    );
    assert_ne!(
        render_things(&rig, &cfg, 5, 2).left,
        render_things(&rig, &cfg, 5, 3).left
    );
    let street = crate::render_frame(&rig, 5, 2, crate::Variation::Clone);
    assert_ne!(street.disparity, render_things(&rig, &cfg, 5, 2).disparity);
}

#[test]
fn a_solid_between_a_point_and_the_sun_shadows_it() {
    let light = Light::random(&mut Rng::new(1, 1));
    let sun = light.sun();
    let m = Material::new(Kind::Unlabeled, [0.5; 3], Pattern::Flat, 1);
    let p = v3(0.0, 0.0, 10.0);
    let n = v3(0.0, 0.0, -1.0);
    let blocker = |at| {
        Prim::new(
            Shape::Ellipsoid {
                center: at,
                radii: v3(0.1, 0.1, 0.1),
            },
            m,
        )
    };
    for (prims, shadowed) in [
        (vec![blocker(p + sun * 2.0)], true),
        (vec![blocker(p - sun * 2.0)], false),
        (vec![blocker(p + sun * 2.0 + v3(0.5, 0.0, 0.0))], false),
        (vec![], false),
    ] {
        assert_eq!(Casters::new(&prims, sun).shadowed(p, n), shadowed);
    }
}

#[test]
fn binned_shadow_rays_find_exactly_the_solids_every_solid_would() {
    let rig = Rig::default().resized(160, 64);
    let (mut shadowed, mut lit) = (0, 0);
    for (index, scene) in [
        Scene::things(&rig, &ThingsConfig::default(), 2, 0),
        Scene::generate(&rig, 2, 1),
    ]
    .into_iter()
    .enumerate()
    {
        let mut rng = Rng::new(9, index as u32);
        let sun = Light::random(&mut rng).sun();
        let casters = Casters::new(&scene.prims, sun);
        for _ in 0..4000 {
            let p = v3(
                rng.range(-20.0, 20.0),
                rng.range(-8.0, 2.0),
                rng.range(1.0, 80.0),
            );
            let n = v3(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            );
            let n = n.normalized();
            let o = p + n * 1e-4;
            let every = scene
                .prims
                .iter()
                .any(|q| q.shape.hit_beyond(o, sun, 0.0).is_some());
            assert_eq!(casters.shadowed(p, n), every, "scene {index} at {p:?}");
            (shadowed, lit) = if every {
                (shadowed + 1, lit)
            } else {
                (shadowed, lit + 1)
            };
        }
    }
    assert!(
        shadowed > 200 && lit > 200,
        "{shadowed} shadowed, {lit} lit"
    );
}

#[test]
fn the_flyingthings3d_layout_reads_back_through_its_reader() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("things");
    synth_cli(
        &root,
        &[
            "--kind",
            "things",
            "--layout",
            "flyingthings3d",
            "--frames",
            "12",
        ],
    );
    let set = FlyingThings3d::open(&root).unwrap();
    assert_eq!(set.len(), 12);
    assert_eq!(set.id(0), "TRAIN/A/0000/0006");
    assert_eq!(set.id(11), "TRAIN/A/0001/0007");
    let rig = Rig::default().resized(96, 48);
    let f = render_things(&rig, &ThingsConfig::default(), 4, 11);
    let sample = set.sample(11).unwrap();
    assert_eq!(sample.left, f.left);
    assert_eq!(sample.right, f.right);
    let gt = sample.gt.disparity.unwrap();
    assert_eq!(gt.values, f.disparity, "dense, exact float disparity");
    assert!(gt.valid.iter().all(|&v| v));
    assert!(sample.gt.labels.is_none());
}

#[test]
fn impossible_requests_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path();
    let err = |extra: &[&str]| run_synth(out, extra).unwrap_err().to_string();
    assert!(err(&["--layout", "flyingthings3d"]).contains("takes --kind things"));
    let e = err(&["--kind", "things", "--max-disparity", "300"]);
    assert!(
        e.contains("--max-disparity 300") && e.contains("255"),
        "{e}"
    );
    assert!(err(&["--kind", "things", "--variation", "fog"]).contains("only clone"));
    // The same maximum is fine where the layout stores floats.
    run_synth(
        out,
        &[
            "--kind",
            "things",
            "--max-disparity",
            "300",
            "--layout",
            "flyingthings3d",
        ],
    )
    .unwrap();
}
