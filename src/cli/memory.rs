//! The memory the machine can give this process now, for sizing how many frames `batch` runs at
//! once: the kernel's `MemAvailable`, bounded by what the process's cgroup (v2) still allows
//! when it runs under a limit (a container, a Slurm job). `None` where neither can be read (not
//! Linux).

use std::path::PathBuf;

/// `MemAvailable` of `/proc/meminfo` in bytes.
fn mem_available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// The cgroup v2 folder of this process (`0::/path` in `/proc/self/cgroup`).
fn cgroup_folder() -> Option<PathBuf> {
    let text = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let path = text.lines().find_map(|l| l.strip_prefix("0::"))?;
    Some(PathBuf::from("/sys/fs/cgroup").join(path.trim_start_matches('/')))
}

/// `memory.max − memory.current` of the process's cgroup, when it has a limit.
fn cgroup_headroom() -> Option<u64> {
    let dir = cgroup_folder()?;
    let read = |name: &str| std::fs::read_to_string(dir.join(name)).ok().and_then(|t| t.trim().parse::<u64>().ok());
    let max = read("memory.max")?;
    Some(max.saturating_sub(read("memory.current").unwrap_or(0)))
}

/// Bytes available now: the smaller of `MemAvailable` and the cgroup's headroom, whichever are
/// known.
pub fn available_bytes() -> Option<u64> {
    match (mem_available(), cgroup_headroom()) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}
