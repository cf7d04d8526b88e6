//! End-to-end checks of the renderer: class coverage, determinism, exact geometry, occlusion,
//! stereo consistency of the images and the written files.

use super::frame::{Frame, render_frame};
use super::kind::Kind;
use super::light::Variation;
use super::primitives::Shape;
use super::render;
use super::rig::Rig;
use super::scene::{NEAREST, Prim, Scene};
use super::texture::{Material, Pattern};
use super::vec3::v3;
use super::write::{Layout, write_frame, write_vkitti2_text};
use image::{ColorType, DynamicImage};
use s3m_core::classes::{VKITTI2, VKITTI2_UNDEFINED};
use std::path::Path;

mod things;

/// Half vKITTI2's resolution with the same field of view: quick, and a rig other than the default.
fn small() -> Rig {
    Rig::default().resized(621, 188)
}

#[test]
fn every_vkitti2_class_covers_a_thousandth_of_the_first_20_frames() {
    let rig = Rig::default();
    let mut counts = [0usize; VKITTI2.len()];
    for index in 0..20 {
        let scene = Scene::generate(&rig, 0, index);
        for kind in render::kinds(&scene, &rig, &render::trace(&scene, &rig, 0)) {
            counts[kind.vkitti2_id() as usize] += 1;
        }
    }
    let total = 20 * (rig.width * rig.height) as usize;
    let shares: Vec<String> = counts
        .iter()
        .zip(&VKITTI2)
        .map(|(&n, c)| format!("{} {:.2} %", c.name, 100.0 * n as f64 / total as f64))
        .collect();
    eprintln!(
        "class shares over 20 frames of seed 0: {}",
        shares.join(", ")
    );
    assert_eq!(counts.iter().sum::<usize>(), total);
    assert_eq!(
        counts[VKITTI2_UNDEFINED as usize], 0,
        "every pixel has a class"
    );
    for (id, &n) in counts
        .iter()
        .enumerate()
        .filter(|&(id, _)| id != VKITTI2_UNDEFINED as usize)
    {
        assert!(
            n * 1000 >= total,
            "{} covers only {n} of {total} pixels",
            VKITTI2[id].name
        );
    }
}

#[test]
fn nothing_is_nearer_than_the_nearest_placement() {
    let rig = Rig::default();
    for index in 0..20 {
        let scene = Scene::generate(&rig, 0, index);
        for cam in 0..2 {
            let near = render::trace(&scene, &rig, cam)
                .depth
                .into_iter()
                .fold(f64::INFINITY, f64::min);
            assert!(
                near >= NEAREST,
                "frame {index} camera {cam}: a surface at {near} m"
            );
        }
    }
}

#[test]
fn frames_are_deterministic_and_vary_with_seed_and_index() {
    let rig = small();
    let a = render_frame(&rig, 5, 2, Variation::Sunset);
    assert_eq!(a, render_frame(&rig, 5, 2, Variation::Sunset));
    assert_ne!(a.left, render_frame(&rig, 6, 2, Variation::Sunset).left);
    assert_ne!(
        a.depth_left,
        render_frame(&rig, 5, 3, Variation::Sunset).depth_left
    );
    // A variation changes the light, never the geometry.
    let fog = render_frame(&rig, 5, 2, Variation::Fog);
    assert_ne!(a.left, fog.left);
    assert_eq!(
        (&a.depth_left, &a.occluded, a.vkitti2_labels(1)),
        (&fog.depth_left, &fog.occluded, fog.vkitti2_labels(1))
    );
}

