//! ONNX Runtime on exported s3m graphs (docs/onnx.md), through its Python package
//! (scripts/onnxruntime.sh makes the venv): [`Session`] serves one graph from a child process
//! running `onnx_run.py`, which this binary carries; [`OnnxGraph`] is `s3m bench`'s row for a
//! graph file.

use crate::CliError;
use crate::bench::Engine;
use image::RgbImage;
use std::collections::HashMap;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The server script (written next to the graph it serves).
const SCRIPT: &str = include_str!("onnx_run.py");

/// The venv's python where scripts/onnxruntime.sh made it in the working directory.
pub fn default_python() -> PathBuf {
    PathBuf::from(".venv-onnx/bin/python")
}

/// What one run of a graph wrote.
pub struct Outputs {
    pub disparity: Option<Vec<f32>>,
    pub logits: Option<Vec<f32>>,
    pub labels: Option<Vec<u8>>,
    /// The session's run alone (without this process's file traffic).
    pub seconds: f64,
}

/// One graph in ONNX Runtime (one thread), in a folder of its own.
pub struct Session {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    dir: PathBuf,
    size: (usize, usize),
}

impl Session {
    /// Starts `python` on `graph` for `width` × `height` pairs, in the fresh folder `dir`; the
    /// model is checked in full (onnx.checker) before the first run.
    pub fn start(
        python: &Path,
        graph: &[u8],
        (width, height): (usize, usize),
        dir: PathBuf,
    ) -> Result<Self, CliError> {
        let io = |e: std::io::Error| format!("{}: {e}", dir.display());
        std::fs::create_dir_all(&dir).map_err(io)?;
        std::fs::write(dir.join("m.onnx"), graph).map_err(io)?;
        std::fs::write(dir.join("onnx_run.py"), SCRIPT).map_err(io)?;
        let mut child = Command::new(python)
            .arg(dir.join("onnx_run.py"))
            .arg(dir.join("m.onnx"))
            .args([width.to_string(), height.to_string()])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .map_err(|e| {
                format!(
                    "{}: {e} (make it with bash scripts/onnxruntime.sh)",
                    python.display()
                )
            })?;
        let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
            return Err("the ONNX Runtime process has no pipes".into());
        };
        let mut s = Self {
            child,
            stdin,
            stdout: BufReader::new(stdout),
            dir,
            size: (width, height),
        };
        let line = s.answer()?;
        if !line.starts_with("ready") {
            return Err(format!("ONNX Runtime did not start: {line}").into());
        }
        Ok(s)
    }

    fn answer(&mut self) -> Result<String, CliError> {
        let mut line = String::new();
        self.stdout.read_line(&mut line)?;
        if line.is_empty() {
            let status = self.child.wait()?;
            return Err(format!("ONNX Runtime exited ({status}); its error is above").into());
        }
        Ok(line.trim().to_string())
    }

    /// Runs the graph on a pair of this session's size.
    pub fn run(&mut self, left: &RgbImage, right: &RgbImage) -> Result<Outputs, CliError> {
        let size = (left.width() as usize, left.height() as usize);
        if size != self.size || right.dimensions() != left.dimensions() {
            return Err(format!(
                "a pair of {}x{} for a graph of {}x{}",
                size.0, size.1, self.size.0, self.size.1
            )
            .into());
        }
        let d = self.dir.clone();
        std::fs::write(d.join("left.rgb"), left.as_raw())?;
        std::fs::write(d.join("right.rgb"), right.as_raw())?;
        for name in ["disparity.f32", "logits.f32", "labels.u8"] {
            let _ = std::fs::remove_file(d.join(name));
        }
        let request = format!(
            "{} {} {}\n",
            d.join("left.rgb").display(),
            d.join("right.rgb").display(),
            d.display()
        );
        self.stdin.write_all(request.as_bytes())?;
        self.stdin.flush()?;
        let line = self.answer()?;
        let seconds = match line.strip_prefix("ok ") {
            Some(s) => s
                .parse::<f64>()
                .map_err(|e| format!("ONNX Runtime answered {line:?}: {e}"))?,
            None => return Err(format!("ONNX Runtime: {line}").into()),
        };
        let read = |name: &str| std::fs::read(d.join(name)).ok();
        let floats = |b: Vec<u8>| {
            b.chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect()
        };
        Ok(Outputs {
            disparity: read("disparity.f32").map(floats),
            logits: read("logits.f32").map(floats),
            labels: read("labels.u8"),
            seconds,
        })
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// `s3m bench --onnx`: an exported graph file (one of fixed size runs at that size only), one
/// session per size.
pub struct OnnxGraph {
    python: PathBuf,
    path: PathBuf,
    graph: Vec<u8>,
    sessions: HashMap<(usize, usize), Session>,
}

impl OnnxGraph {
    pub fn new(python: PathBuf, path: PathBuf) -> Result<Self, CliError> {
        let graph = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(Self {
            python,
            path,
            graph,
            sessions: HashMap::new(),
        })
    }
}

impl Engine for OnnxGraph {
    fn name(&self) -> String {
        let file = self
            .path
            .file_name()
            .map(|f| f.to_string_lossy().into_owned());
        format!("onnxruntime {}", file.unwrap_or_default())
    }

    fn run(&mut self, left: &RgbImage, right: &RgbImage) -> Result<Option<Vec<f32>>, CliError> {
        let size = (left.width() as usize, left.height() as usize);
        if !self.sessions.contains_key(&size) {
            let dir = scratch_dir("graph", size);
            let session = Session::start(&self.python, &self.graph, size, dir)
                .map_err(|e| format!("{}: {e}", self.path.display()))?;
            self.sessions.insert(size, session);
        }
        let session = self.sessions.get_mut(&size).ok_or("no session")?;
        Ok(session.run(left, right)?.disparity)
    }
}

/// A fresh folder for a session of `kind` at `size` (removed with the session).
pub fn scratch_dir(kind: &str, (w, h): (usize, usize)) -> PathBuf {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let (pid, n) = (std::process::id(), NEXT.fetch_add(1, Ordering::Relaxed));
    std::env::temp_dir().join(format!("s3m-onnx-{pid}-{n}-{kind}-{w}x{h}"))
}
