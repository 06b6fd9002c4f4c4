//! Limits checked at the edge, before anything large is allocated, read or spawned: memory,
//! threads, durations, input files.

use anyhow::{Result, bail};
use std::io::Read;
use std::path::Path;

/// Largest configuration or scenario file read.
pub const MAX_INPUT_FILE_BYTES: u64 = 1 << 20;

/// Longest `--time-limit` accepted \[s\]: one year.
pub const MAX_TIME_LIMIT_S: f64 = 365.0 * 86_400.0;

/// Refuses `needed` bytes for `what` when they exceed the available memory
/// ([`rtqmdp_mdp::limits::check_memory`], the check every entry point makes).
pub fn check_memory(what: &str, needed: u64) -> Result<()> {
    rtqmdp_mdp::limits::check_memory("memory", what, needed).map_err(|e| match e {
        rtqmdp_mdp::MdpError::Limit { what, .. } => anyhow::anyhow!(what),
        other => other.into(),
    })
}

/// Checks a `--threads` value (0 = one per core) against the cores of the machine
/// ([`rtqmdp_mdp::limits::check_threads`]).
pub fn check_threads(flag: &str, threads: usize) -> Result<()> {
    Ok(rtqmdp_mdp::limits::check_threads(flag, threads)?)
}

/// Refuses a list flag naming the same entry twice (`--methods rtqmdp,rtqmdp` counted every
/// match twice and narrowed the interval as if they were independent).
pub fn no_duplicates<T>(flag: &str, items: &[T], name: impl Fn(&T) -> &'static str) -> Result<()> {
    for (i, a) in items.iter().enumerate() {
        if items[..i].iter().any(|b| name(b) == name(a)) {
            bail!("{flag}: {} is given twice; name each at most once", name(a));
        }
    }
    Ok(())
}

/// The seeds `first`, `first + 1`, … of `count` runs, refusing a `first` from which they
/// would pass `u64::MAX` (they wrapped silently to 0).
pub fn seed_range(flag: &str, first: u64, count: u64) -> Result<std::ops::Range<u64>> {
    match first.checked_add(count) {
        Some(end) => Ok(first..end),
        None => bail!(
            "{flag}: seeds count up from {first} for {count} runs and would pass the largest seed {}; give a smaller one",
            u64::MAX
        ),
    }
}

/// Checks a duration in seconds given on the command line: finite, > 0 and at most
/// [`MAX_TIME_LIMIT_S`].
pub fn check_seconds(flag: &str, s: f64) -> Result<std::time::Duration> {
    if !(s.is_finite() && s > 0.0 && s <= MAX_TIME_LIMIT_S) {
        bail!(
            "{flag}: expected a number of seconds in (0, {MAX_TIME_LIMIT_S:e}] (one year), got {}",
            short_number(s)
        );
    }
    Ok(std::time::Duration::from_secs_f64(s))
}

/// A number as a user would write it: plain when short, in scientific notation when its
/// plain form would be long (1e300 prints 301 digits plainly).
pub fn short_number(x: f64) -> String {
    let plain = x.to_string();
    if plain.len() <= 20 {
        plain
    } else {
        format!("{x:e}")
    }
}

/// Reads a small text input file (a configuration or scenario): refuses anything but a
/// regular file, files over [`MAX_INPUT_FILE_BYTES`], and text that is not UTF-8 — before
/// reading more than the limit.
pub fn read_input_file(what: &str, path: &Path) -> Result<String> {
    read_input_file_sized(what, path, MAX_INPUT_FILE_BYTES)
}

/// [`read_input_file`] with another size limit \[bytes\] (an episode log may be larger than
/// a configuration).
pub fn read_input_file_sized(what: &str, path: &Path, max_bytes: u64) -> Result<String> {
    let meta = std::fs::metadata(path)
        .map_err(|e| anyhow::anyhow!("reading {what} {}: {e}", path.display()))?;
    if !meta.is_file() {
        bail!(
            "{what} {}: expected a regular file (not a folder, device or pipe)",
            path.display()
        );
    }
    if meta.len() > max_bytes {
        bail!(
            "{what} {}: {} bytes, expected at most {max_bytes}",
            path.display(),
            meta.len()
        );
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(max_bytes + 1).read_to_end(&mut bytes))
        .map_err(|e| anyhow::anyhow!("reading {what} {}: {e}", path.display()))?;
    if bytes.len() as u64 > max_bytes {
        bail!(
            "{what} {}: grew beyond {max_bytes} bytes while being read",
            path.display()
        );
    }
    String::from_utf8(bytes).map_err(|e| {
        anyhow::anyhow!(
            "{what} {}: not UTF-8 text (invalid byte at offset {})",
            path.display(),
            e.utf8_error().valid_up_to()
        )
    })
}

/// `particles`, checked: at least 1, at most the filter's cap.
pub fn check_particles(particles: usize) -> Result<()> {
    let max = rtqmdp_world::MAX_PARTICLES;
    anyhow::ensure!(
        (1..=max).contains(&particles),
        "--particles: expected 1 to {max}, got {particles}"
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_are_checked_before_conversion() {
        for bad in [f64::NAN, f64::INFINITY, -1.0, 0.0, 1e300] {
            assert!(check_seconds("--time-limit", bad).is_err(), "{bad}");
        }
        assert_eq!(
            check_seconds("--time-limit", 1.5).unwrap(),
            std::time::Duration::from_millis(1500)
        );
        // the message quotes the number short, not as 301 digits
        let e = check_seconds("--time-limit", 1e300)
            .unwrap_err()
            .to_string();
        assert!(e.ends_with("got 1e300"), "{e}");
        assert!(e.len() < 120, "{e}");
    }

    #[test]
    fn thread_counts_are_bounded_by_the_cores() {
        check_threads("--threads", 0).unwrap();
        check_threads("--threads", 1).unwrap();
        assert!(check_threads("--threads", 100_000).is_err());
    }
}