#[test]
fn road_depth_and_disparity_are_exact() {
    let rig = Rig::default();
    let shapes: Vec<_> = (0..8)
        .map(|i| Scene::generate(&rig, 0, i).ground.expect("a street").shape)
        .collect();
    assert!(shapes.iter().any(|s| s.grade != 0.0) && shapes.iter().any(|s| s.bend != 0.0));
    assert!(shapes.iter().any(|s| s.grade == 0.0 && s.bend == 0.0));
    assert!(
        shapes
            .iter()
            .all(|s| (s.height / rig.camera_height - 1.0).abs() <= 0.1)
    );
    // Frame 0 lies on a grade: its road follows the tilted plane.
    let shape = shapes[0];
    assert_ne!(shape.grade, 0.0);
    let f = render_frame(&rig, 0, 0, Variation::Clone);
    let w = rig.width as usize;
    let mut road = 0;
    for cam in 0..2 {
        let depth = if cam == 0 {
            &f.depth_left
        } else {
            &f.depth_right
        };
        for (k, kind) in f.cityscapes_label_ids(cam).into_iter().enumerate() {
            if kind == Kind::Road.cityscapes_id() {
                let v = (k / w) as f64;
                let want = shape.depth((v - rig.cy) / rig.fy).unwrap();
                assert!(
                    (depth[k] as f64 - want).abs() < 1e-3,
                    "cam {cam} pixel {k}: {} vs {want}",
                    depth[k]
                );
                road += 1;
            }
        }
    }
    assert!(
        road > 50_000,
        "the road fills the lower image ({road} pixels)"
    );
    let fb = (rig.fx * rig.baseline) as f32;
    for (&z, &d) in f.depth_left.iter().zip(&f.disparity) {
        if z.is_finite() {
            assert!(
                z >= 3.0 && (d - fb / z).abs() <= 1e-5 * d,
                "{d} vs {fb}/{z}"
            );
        } else {
            assert_eq!(d, 0.0, "sky has no disparity");
        }
    }
    let sky = f
        .vkitti2_labels(0)
        .iter()
        .zip(&f.depth_left)
        .all(|(&c, z)| (c == Kind::Sky.vkitti2_id()) == z.is_infinite());
    assert!(sky, "exactly the sky is infinitely far");
}

#[test]
fn background_left_of_a_box_is_occluded_by_its_disparity_jump() {
    let rig = Rig::default();
    let mut scene = Scene::generate(&rig, 0, 0);
    let m = Material::new(Kind::Building, [0.5; 3], Pattern::Flat, 1);
    let cuboid = |min, max| Prim::new(Shape::Cuboid { min, max }, m);
    // A wall 20 m ahead and a box 10 m ahead whose left face is at x = −1 (camera rows only).
    scene.prims = vec![
        cuboid(v3(-1.0, -1.0, 10.0), v3(1.0, 1.0, 11.0)),
        cuboid(v3(-50.0, -20.0, 20.0), v3(50.0, 1.0, 21.0)),
    ];
    let (left, right) = (
        render::trace(&scene, &rig, 0),
        render::trace(&scene, &rig, 1),
    );
    let occluded = render::occlusion(&rig, &left, &right);
    let row = rig.cy as usize * rig.width as usize;
    // In the left image the box starts at u = cx − fx/10; in the right one at that minus the
    // box's disparity. A pixel is visible when both right columns around u − d hold its surface.
    let (near, far) = (rig.disparity(10.0), rig.disparity(20.0));
    let edge = rig.cx - rig.fx / 10.0;
    let boundary = edge - near;
    for u in 400..650 {
        let on_box = u as f64 >= edge;
        let xr = u as f64 - if on_box { near } else { far };
        let visible = if on_box {
            xr.floor() >= boundary
        } else {
            xr.ceil() < boundary
        };
        assert_eq!(occluded[row + u], !visible, "u = {u}");
    }
    // Background hidden over the disparity difference (≈ 19 px), and the box's edge pixel.
    assert_eq!((400..650).filter(|&u| occluded[row + u]).count(), 20);
    // The left border shows wall the right camera cannot see: xR = u − d < 0.
    assert!((0..=19).all(|u| occluded[row + u]) && !occluded[row + 20] && far > 19.0 && far < 20.0);
}

/// Mean absolute difference (0–255) between the left image and the right one sampled at
/// u − d + `shift` (linear interpolation), over non-occluded pixels.
pub fn warp_error(f: &Frame, shift: f32) -> f64 {
    let w = f.width as usize;
    let (mut sum, mut n) = (0.0, 0usize);
    for (k, (&d, &occ)) in f.disparity.iter().zip(&f.occluded).enumerate() {
        let xr = (k % w) as f32 - d + shift;
        if d == 0.0 || occ || xr < 0.0 || xr > (w - 1) as f32 {
            continue;
        }
        let (x0, t) = (xr.floor() as u32, xr.fract());
        let (x1, y) = ((x0 + 1).min(f.width - 1), (k / w) as u32);
        for c in 0..3 {
            let r = f.right.get_pixel(x0, y)[c] as f32 * (1.0 - t)
                + f.right.get_pixel(x1, y)[c] as f32 * t;
            sum += (r - f.left.get_pixel((k % w) as u32, y)[c] as f32).abs() as f64;
            n += 1;
        }
    }
    sum / n as f64
}

