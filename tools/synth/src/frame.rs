//! A rendered stereo frame with its exact ground truth.

use super::kind::Kind;
use super::light::{Light, Variation};
use super::render::{self, Hits};
use super::rig::Rig;
use super::scene::Scene;
use super::shade;
use super::things::ThingsConfig;
use image::RgbImage;

/// Both views of one scene under one variation, with ground truth. Per-pixel vectors are
/// row-major, `width × height`.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub left: RgbImage,
    pub right: RgbImage,
    /// Z-depth of each camera's pixels (m), `f32::INFINITY` for sky.
    pub depth_left: Vec<f32>,
    pub depth_right: Vec<f32>,
    /// Left-view disparity fx·B/Z (px); 0.0 where there is no ground truth (sky).
    pub disparity: Vec<f32>,
    /// Left pixels whose surface point the right camera does not see: with d = fx·B/Z and
    /// xR = u − d, xR lies outside [0, width − 1], or one of the right pixels (floor(xR), v),
    /// (ceil(xR), v) shows another surface (another object, or a depth more than 1 % from Z).
    /// False for sky, which has no ground truth.
    pub occluded: Vec<bool>,
    kinds: [Vec<Kind>; 2],
}

impl Frame {
    /// Class ids of camera `cam` (0 left, 1 right) in [`s3m_core::classes::VKITTI2`].
    pub fn vkitti2_labels(&self, cam: usize) -> Vec<u8> {
        self.kinds[cam].iter().map(|k| k.vkitti2_id()).collect()
    }

    /// Cityscapes label ids of camera `cam` (0 left, 1 right).
    pub fn cityscapes_label_ids(&self, cam: usize) -> Vec<u8> {
        self.kinds[cam].iter().map(|k| k.cityscapes_id()).collect()
    }
}

/// What a sequence of scenes shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SceneKind {
    /// Streets in the manner of vKITTI2 ([`Scene::generate`]).
    Streets,
    /// Random solids in the manner of FlyingThings3D ([`Scene::things`]).
    Things(ThingsConfig),
}

impl SceneKind {
    /// Scene `index` of the sequence under `seed`.
    pub fn scene(&self, rig: &Rig, seed: u64, index: u32) -> Scene {
        match self {
            SceneKind::Streets => Scene::generate(rig, seed, index),
            SceneKind::Things(cfg) => Scene::things(rig, cfg, seed, index),
        }
    }
}

/// Renders frame `index` of the street sequence under `seed` (deterministic).
pub fn render_frame(rig: &Rig, seed: u64, index: u32, variation: Variation) -> Frame {
    let scene = SceneKind::Streets.scene(rig, seed, index);
    let mut frames = render_variations(&scene, rig, &[variation]);
    frames.remove(0)
}

/// Renders frame `index` of the things sequence under `seed` in its own light (deterministic).
pub fn render_things(rig: &Rig, cfg: &ThingsConfig, seed: u64, index: u32) -> Frame {
    let scene = Scene::things(rig, cfg, seed, index);
    let mut frames = render_variations(&scene, rig, &[Variation::Clone]);
    frames.remove(0)
}

/// One scene under several variations (a things scene: in its own light each time): geometry
/// and textures are evaluated once, the light per variation.
pub fn render_variations(scene: &Scene, rig: &Rig, variations: &[Variation]) -> Vec<Frame> {
    let hits = [0, 1].map(|cam| render::trace(scene, rig, cam));
    let depth = |h: &Hits| h.depth.iter().map(|&z| z as f32).collect();
    let disparity = |&z: &f64| {
        if z.is_finite() {
            rig.disparity(z) as f32
        } else {
            0.0
        }
    };
    let truth = Frame {
        width: rig.width,
        height: rig.height,
        left: RgbImage::default(),
        right: RgbImage::default(),
        depth_left: depth(&hits[0]),
        depth_right: depth(&hits[1]),
        disparity: hits[0].depth.iter().map(disparity).collect(),
        occluded: render::occlusion(rig, &hits[0], &hits[1]),
        kinds: hits.each_ref().map(|h| render::kinds(scene, rig, h)),
    };
    let lights: Vec<Light> = variations
        .iter()
        .map(|&v| match &scene.light {
            Some(own) => own.clone(),
            None => Light::new(v, scene.sun_azimuth),
        })
        .collect();
    let wet = lights.iter().any(|l| l.wet > 0.0);
    let frame = |[left, right]: [RgbImage; 2]| Frame {
        left,
        right,
        ..truth.clone()
    };
    if let [light] = &lights[..] {
        // A single light: stream the textures straight into it rather than keep them.
        let shaded = |h| shade::shade(scene, rig, h, shade::surfaces(scene, rig, h, wet), light);
        return vec![frame(hits.each_ref().map(shaded))];
    }
    let surfaces: [Vec<_>; 2] = hits
        .each_ref()
        .map(|h| shade::surfaces(scene, rig, h, wet).collect());
    let images = |light| {
        [0, 1].map(|cam| shade::shade(scene, rig, &hits[cam], surfaces[cam].iter().copied(), light))
    };
    lights.iter().map(|light| frame(images(light))).collect()
}
