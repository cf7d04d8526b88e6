//! `s3m-ecu-tool`: the host side of the s3m ECU image (firmware-sim/run.sh uses every
//! subcommand).

use clap::{Parser, Subcommand};
use s3m_ecu_tool as host;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "s3m-ecu-tool",
    about = "Frames in, results out, logs decoded for the s3m ECU image"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Frame files, cropped PNGs and frames.txt from a directory of stereo pairs.
    Prepare {
        #[arg(long)]
        pairs: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Crop every pair to its top-left WxH (default: as they are).
        #[arg(long, value_parser = parse_size)]
        size: Option<(u32, u32)>,
        /// At most this many pairs.
        #[arg(long)]
        limit: Option<usize>,
    },
    /// `s3m infer`'s files for every record of a results stream: OUT/<id>/*.png.
    Render {
        #[arg(long)]
        results: PathBuf,
        #[arg(long)]
        model: PathBuf,
        /// Where `prepare` wrote <id>_left.png (for overlay.png).
        #[arg(long)]
        frames: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Byte-for-byte comparison of two folders' files; exit 0 if all are identical.
    Compare { a: PathBuf, b: PathBuf },
    /// Per frame, how far two results streams are apart; exit 0 if identical (or, with
    /// --f32, within decision 18's tolerances: 1e-3 px, 99.9 % labels).
    Diverge {
        a: PathBuf,
        b: PathBuf,
        #[arg(long)]
        f32: bool,
    },
    /// Flip one bit of the weights linked into an image (a flash bit flip): finds the weight
    /// file's bytes in the ELF and writes a copy with bit `--bit` of its data flipped.
    Flip {
        #[arg(long)]
        elf: PathBuf,
        #[arg(long)]
        model: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Bit index into the weight file (default: the middle of the file).
        #[arg(long)]
        bit: Option<usize>,
    },
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once('x').ok_or("WxH")?;
    Ok((w.parse().map_err(|_| "WxH")?, h.parse().map_err(|_| "WxH")?))
}

fn read(p: &Path) -> host::Result<Vec<u8>> {
    std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()))
}

fn run(cmd: Command) -> host::Result<bool> {
    match cmd {
        Command::Prepare {
            pairs,
            out,
            size,
            limit,
        } => {
            let mut found = host::find_pairs(&pairs)?;
            found.truncate(limit.unwrap_or(usize::MAX));
            for p in host::prepare(&found, size, &out)? {
                let (w, h) = image::image_dimensions(&p.left).map_err(|e| e.to_string())?;
                println!("frame {:06}: {} {w}x{h}", p.id, p.name);
            }
        }
        Command::Render {
            results,
            model,
            frames,
            out,
        } => {
            let (stream, model) = (read(&results)?, read(&model)?);
            for rec in host::read_results(&stream)? {
                let id = rec.header.id;
                let left = frames.join(format!("{id:06}_left.png"));
                let left =
                    s3m_data::read_rgb(&left).map_err(|e| format!("{}: {e}", left.display()))?;
                let dir = out.join(format!("{id:06}"));
                let n = host::render(&rec, &model, &left, &dir)?.len();
                println!("frame {id:06}: {n} files in {}", dir.display());
            }
        }
        Command::Compare { a, b } => {
            let files = host::compare_dirs(&a, &b)?;
            let same = !files.is_empty() && files.iter().all(|f| f.1);
            for (name, eq) in &files {
                println!("  {name}: {}", if *eq { "identical" } else { "DIFFERENT" });
            }
            return Ok(same);
        }
        Command::Diverge { a, b, f32 } => {
            let (sa, sb) = (read(&a)?, read(&b)?);
            let (ra, rb) = (host::read_results(&sa)?, host::read_results(&sb)?);
            let mut ok = ra.len() == rb.len();
            if !ok {
                println!("{} records vs {}", ra.len(), rb.len());
            }
            for (x, y) in ra.iter().zip(&rb) {
                let d = host::divergence(x, y);
                let identical = x.disparity == y.disparity && x.labels == y.labels;
                let pass = identical || (f32 && d.within_f32_contract());
                ok &= pass;
                println!(
                    "frame {:06}: max |Δd| {:e} px, labels equal {:.4} %: {}",
                    x.header.id,
                    d.disparity,
                    100.0 * d.labels,
                    if identical {
                        "identical"
                    } else if pass {
                        "within tolerance"
                    } else {
                        "DIFFERENT"
                    }
                );
            }
            return Ok(ok);
        }
        Command::Flip {
            elf,
            model,
            out,
            bit,
        } => {
            let (mut image, model) = (read(&elf)?, read(&model)?);
            let at = host::find_bytes(&image, &model)
                .ok_or_else(|| format!("{}: the weight file is not linked in", elf.display()))?;
            let bit = bit.unwrap_or(model.len() * 4);
            host::flip_bit(&mut image[at..at + model.len()], bit)?;
            std::fs::write(&out, &image).map_err(|e| format!("{}: {e}", out.display()))?;
            println!(
                "{}: weights at file offset {at:#x}, bit {bit} (byte {}) flipped",
                out.display(),
                bit / 8
            );
        }
    }
    Ok(true)
}

fn main() -> ExitCode {
    match run(Cli::parse().command) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
