//! What the machine has, for refusing shapes it cannot hold before anything is allocated: its
//! physical memory and the limit checked against it (by default half of it). The training
//! library checks agents' configs with these, the play-only library the map sizes a policy is
//! moved to.

/// The machine's physical memory in bytes (`MemTotal` of /proc/meminfo), if it can be read.
pub fn physical_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// The memory limit of a config whose `memory_limit_mb` is `configured` (0 = the default:
/// half of `physical` memory, or 8 GiB where it is unknown), in bytes, with how it was set.
pub fn memory_limit(configured: u64, physical: Option<f64>) -> (f64, String) {
    if configured > 0 {
        return (configured as f64 * MIB, "memory_limit_mb".into());
    }
    match physical {
        Some(total) => (
            default_limit(physical),
            format!(
                "half of this machine's {}; set memory_limit_mb to change it",
                human(total)
            ),
        ),
        None => (
            default_limit(physical),
            "the default where physical memory is unknown; set memory_limit_mb".into(),
        ),
    }
}

/// The memory limit where none is configured: half of `physical` memory, or 8 GiB where it is
/// unknown, in bytes.
pub fn default_limit(physical: Option<f64>) -> f64 {
    physical.map_or(8.0 * 1024.0 * MIB, |total| total / 2.0)
}

const MIB: f64 = 1024.0 * 1024.0;

/// Bytes as KiB, MiB, GiB or TiB.
pub fn human(bytes: f64) -> String {
    let mut value = bytes;
    for unit in ["B", "KiB", "MiB", "GiB", "TiB"] {
        if value < 1024.0 || unit == "TiB" {
            return format!("{value:.1} {unit}");
        }
        value /= 1024.0;
    }
    unreachable!("the loop returns at TiB")
}
