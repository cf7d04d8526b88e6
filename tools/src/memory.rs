//! The memory a scratch buffer may take, checked before it is allocated.
//!
//! A large pair needs gigabytes of scratch (8000×6000: 5.3 GB in int8, 14.8 GB in f16). On
//! Linux such an allocation usually succeeds and the process is killed later, or it aborts
//! with "memory allocation failed" under a limit. So the need is compared first with what the
//! system offers: `MemAvailable`, the cgroup's limit, and the address-space limit (`ulimit
//! -v`). The allocation itself is then fallible too, for what those numbers cannot see.

use crate::CliError;
use crate::inspect::bytes_and_mib;
use s3m_core::Model;
use s3m_core::exec::Executor;
use s3m_core::file::Precision;
use std::path::Path;

/// The smallest of the memory limits this process can read, and which one it is; `None` where
/// none can be read (not Linux).
pub fn available() -> Option<(u64, &'static str)> {
    let meminfo = read("/proc/meminfo");
    let mem_available = meminfo
        .as_deref()
        .and_then(|m| field_kib(m, "MemAvailable:"))
        .map(|k| (k * 1024, "available memory (MemAvailable)"));
    let cgroup = cgroup_limit().map(|b| (b, "the cgroup's memory limit"));
    let address_space = address_space_left().map(|b| (b, "the address-space limit (ulimit -v)"));
    [mem_available, cgroup, address_space]
        .into_iter()
        .flatten()
        .min_by_key(|&(bytes, _)| bytes)
}

/// Grows `scratch` to what `model` needs for a `width`×`height` pair ([`grow_scratch`]).
/// `exec`: the workers the run splits its layers over (each has rows of its own).
pub fn scratch_for(
    model: &Model,
    (width, height): (usize, usize),
    scratch: &mut Vec<f32>,
    exec: &dyn Executor,
) -> Result<(), CliError> {
    let needed = model.scratch_bytes_on(height, width, exec)?.div_ceil(4);
    let smaller = || {
        model
            .scratch_bytes_on(height.div_ceil(2), width.div_ceil(2), exec)
            .ok()
    };
    let int8 = model.file().precision() == Precision::Int8;
    grow_scratch(scratch, needed, &format!("{width}x{height}"), smaller, int8)
}

/// Grows `scratch` to `elements` f32s, or says why not: how much is needed, how much there is,
/// and how to need less (`smaller`: the need at half the size; `int8`: whether the model is
/// already int8).
pub fn grow_scratch(
    scratch: &mut Vec<f32>,
    elements: usize,
    what: &str,
    smaller: impl FnOnce() -> Option<usize>,
    int8: bool,
) -> Result<(), CliError> {
    let Some(extra) = elements.checked_sub(scratch.len()).filter(|&n| n > 0) else {
        return Ok(());
    };
    let needed = (elements * 4) as u64;
    let hint = || {
        let half = smaller().map_or(String::new(), |b| {
            format!(
                "; at half the width and height it needs {}",
                bytes_and_mib(b)
            )
        });
        let int8 = match int8 {
            true => "",
            false => "; an int8 export of the model needs far less (s3m-train export --quant)",
        };
        format!("{half}{int8}")
    };
    if let Some((have, limit)) = available().filter(|&(have, _)| (extra as u64 * 4) > have) {
        return Err(format!(
            "{what}: the scratch needs {}, more than {limit} allows ({}){}",
            bytes_and_mib(needed as usize),
            bytes_and_mib(have as usize),
            hint()
        )
        .into());
    }
    scratch.try_reserve_exact(extra).map_err(|e| {
        format!(
            "{what}: cannot allocate the scratch of {}: {e}{}",
            bytes_and_mib(needed as usize),
            hint()
        )
    })?;
    scratch.resize(elements, 0.0);
    Ok(())
}

fn read(path: impl AsRef<Path>) -> Option<String> {
    std::fs::read_to_string(path).ok()
}

/// The value in KiB of a `/proc` line `key   N kB`.
fn field_kib(text: &str, key: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with(key))?;
    line[key.len()..].split_whitespace().next()?.parse().ok()
}

/// cgroup v2 `memory.max` (or v1 `memory.limit_in_bytes`) less what the group uses.
fn cgroup_limit() -> Option<u64> {
    let (max, used) = [
        ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
        (
            "/sys/fs/cgroup/memory/memory.limit_in_bytes",
            "/sys/fs/cgroup/memory/memory.usage_in_bytes",
        ),
    ]
    .into_iter()
    .find_map(|(max, used)| {
        let max: u64 = read(max)?.trim().parse().ok()?; // "max" (no limit) does not parse
        Some((max, read(used)?.trim().parse().unwrap_or(0)))
    })?;
    Some(max.saturating_sub(used))
}

/// The soft `RLIMIT_AS` less the address space already mapped (`VmSize`).
fn address_space_left() -> Option<u64> {
    let limits = read("/proc/self/limits")?;
    let line = limits
        .lines()
        .find(|l| l.starts_with("Max address space"))?;
    let soft: u64 = line["Max address space".len()..]
        .split_whitespace()
        .next()?
        .parse()
        .ok()?; // "unlimited" does not parse
    let size = field_kib(&read("/proc/self/status")?, "VmSize:")? * 1024;
    Some(soft.saturating_sub(size))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proc_fields_are_read_in_kib() {
        let text = "MemTotal:       24000000 kB\nMemAvailable:   12345 kB\n";
        assert_eq!(field_kib(text, "MemAvailable:"), Some(12345));
        assert_eq!(field_kib(text, "VmSize:"), None);
    }

    #[test]
    #[cfg(target_os = "linux")]
    fn a_need_beyond_what_there_is_is_refused_with_how_to_need_less() {
        let (have, _) = available().expect("Linux has /proc/meminfo");
        let mut scratch = Vec::new();
        let elements = (have / 4 + (1 << 28)) as usize;
        let e = grow_scratch(&mut scratch, elements, "a.png", || Some(123 << 20), false)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("a.png: the scratch needs"), "{e}");
        assert!(
            e.contains("at half the width and height it needs 128974848 bytes"),
            "{e}"
        );
        assert!(e.contains("int8"), "{e}");
        assert!(scratch.is_empty());
        grow_scratch(&mut scratch, 1000, "a.png", || None, true).unwrap();
        assert_eq!(scratch.len(), 1000);
    }
}
