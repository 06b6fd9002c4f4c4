//! Resource limits every entry point applies before it allocates or spawns (the CLI, the
//! server and the Python binding call these, and [`ValueIteration`](crate::ValueIteration)
//! checks its thread count itself): worker threads bounded by the machine's cores, and the
//! memory a solve of a given number of states needs against what the machine has.

use crate::MdpError;

/// Thread counts beyond this multiple of the available cores are refused.
pub const MAX_THREADS_PER_CORE: usize = 8;

/// The cores this process may use (at least 1).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The largest thread count accepted on this machine: [`MAX_THREADS_PER_CORE`] × [`cores`].
pub fn max_threads() -> usize {
    MAX_THREADS_PER_CORE * cores()
}

/// Checks a thread count (0 = one per core) named `field` (`--threads`, `threads`) against
/// [`max_threads`].
///
/// # Examples
///
/// ```
/// use rtqmdp_mdp::limits::check_threads;
/// assert!(check_threads("threads", 0).is_ok());
/// assert!(check_threads("threads", 100_000).is_err());
/// ```
pub fn check_threads(field: &str, threads: usize) -> Result<(), MdpError> {
    let (cores, max) = (cores(), max_threads());
    if threads > max {
        return Err(MdpError::Limit {
            field: field.to_string(),
            what: format!(
                "expected at most {max} ({MAX_THREADS_PER_CORE} per core on this machine's {cores} cores; 0 uses one per core), got {threads}"
            ),
        });
    }
    Ok(())
}

/// `MemAvailable` of `/proc/meminfo` in bytes, where there is one.
pub fn available_memory() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

/// A byte count for messages (`1.5 GiB`, `12.0 MiB`).
pub fn human_bytes(b: u64) -> String {
    let b = b as f64;
    const GIB: f64 = (1u64 << 30) as f64;
    const MIB: f64 = (1u64 << 20) as f64;
    if b >= GIB {
        format!("{:.1} GiB", b / GIB)
    } else {
        format!("{:.1} MiB", b / MIB)
    }
}

/// Refuses `needed` bytes for `what` when they exceed the available memory (the check is
/// skipped where the available memory is unknown). `field` names the input at fault.
pub fn check_memory(field: &str, what: &str, needed: u64) -> Result<(), MdpError> {
    if let Some(avail) = available_memory()
        && needed > avail
    {
        return Err(MdpError::Limit {
            field: field.to_string(),
            what: format!(
                "{what} would need about {} of memory, but only {} is available; use a coarser grid or fewer particles",
                human_bytes(needed),
                human_bytes(avail)
            ),
        });
    }
    Ok(())
}

/// Refuses a solve of `states` states at `bytes_per_state` bytes each (an upper estimate of
/// the solve's peak) that does not fit in the available memory.
pub fn check_solve_memory(field: &str, states: u64, bytes_per_state: u64) -> Result<(), MdpError> {
    check_memory(
        field,
        &format!("a grid of {states} states ({bytes_per_state} bytes per state)"),
        states.saturating_mul(bytes_per_state),
    )
}

/// A value of `/proc/self/status` (`VmRSS`, `VmHWM`, ...) in MiB; `None` when unavailable.
pub fn proc_status_mib(key: &str) -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s
        .lines()
        .find(|l| l.strip_prefix(key).is_some_and(|r| r.starts_with(':')))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// The peak resident memory of this process so far \[MiB\] (`VmHWM`); `None` when unknown.
pub fn peak_rss_mib() -> Option<f64> {
    proc_status_mib("VmHWM")
}

/// The system's load averages over 1, 5 and 15 minutes as `/proc/loadavg` gives them (its
/// first three fields), or `"unknown"`.
pub fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thread_counts_are_bounded_by_the_cores() {
        check_threads("threads", 0).unwrap();
        check_threads("threads", 1).unwrap();
        check_threads("threads", max_threads()).unwrap();
        let e = check_threads("threads", max_threads() + 1)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("threads: expected at most"), "{e}");
    }

    #[test]
    fn an_impossible_solve_is_refused_where_memory_is_known() {
        if available_memory().is_some() {
            let e = check_solve_memory("grid", 2_187_000_000, 32)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("2187000000 states") && e.starts_with("grid: "),
                "{e}"
            );
        }
        check_solve_memory("grid", 1000, 32).unwrap();
    }
}