#[test]
fn right_image_warped_by_ground_truth_matches_left() {
    let rig = small();
    for (index, variation) in [(1, Variation::Clone), (2, Variation::Rain)] {
        let f = render_frame(&rig, 0, index, variation);
        let (exact, off) = (warp_error(&f, 0.0), warp_error(&f, 1.0));
        eprintln!("frame {index} {variation}: warp error {exact:.3}, one pixel off {off:.3}");
        assert!(
            exact < 3.0 && off > 2.0 * exact,
            "frame {index}: warp error {exact:.2}, one pixel off {off:.2}"
        );
    }
}

fn read(path: &Path, size: (u32, u32), color: ColorType) -> DynamicImage {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        (img.width(), img.height(), img.color()),
        (size.0, size.1, color),
        "{}",
        path.display()
    );
    img
}

#[test]
fn written_files_read_back_with_their_size_depth_and_values() {
    let rig = small();
    let size = (rig.width, rig.height);
    let dir = tempfile::tempdir().unwrap();
    let f = render_frame(&rig, 0, 7, Variation::Morning);
    write_frame(
        Layout::Kitti2015,
        dir.path(),
        1,
        7,
        Variation::Morning,
        &rig,
        &f,
    )
    .unwrap();
    write_frame(
        Layout::Vkitti2,
        dir.path(),
        3,
        7,
        Variation::Morning,
        &rig,
        &f,
    )
    .unwrap();

    let kitti = dir.path().join("training");
    let name = "000007_10.png";
    assert_eq!(
        read(&kitti.join("image_2").join(name), size, ColorType::Rgb8).into_rgb8(),
        f.left
    );
    assert_eq!(
        read(&kitti.join("image_3").join(name), size, ColorType::Rgb8).into_rgb8(),
        f.right
    );
    let occ = read(&kitti.join("disp_occ_0").join(name), size, ColorType::L16)
        .into_luma16()
        .into_raw();
    let noc = read(&kitti.join("disp_noc_0").join(name), size, ColorType::L16)
        .into_luma16()
        .into_raw();
    for k in 0..f.disparity.len() {
        assert_eq!(occ[k], (f.disparity[k] * 256.0).round() as u16);
        assert_eq!(noc[k], if f.occluded[k] { 0 } else { occ[k] });
    }
    assert!(f.occluded.iter().any(|&o| o) && occ.contains(&0));
    let semantic = read(&kitti.join("semantic").join(name), size, ColorType::L8)
        .into_luma8()
        .into_raw();
    assert_eq!(semantic, f.cityscapes_label_ids(0));

    let seq = dir.path().join("Scene03/morning/frames");
    for cam in 0..2 {
        let rgb = read(
            &seq.join(format!("rgb/Camera_{cam}/rgb_00007.jpg")),
            size,
            ColorType::Rgb8,
        )
        .into_rgb8();
        let want = if cam == 0 { &f.left } else { &f.right };
        let diff: u64 = rgb
            .as_raw()
            .iter()
            .zip(want.as_raw())
            .map(|(&a, &b)| a.abs_diff(b) as u64)
            .sum();
        assert!(
            diff < 3 * rgb.as_raw().len() as u64,
            "JPEG at quality 95 is close to the render"
        );
        let depth = read(
            &seq.join(format!("depth/Camera_{cam}/depth_00007.png")),
            size,
            ColorType::L16,
        )
        .into_luma16();
        let z = if cam == 0 {
            &f.depth_left
        } else {
            &f.depth_right
        };
        for (k, &v) in depth.as_raw().iter().enumerate() {
            let want = if z[k].is_finite() {
                (z[k] * 100.0).round().min(65535.0) as u16
            } else {
                65535
            };
            assert_eq!(v, want);
        }
        let classes = read(
            &seq.join(format!("classSegmentation/Camera_{cam}/classgt_00007.png")),
            size,
            ColorType::Rgb8,
        );
        let labels = f.vkitti2_labels(cam);
        for (k, px) in classes.into_rgb8().pixels().enumerate() {
            assert_eq!(px.0, VKITTI2[labels[k] as usize].color);
        }
    }
    assert!(
        std::fs::read_dir(seq.join("rgb/Camera_0")).unwrap().count() == 1,
        "no temporary files left"
    );
}

