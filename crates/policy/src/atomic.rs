use crate::PolicyError;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes a file atomically: `fill` writes into a temporary file next to `path`
/// (`NAME.tmpPID`), which is flushed, synced (`fsync`) and renamed over `path`; then the
/// folder holding it is synced, so that the rename itself survives a power cut. On any error
/// the temporary file is removed and `path` is untouched: a reader sees the old file or the
/// new one, never a mixture.
///
/// This is the one writer of the workspace: policies, NumPy exports, JSON, CSV, reports and
/// figures all go through it. [`faults`] injects failures into it for tests.
///
/// # Examples
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("a.txt");
/// rtqmdp_policy::write_atomically(&path, |w| w.write_all(b"hello")).unwrap();
/// assert_eq!(std::fs::read(&path).unwrap(), b"hello");
/// ```
pub fn write_atomically(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), PolicyError> {
    let tmp = temp_path(path);
    let mut crashed = false;
    let result = (|| -> std::io::Result<()> {
        let file = std::fs::File::create(&tmp)?;
        let mut w = BufWriter::with_capacity(1 << 20, file);
        fill(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        match faults::before_rename() {
            None => {}
            Some(faults::Fault::Error) => {
                return Err(std::io::Error::other("injected write failure (test hook)"));
            }
            Some(faults::Fault::Crash) => {
                crashed = true;
                return Err(std::io::Error::other("injected crash (test hook)"));
            }
        }
        std::fs::rename(&tmp, path)?;
        sync_parent(path)
    })();
    result.map_err(|e| {
        // A crash leaves its temporary file behind, as a killed process would.
        if !crashed {
            let _ = std::fs::remove_file(&tmp);
        }
        PolicyError::io(path, e)
    })
}

/// Writes `bytes` to `path` with [`write_atomically`].
pub fn write_bytes_atomically(path: &Path, bytes: &[u8]) -> Result<(), PolicyError> {
    write_atomically(path, |w| w.write_all(bytes))
}

/// Syncs the folder holding `path`, making a rename into it durable. Where folders cannot be
/// opened for syncing (not Unix), nothing is done.
fn sync_parent(path: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        let parent = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        std::fs::File::open(parent)?.sync_all()
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        Ok(())
    }
}

/// The temporary file [`write_atomically`] writes before renaming it to `path`:
/// `NAME.tmpPID` beside it.
pub(crate) fn temp_path(path: &Path) -> PathBuf {
    let mut name = path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(format!(".tmp{}", std::process::id()));
    path.with_file_name(name)
}

/// Deterministic failure injection into [`write_atomically`], for tests of what an
/// interrupted write leaves behind — without timing or signals.
///
/// Two ways in:
///
/// * [`faults::inject`] arms the current thread: the `n`-th atomic write from now on (counting
///   from 1) fails just before its rename, with [`Fault::Error`] (an I/O error; the temporary
///   file is removed, as on a full disk) or [`Fault::Crash`] (the temporary file is left, as
///   by `kill -9`). The returned guard disarms it.
/// * The environment variable `RTQMDP_TEST_KILL_AT_RENAME=N` makes the process exit with
///   status 137 (as if killed by SIGKILL) just before the `N`-th rename of an atomic write,
///   leaving its temporary file: end-to-end tests use it on the `rtqmdp` binary.
///
/// [`Fault::Error`]: faults::Fault::Error
/// [`Fault::Crash`]: faults::Fault::Crash
pub mod faults {
    use std::cell::Cell;
    use std::sync::OnceLock;
    use std::sync::atomic::{AtomicU64, Ordering};

    /// What an injected fault does.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum Fault {
        /// The write fails with an I/O error and cleans up its temporary file.
        Error,
        /// The write stops dead before its rename, leaving the temporary file, as a killed
        /// process would; an error is returned so that the caller stops too.
        Crash,
    }

    thread_local! {
        static ARMED: Cell<Option<(u64, Fault)>> = const { Cell::new(None) };
    }

    /// Disarms the fault of [`inject`] when dropped.
    #[derive(Debug)]
    pub struct Armed(());

    impl Drop for Armed {
        fn drop(&mut self) {
            ARMED.with(|a| a.set(None));
        }
    }

    /// Makes the `n`-th atomic write of this thread from now on (1 = the next) fail with
    /// `fault`, until the guard is dropped.
    ///
    /// # Examples
    ///
    /// ```
    /// use rtqmdp_policy::{faults, write_bytes_atomically};
    /// let dir = tempfile::tempdir().unwrap();
    /// let _armed = faults::inject(2, faults::Fault::Error);
    /// write_bytes_atomically(&dir.path().join("a"), b"1").unwrap();
    /// assert!(write_bytes_atomically(&dir.path().join("b"), b"2").is_err());
    /// assert!(!dir.path().join("b").exists());
    /// ```
    #[must_use = "the fault is disarmed when the guard is dropped"]
    pub fn inject(n: u64, fault: Fault) -> Armed {
        ARMED.with(|a| a.set(Some((n.max(1), fault))));
        Armed(())
    }

    /// Called before each rename: the fault to inject now, if any.
    pub(crate) fn before_rename() -> Option<Fault> {
        if let Some(n) = kill_at() {
            static RENAMES: AtomicU64 = AtomicU64::new(0);
            if RENAMES.fetch_add(1, Ordering::SeqCst) + 1 == n {
                eprintln!("RTQMDP_TEST_KILL_AT_RENAME={n}: exiting as if killed");
                std::process::exit(137);
            }
        }
        ARMED.with(|a| match a.get() {
            Some((1, f)) => {
                a.set(None);
                Some(f)
            }
            Some((k, f)) => {
                a.set(Some((k - 1, f)));
                None
            }
            None => None,
        })
    }

    fn kill_at() -> Option<u64> {
        static AT: OnceLock<Option<u64>> = OnceLock::new();
        *AT.get_or_init(|| {
            std::env::var("RTQMDP_TEST_KILL_AT_RENAME")
                .ok()
                .and_then(|v| v.parse().ok())
        })
    }
}
