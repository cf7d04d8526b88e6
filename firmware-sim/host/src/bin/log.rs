//! `s3m-ecu-log ELF LOG`: prints the defmt log `LOG` of the image or host build `ELF`, one
//! line per frame (`LEVEL message`). Exit 2 if a frame does not decode.

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [elf, log] = args.as_slice() else {
        eprintln!("usage: s3m-ecu-log ELF LOG");
        return ExitCode::from(2);
    };
    let read = |p: &String| std::fs::read(p).map_err(|e| format!("{p}: {e}"));
    match read(elf)
        .and_then(|e| Ok((e, read(log)?)))
        .and_then(|(e, l)| s3m_ecu_host::decode_log(&e, &l))
    {
        Ok(lines) => {
            for l in lines {
                println!("{l}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