#[test]
fn vkitti2_text_files_merge_chunks_in_order() {
    let rig = Rig::default();
    let dir = tempfile::tempdir().unwrap();
    write_vkitti2_text(dir.path(), 1, Variation::Clone, &rig, &[2, 3]).unwrap();
    write_vkitti2_text(dir.path(), 1, Variation::Clone, &rig, &[0, 1, 2]).unwrap();
    let seq = dir.path().join("Scene01/clone");
    let intrinsic = std::fs::read_to_string(seq.join("intrinsic.txt")).unwrap();
    let lines: Vec<&str> = intrinsic.lines().collect();
    assert_eq!(lines[0], "frame cameraID K[0,0] K[1,1] K[0,2] K[1,2]");
    assert_eq!(lines[1], "0 0 725.0087 725.0087 620.5 187");
    let keys: Vec<&str> = lines[1..].iter().map(|l| &l[..3]).collect();
    assert_eq!(
        keys,
        ["0 0", "0 1", "1 0", "1 1", "2 0", "2 1", "3 0", "3 1"]
    );
    let extrinsic = std::fs::read_to_string(seq.join("extrinsic.txt")).unwrap();
    assert!(
        extrinsic
            .lines()
            .any(|l| l == "3 1 1 0 0 -0.532725 0 1 0 0 0 0 1 0 0 0 0 1")
    );
    assert!(
        extrinsic
            .lines()
            .any(|l| l == "0 0 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1")
    );
    let colors = std::fs::read_to_string(seq.join("colors.txt")).unwrap();
    assert_eq!(colors.lines().nth(1), Some("Terrain 210 0 200"));
    assert_eq!(colors.lines().count(), 1 + VKITTI2.len());
}

/// `s3m synth`'s arguments as the command line parses them.
#[derive(clap::Parser, Debug)]
struct Cli {
    #[command(flatten)]
    args: crate::SynthArgs,
}

/// `s3m synth` as the command line runs it, into `out`: 96x48 frames of seed 4, two unless
/// `extra` says how many.
pub fn synth_cli(out: &Path, extra: &[&str]) {
    run_synth(out, extra).unwrap();
}

/// [`synth_cli`]'s run, its error kept.
pub fn run_synth(out: &Path, extra: &[&str]) -> Result<(), crate::Error> {
    let mut argv = vec!["synth", "--out", out.to_str().unwrap()];
    if !extra.contains(&"--frames") {
        argv.extend_from_slice(&["--frames", "2"]);
    }
    argv.extend_from_slice(&["--size", "96x48", "--seed", "4"]);
    argv.extend_from_slice(extra);
    let cli = <Cli as clap::Parser>::try_parse_from(argv).unwrap();
    crate::run(&cli.args).map(|_| ())
}

#[test]
fn a_rectification_error_beyond_two_pixels_is_refused() {
    let e = <Cli as clap::Parser>::try_parse_from([
        "synth",
        "--out",
        "x",
        "--rectification-error",
        "3",
    ])
    .unwrap_err()
    .to_string();
    assert!(e.contains("not a vertical error between 0 and 2 px"), "{e}");
}

#[test]
fn camera_effects_change_the_pictures_and_not_the_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let (plain, fx) = (dir.path().join("plain"), dir.path().join("fx"));
    synth_cli(&plain, &[]);
    synth_cli(&fx, &["--camera-effects", "--rectification-error", "0.5"]);
    let bytes = |root: &Path, part: &str| {
        std::fs::read(root.join("training").join(part).join("000001_10.png")).unwrap()
    };
    for gt in ["disp_occ_0", "disp_noc_0", "semantic"] {
        assert_eq!(
            bytes(&plain, gt),
            bytes(&fx, gt),
            "{gt} is the scene's, unchanged"
        );
    }
    for view in ["image_2", "image_3"] {
        assert_ne!(
            bytes(&plain, view),
            bytes(&fx, view),
            "{view} went through the camera"
        );
    }
    let again = dir.path().join("again");
    synth_cli(
        &again,
        &["--camera-effects", "--rectification-error", "0.5"],
    );
    assert_eq!(
        bytes(&fx, "image_3"),
        bytes(&again, "image_3"),
        "drawn from the seed alone"
    );
}
