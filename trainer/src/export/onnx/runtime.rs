//! `s3m-train bench --onnx`: the float file's ONNX exports in ONNX Runtime, through the
//! `s3m` command line's session ([`s3m::onnx::Session`]), one per size the bench meets.

use super::{Activations, Size, Storage, export};
use crate::export::Precision;
use image::RgbImage;
use s3m::CliError;
use s3m::bench::Engine;
use s3m::onnx::Session;
use std::collections::HashMap;
use std::path::PathBuf;

/// `s3m bench`'s ONNX Runtime rows: the float file's f32 graph, or with its int8 file the QDQ
/// graph, exported for each size it meets.
pub struct OnnxRuntime {
    python: PathBuf,
    weights: Vec<u8>,
    int8: Option<Vec<u8>>,
    sessions: HashMap<(usize, usize), Session>,
}

impl OnnxRuntime {
    pub fn new(python: PathBuf, weights: Vec<u8>, int8: Option<Vec<u8>>) -> Self {
        Self {
            python,
            weights,
            int8,
            sessions: HashMap::new(),
        }
    }
}

impl Engine for OnnxRuntime {
    fn name(&self) -> String {
        match self.int8 {
            Some(_) => "onnxruntime int8 QDQ".into(),
            None => "onnxruntime f32".into(),
        }
    }

    fn run(&mut self, left: &RgbImage, right: &RgbImage) -> Result<Option<Vec<f32>>, CliError> {
        let (w, h) = (left.width() as usize, left.height() as usize);
        if !self.sessions.contains_key(&(w, h)) {
            let size = Size::Fixed {
                height: h,
                width: w,
            };
            let storage = match &self.int8 {
                Some(q) => Storage::Int8(q, Activations::Calibrated),
                None => Storage::Float(Precision::F32),
            };
            let graph = export(&self.weights, size, storage)?;
            let kind = if self.int8.is_some() { "int8" } else { "f32" };
            let dir = s3m::onnx::scratch_dir(kind, (w, h));
            let session = Session::start(&self.python, &graph.bytes, (w, h), dir)?;
            self.sessions.insert((w, h), session);
        }
        let session = self.sessions.get_mut(&(w, h)).ok_or("no session")?;
        Ok(session.run(left, right)?.disparity)
    }
}
