//! The decoder of the s3m ECU image's defmt log (used by `s3m-ecu-log` and the tests).

/// One decoded log line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogLine {
    /// "info", "warn", "error" (or "print").
    pub level: String,
    pub message: String,
}

impl std::fmt::Display for LogLine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:<5} {}", self.level.to_uppercase(), self.message)
    }
}

/// Decodes a defmt log with the table of the ELF that wrote it; every byte must decode
/// (a malformed frame is an error, not a skipped line).
pub fn decode_log(elf: &[u8], log: &[u8]) -> Result<Vec<LogLine>, String> {
    let table = defmt_decoder::Table::parse(elf)
        .map_err(|e| format!("defmt table: {e}"))?
        .ok_or("the ELF has no .defmt section")?;
    let mut decoder = table.new_stream_decoder();
    decoder.received(log);
    let mut lines = Vec::new();
    loop {
        match decoder.decode() {
            Ok(frame) => lines.push(LogLine {
                level: frame.level().map_or("print", |l| l.as_str()).to_string(),
                message: frame.display_message().to_string(),
            }),
            Err(defmt_decoder::DecodeError::UnexpectedEof) => break,
            Err(defmt_decoder::DecodeError::Malformed) => {
                return Err(format!("malformed defmt frame after {} lines", lines.len()));
            }
        }
    }
    Ok(lines)
}
