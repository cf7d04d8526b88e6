//! `s3m synth`: procedural scenes of real 3-D geometry, rendered from a calibrated, rectified
//! stereo rig with exact depth, disparity, occlusion and class ground truth, and written in the
//! vKITTI2, KITTI 2015 or FlyingThings3D layout.
//!
//! A frame is an independent random scene drawn from (seed, frame index). Street scenes
//! (`scene`, `roadside`, `objects`): a road with lane markings on a grade and a bend of its own
//! (`ground`), sidewalks or terrain, buildings, vehicles, poles, signs, traffic lights, trees,
//! vegetation, guard rails, small objects and sky, all 14 vKITTI2 classes. Things scenes
//! (`things`): random solids at random poses before a textured backdrop, for learning to match.
//! Visibility is a z-buffer per camera (`render`), shaded once per pixel (`shade`) with cast
//! shadows (`shadow`); textures live in world space (`texture`) and diffuse light is
//! view-independent (`light`), so both views agree on every matte surface point; glossy ones
//! carry a highlight that moves with the view. `--camera-effects` then puts the pictures
//! through a real rig's faults (`camera`), drawn per view where two cameras differ.

mod builder;
mod camera;
mod cli;
mod frame;
mod ground;
mod kind;
mod light;
mod objects;
mod pair;
mod preview;
mod primitives;
mod random;
mod render;
mod rig;
mod roadside;
mod scene;
mod shade;
mod shadow;
mod texture;
mod things;
mod vec3;
mod write;

pub use camera::CameraEffects;
pub use cli::{Scenes, SynthArgs, run};
pub use frame::{Frame, SceneKind, render_frame, render_things};
pub use light::Variation;
pub use pair::synthetic_pair;
pub use rig::Rig;
pub use things::ThingsConfig;
pub use write::{Layout, write_frame, write_vkitti2_text};

/// Error of the renderer's writers and of `s3m synth`: a message that names the file and the
/// problem.
pub type Error = Box<dyn std::error::Error + Send + Sync>;

#[cfg(test)]
mod tests;
