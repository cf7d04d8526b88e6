//! The host build of the s3m ECU image: the same firmware logic (`s3m_firmware_sim::boot` and
//! `run`) and the same defmt logger, over files instead of semihosting. Where the image links
//! its weights and sizes its static scratch at build time, this build reads the weight file
//! given and sizes its scratch as build.rs would (the core's planner at the given resolution,
//! or `--scratch-len`), so that the boot self-check sees the same thing.
//!
//! `s3m-ecu-host --weights F --width W --height H [--scratch-len N] [--frames frames.txt]
//! [--results results.bin] [--log defmt.bin]`; frame paths in the list are relative to the
//! current directory (as the image's are to QEMU's). Exit status: the image's.
// The core's error carries a tensor name inline; it is returned once per run.
#![allow(clippy::result_large_err)]

use s3m_firmware_sim::frame::list_lines;
use s3m_firmware_sim::{Buffers, Compiled, Counters, FileRead, IoError, Platform, exit};
use std::fs::File;
use std::io::{Read, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;
use std::time::Instant;

static LOG: Mutex<Option<File>> = Mutex::new(None);

fn log_sink(bytes: &[u8]) {
    if let Ok(mut f) = LOG.lock()
        && let Some(f) = f.as_mut()
    {
        // A log that cannot be written cannot be logged either.
        let _ = f.write_all(bytes);
    }
}

struct Files {
    list: Vec<Vec<u8>>,
    next: usize,
    results: File,
    start: Instant,
}

fn os_error(e: std::io::Error) -> IoError {
    IoError(e.raw_os_error().unwrap_or(-1))
}

impl Platform for Files {
    fn next_frame(&mut self, buf: &mut [u8]) -> Option<Result<FileRead, IoError>> {
        let name = self.list.get(self.next)?;
        self.next += 1;
        let path = PathBuf::from(String::from_utf8_lossy(name).into_owned());
        let read = (|| {
            let mut f = File::open(&path)?;
            let len = f.metadata()?.len() as usize;
            let want = len.min(buf.len());
            f.read_exact(&mut buf[..want])?;
            Ok(FileRead { len, read: want })
        })();
        Some(read.map_err(os_error))
    }

    fn write_result(&mut self, parts: &[&[u8]]) -> Result<(), IoError> {
        for p in parts {
            self.results.write_all(p).map_err(os_error)?;
        }
        Ok(())
    }

    fn counters(&mut self) -> Counters {
        Counters {
            cycles: None,
            instructions: None,
            micros: Some(self.start.elapsed().as_micros() as u64),
        }
    }
}

struct Args {
    weights: PathBuf,
    width: usize,
    height: usize,
    scratch_len: Option<usize>,
    frames: PathBuf,
    results: PathBuf,
    log: PathBuf,
}

fn args() -> Result<Args, String> {
    let mut a = Args {
        weights: PathBuf::new(),
        width: 0,
        height: 0,
        scratch_len: None,
        frames: "frames.txt".into(),
        results: "results.bin".into(),
        log: "defmt.bin".into(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        let number = |v: String| {
            v.parse::<usize>()
                .map_err(|_| format!("{flag} {v}: not a number"))
        };
        match flag.as_str() {
            "--weights" => a.weights = value()?.into(),
            "--width" => a.width = number(value()?)?,
            "--height" => a.height = number(value()?)?,
            "--scratch-len" => a.scratch_len = Some(number(value()?)?),
            "--frames" => a.frames = value()?.into(),
            "--results" => a.results = value()?.into(),
            "--log" => a.log = value()?.into(),
            _ => return Err(format!("unknown argument {flag}")),
        }
    }
    if a.weights.as_os_str().is_empty() || a.width == 0 || a.height == 0 {
        return Err("usage: s3m-ecu-host --weights F --width W --height H [--scratch-len N] [--frames L] [--results R] [--log D]".into());
    }
    Ok(a)
}

fn main() -> ExitCode {
    let a = match args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(exit::IO as u8);
        }
    };
    ExitCode::from(run(&a) as u8)
}

fn run(a: &Args) -> u32 {
    match File::create(&a.log) {
        Ok(f) => *LOG.lock().unwrap_or_else(|e| e.into_inner()) = Some(f),
        Err(e) => {
            eprintln!("error: {}: {e}", a.log.display());
            return exit::IO;
        }
    }
    s3m_firmware_sim::logger::install(log_sink);
    let weights = match std::fs::read(&a.weights) {
        Ok(w) => w,
        Err(e) => {
            eprintln!("error: {}: {e}", a.weights.display());
            return exit::IO;
        }
    };
    // The image's build step: the planner on the file (0 where the file does not load, so the
    // boot self-check reports why).
    let scratch_len = a.scratch_len.unwrap_or_else(|| {
        s3m_core::Model::new(&weights, &mut s3m_core::TensorTable::new())
            .and_then(|m| m.scratch_len(a.height, a.width))
            .unwrap_or(0)
    });
    let compiled = Compiled {
        width: a.width,
        height: a.height,
        scratch_len,
    };
    // The image's statics; the weights 16-byte aligned as the image links them.
    let mut aligned = vec![0u128; weights.len().div_ceil(16)];
    let linked = &mut bytemuck::cast_slice_mut::<u128, u8>(&mut aligned)[..weights.len()];
    linked.copy_from_slice(&weights);
    let linked: &[u8] = linked;
    let n = compiled.pixels();
    let (mut frame, mut scratch) = (vec![0u8; compiled.frame_len()], vec![0f32; scratch_len]);
    let (mut disparity, mut labels) = (vec![0f32; n], vec![0u8; n]);
    let mut buffers = Buffers {
        frame: &mut frame,
        scratch: &mut scratch,
        disparity: &mut disparity,
        labels: &mut labels,
    };
    let mut table = s3m_core::TensorTable::new();
    let Ok(model) = s3m_firmware_sim::boot(linked, &mut table, &compiled, &buffers) else {
        return exit::BOOT_FAILED;
    };
    let list = match std::fs::read(&a.frames) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {}: {e}", a.frames.display());
            return exit::IO;
        }
    };
    let results = match File::create(&a.results) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {}: {e}", a.results.display());
            return exit::IO;
        }
    };
    let mut platform = Files {
        list: list_lines(&list).map(<[u8]>::to_vec).collect(),
        next: 0,
        results,
        start: Instant::now(),
    };
    let summary = s3m_firmware_sim::run(&mut platform, &model, &compiled, &mut buffers);
    summary.exit_status()
}
