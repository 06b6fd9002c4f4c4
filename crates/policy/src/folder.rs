//! A solve output folder as one unit: its file names, writing a complete solve, verifying it
//! against its manifest, and deciding whether a command may reuse it, solve into it or must
//! refuse.
//!
//! A solve is written file by file (each through [`write_atomically`]) between two writes of
//! `manifest.json`: first a manifest saying the folder is being written (`"complete": false`,
//! with the task, configuration hash and the command writing it), then, last, the complete
//! manifest listing every file with its size and SHA-256 and the solve's stop reason. A write
//! interrupted at any point leaves either the old complete manifest with all the old files
//! (interrupted before the first rename) or an incomplete manifest: never a folder that
//! claims to hold one solve while holding parts of two. Readers trust only what a complete
//! manifest vouches for ([`SolveFolder::verify`]).
//!
//! (A temporary sibling folder renamed into place was the alternative; it was not chosen
//! because a folder cannot be renamed over a non-empty one atomically — replacing a solve
//! would need two renames with a window between them — and because the folder also holds
//! files that are not part of the solve: the resume checkpoint, which must survive an
//! interrupted solve, and the configuration and trial caches `reproduce` keeps beside its
//! policies.)

use crate::read::file_digest;
use crate::{
    PolicyError, PolicyFile, PolicyHeader, export_numpy_from, write_atomically, write_policy_from,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The policy file of a solve folder.
pub const POLICY_FILE: &str = "policy.rtqp";
/// The resume checkpoint of an unfinished or unconverged solve (not part of the manifest: it
/// carries its own checksum and configuration hash).
pub const CHECKPOINT_FILE: &str = "checkpoint.rtqck";
/// The solve's statistics.
pub const SOLVE_FILE: &str = "solve.json";
/// The grid of the NumPy export.
pub const GRID_FILE: &str = "grid.json";
/// The manifest, written last.
pub const MANIFEST_FILE: &str = "manifest.json";
/// Format version of `manifest.json`. Format 1 recorded a CRC-32 of every file; over
/// `policy.rtqp`, which ends with its own CRC-32, that is CRC-32's constant residue
/// (`2144df1c` for every policy), so it bound nothing. Format 2 records SHA-256.
pub const MANIFEST_FORMAT: u32 = 2;

/// Largest manifest read (a manifest lists a handful of files).
const MAX_MANIFEST_BYTES: u64 = 1 << 20;

/// One file vouched for by a manifest.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestEntry {
    /// File name inside the folder.
    pub name: String,
    /// Size in bytes.
    pub bytes: u64,
    /// SHA-256 of the contents, 64 lowercase hex digits.
    pub sha256: String,
}

/// `manifest.json`: what a solve folder holds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// [`MANIFEST_FORMAT`].
    pub format: u32,
    /// `false` while the solve is being written: the files may then belong to two solves.
    pub complete: bool,
    /// The task (`keeper`, `return`).
    pub task: String,
    /// Hash of the task's MDP configuration.
    pub config_hash: String,
    /// The command that wrote the folder (`solve`, `reproduce`, `bench decide`, …).
    pub written_by: String,
    /// Why value iteration stopped (`converged`, `sweep_limit`, `time_limit`); `None` while incomplete.
    pub stop_reason: Option<String>,
    /// Sweeps done; `None` while incomplete.
    pub sweeps: Option<u64>,
    /// The files of the solve (empty while incomplete).
    pub files: Vec<ManifestEntry>,
}

impl Manifest {
    /// Whether value iteration converged.
    pub fn converged(&self) -> bool {
        self.stop_reason.as_deref() == Some("converged")
    }

    /// `warning: the solve did not converge (stop: …)` when it did not, for messages.
    pub fn unconverged_note(&self) -> Option<String> {
        (!self.converged()).then(|| {
            format!(
                "warning: the solve did not converge (stop: {})",
                self.stop_reason.as_deref().unwrap_or("?")
            )
        })
    }

    /// One line saying what the folder holds, for messages.
    pub fn describe(&self) -> String {
        let stop = match (&self.stop_reason, self.sweeps) {
            (Some(r), Some(n)) => format!(", stop: {r} after {n} sweeps"),
            _ => String::new(),
        };
        format!(
            "{}a `{}` solve with configuration hash {}{stop}, written by `rtqmdp {}`",
            if self.complete {
                ""
            } else {
                "an interrupted write of "
            },
            self.task,
            self.config_hash,
            self.written_by
        )
    }
}

/// What a folder holds, read without verifying the files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Contents {
    /// None of a solve's files (the folder may not exist).
    Empty,
    /// A manifest (complete or not; the files are not verified).
    Manifest(Manifest),
    /// A `manifest.json` that cannot be read.
    BadManifest(String),
    /// Solve files but no manifest: written by an older rtqmdp, or copied in.
    Unvouched {
        /// The solve files present.
        files: Vec<String>,
        /// Task and configuration hash of `policy.rtqp`, when it opens.
        policy: Option<(String, String)>,
        /// Configuration hash of `checkpoint.rtqck`, when it has one.
        checkpoint: Option<String>,
    },
}

/// A complete solve to write with [`SolveFolder::write`].
#[derive(Clone, Copy)]
pub struct SolveRecord<'a> {
    /// The policy header (its `solve` field is also written as `solve.json`).
    pub header: &'a PolicyHeader,
    /// V\* and π\* codes by global state (handed out chunk by chunk:
    /// [`DenseArrays`](crate::DenseArrays) for dense vectors).
    pub states: &'a dyn crate::StateArrays,
    /// Why value iteration stopped, as the solver prints it (`converged`, …).
    pub stop_reason: &'a str,
    /// Sweeps done.
    pub sweeps: u64,
    /// The command writing it (recorded in the manifest).
    pub written_by: &'a str,
    /// Files of the task kept with the solve (a map task's map), by name: written
    /// atomically and listed in the manifest like the others.
    pub task_files: &'a [(&'a str, &'a [u8])],
}

/// Who wants a folder, for what: the input of [`SolveFolder::plan_use`] and
/// [`SolveFolder::check_writable`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Request<'a> {
    /// The task needed.
    pub task: &'a str,
    /// Its configuration hash.
    pub config_hash: &'a str,
    /// The command asking (compared with the manifest's `written_by`).
    pub command: &'a str,
    /// The user named the folder (`--policy DIR`): it is never solved over without `force`,
    /// even when this command wrote it.
    pub explicit: bool,
    /// Solve over whatever the folder holds.
    pub force: bool,
    /// Reuse a solve that stopped before converging.
    pub allow_unconverged: bool,
}

/// What a command that needs a policy does with a folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Plan {
    /// The folder holds the verified solve asked for: use it.
    Reuse(Manifest),
    /// Solve into the folder (nothing of value is lost); `reason` is for the log.
    Solve {
        /// Why a solve is needed.
        reason: String,
    },
}

/// A policy ready to use, from [`SolveFolder::use_or_solve`].
#[derive(Debug)]
pub struct Reused {
    /// The opened, verified policy file.
    pub file: PolicyFile,
    /// The folder's manifest.
    pub manifest: Manifest,
    /// `true` when it was solved just now, `false` when an earlier solve was reused.
    pub solved_now: bool,
}

impl Reused {
    /// A warning when the solve did not converge (to be reported in every output).
    pub fn unconverged_warning(&self) -> Option<String> {
        (!self.manifest.converged()).then(|| {
            format!(
                "the {} policy in {} is NOT converged (stop: {} after {} sweeps); used because of --allow-unconverged",
                self.manifest.task,
                self.file
                    .path()
                    .parent()
                    .unwrap_or(Path::new("."))
                    .display(),
                self.manifest.stop_reason.as_deref().unwrap_or("unknown"),
                self.manifest
                    .sweeps
                    .map_or_else(|| "?".into(), |n| n.to_string())
            )
        })
    }
}

/// A solve output folder: `policy.rtqp`, the NumPy export (`value_*.npy`, `policy_*.npy`,
/// `grid.json`), `solve.json`, `manifest.json` and, while unfinished, `checkpoint.rtqck`.
///
/// # Examples
///
/// ```
/// use rtqmdp_policy::{Plan, Request, SolveFolder};
/// let dir = tempfile::tempdir().unwrap();
/// let folder = SolveFolder::new(dir.path().join("keeper"));
/// let req = Request {
///     task: "keeper",
///     config_hash: "0123456789abcdef",
///     command: "solve",
///     explicit: true,
///     force: false,
///     allow_unconverged: false,
/// };
/// // An empty (or missing) folder is always fine to solve into.
/// assert!(matches!(folder.plan_use(&req).unwrap(), Plan::Solve { .. }));
/// assert!(folder.verify().is_err(), "nothing to verify yet");
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SolveFolder {
    dir: PathBuf,
}

fn is_export_npy(name: &str) -> bool {
    (name.starts_with("value_") || name.starts_with("policy_")) && name.ends_with(".npy")
}

fn is_solve_file(name: &str) -> bool {
    matches!(name, POLICY_FILE | SOLVE_FILE | GRID_FILE | CHECKPOINT_FILE) || is_export_npy(name)
}

impl SolveFolder {
    /// The folder at `dir` (which need not exist).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self { dir: dir.into() }
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// `dir/policy.rtqp`.
    pub fn policy_path(&self) -> PathBuf {
        self.dir.join(POLICY_FILE)
    }

    /// `dir/checkpoint.rtqck`.
    pub fn checkpoint_path(&self) -> PathBuf {
        self.dir.join(CHECKPOINT_FILE)
    }

    /// `dir/manifest.json`.
    pub fn manifest_path(&self) -> PathBuf {
        self.dir.join(MANIFEST_FILE)
    }

    fn bad(&self, name: &str, problem: impl Into<String>) -> PolicyError {
        PolicyError::BadFolder {
            path: self.dir.join(name),
            problem: problem.into(),
        }
    }

    fn refused(&self, message: String) -> PolicyError {
        PolicyError::Refused {
            dir: self.dir.clone(),
            message,
        }
    }

    /// The manifest, if there is one (unverified).
    pub fn manifest(&self) -> Result<Option<Manifest>, PolicyError> {
        let path = self.manifest_path();
        let meta = match std::fs::metadata(&path) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(PolicyError::io(&path, e)),
        };
        if !meta.is_file() || meta.len() > MAX_MANIFEST_BYTES {
            return Err(self.bad(
                MANIFEST_FILE,
                format!(
                    "not a manifest (a regular file of at most {MAX_MANIFEST_BYTES} bytes expected)"
                ),
            ));
        }
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(
            &mut std::io::Read::take(crate::open_regular(&path)?, MAX_MANIFEST_BYTES),
            &mut bytes,
        )
        .map_err(|e| PolicyError::io(&path, e))?;
        #[derive(Deserialize)]
        struct Format {
            format: u32,
        }
        match serde_json::from_slice::<Format>(&bytes) {
            Ok(f) if f.format == 1 => {
                return Err(self.bad(
                    MANIFEST_FILE,
                    "manifest format 1, written by an older rtqmdp: its checksums cannot tell one policy from another, so the folder cannot be verified; solve again (or pass --force) to rewrite it",
                ));
            }
            Ok(f) if f.format != MANIFEST_FORMAT => {
                return Err(self.bad(
                    MANIFEST_FILE,
                    format!(
                        "manifest format {}, this build reads format {MANIFEST_FORMAT}",
                        f.format
                    ),
                ));
            }
            _ => {}
        }
        let m: Manifest = serde_json::from_slice(&bytes)
            .map_err(|e| self.bad(MANIFEST_FILE, format!("does not parse: {e}")))?;
        Ok(Some(m))
    }

    /// The solve files in the folder (sorted), without the manifest and temporary files.
    fn solve_files(&self) -> Result<Vec<String>, PolicyError> {
        let entries = match std::fs::read_dir(&self.dir) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(PolicyError::io(&self.dir, e)),
        };
        let mut files: Vec<String> = entries
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| is_solve_file(n))
            .collect();
        files.sort();
        Ok(files)
    }

    /// A note for reports when the folder's solve did not converge (empty otherwise, or when
    /// there is no readable manifest): it was reused with `--allow-unconverged`, so results
    /// computed from it are not those of the optimal policy.
    pub fn unconverged_note(&self) -> String {
        match self.manifest() {
            Ok(Some(m)) if !m.converged() => format!(
                " — **NOT converged ({}); reused with --allow-unconverged, so its results are not those of the optimal policy**",
                m.describe()
            ),
            _ => String::new(),
        }
    }

    /// What the folder holds, without verifying the files.
    pub fn contents(&self) -> Result<Contents, PolicyError> {
        match self.manifest() {
            Ok(Some(m)) => return Ok(Contents::Manifest(m)),
            Ok(None) => {}
            Err(PolicyError::BadFolder { problem, .. }) => {
                return Ok(Contents::BadManifest(problem));
            }
            Err(e) => return Err(e),
        }
        let files = self.solve_files()?;
        if files.is_empty() {
            return Ok(Contents::Empty);
        }
        let policy = PolicyFile::open(&self.policy_path(), None)
            .ok()
            .map(|f| (f.header().task.clone(), f.header().config_hash.clone()));
        let checkpoint = rtqmdp_mdp::Checkpoint::model_hash_in(&self.checkpoint_path())
            .ok()
            .map(|h| format!("{h:016x}"));
        Ok(Contents::Unvouched {
            files,
            policy,
            checkpoint,
        })
    }

    /// Checks the folder against its manifest: the manifest is complete, every file it lists
    /// is a regular file with its size and SHA-256, `policy.rtqp` opens (its own checks), is
    /// for the manifest's task and configuration and records the manifest's stop reason and
    /// sweeps, and no NumPy export lies beside them that the manifest does not list. Returns
    /// the manifest, or the first bad file with what is wrong with it.
    pub fn verify(&self) -> Result<Manifest, PolicyError> {
        self.open_verified().map(|(m, _)| m)
    }

    /// [`verify`](Self::verify), also returning `policy.rtqp` as read and verified: its bytes
    /// are read once, and those very bytes are checked against the manifest and used, so a
    /// file swapped between the check and the use cannot slip through.
    pub fn open_verified(&self) -> Result<(Manifest, PolicyFile), PolicyError> {
        let Some(m) = self.manifest()? else {
            let what = if self.solve_files()?.is_empty() {
                "missing: the folder holds no solve".to_string()
            } else {
                "missing: the solve files beside it are not vouched for (written by an older rtqmdp, or damaged)".to_string()
            };
            return Err(self.bad(MANIFEST_FILE, what));
        };
        if !m.complete {
            return Err(self.bad(
                MANIFEST_FILE,
                format!(
                    "incomplete: a write of a `{}` solve by `rtqmdp {}` was interrupted, so the files beside it may belong to different solves",
                    m.task, m.written_by
                ),
            ));
        }
        for required in [POLICY_FILE, SOLVE_FILE, GRID_FILE] {
            if !m.files.iter().any(|f| f.name == required) {
                return Err(self.bad(MANIFEST_FILE, format!("does not list {required}")));
            }
        }
        let not_found = |e: &PolicyError| matches!(e, PolicyError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound);
        let mut policy = None;
        for f in &m.files {
            if f.name.contains(['/', '\\']) || f.name == ".." || f.name == "." || f.name.is_empty()
            {
                return Err(self.bad(
                    MANIFEST_FILE,
                    format!("lists {:?}, which is not a file name in the folder", f.name),
                ));
            }
            let path = self.dir.join(&f.name);
            let (bytes, sha) = if f.name == POLICY_FILE {
                match PolicyFile::open(&path, None) {
                    Ok(p) => {
                        let found = (p.len_bytes(), p.sha256().to_string());
                        policy = Some(p);
                        found
                    }
                    Err(e) if not_found(&e) => {
                        return Err(self.bad(&f.name, "missing (listed in the manifest)"));
                    }
                    // a damaged policy file: report its size or checksum against the
                    // manifest's first, as for any other file
                    Err(e) => match file_digest(&path) {
                        Ok(found) if found.0 != f.bytes || found.1 != f.sha256 => found,
                        _ => return Err(e),
                    },
                }
            } else {
                match file_digest(&path) {
                    Ok(x) => x,
                    Err(e) if not_found(&e) => {
                        return Err(self.bad(&f.name, "missing (listed in the manifest)"));
                    }
                    Err(e) => return Err(e),
                }
            };
            if bytes != f.bytes {
                return Err(self.bad(
                    &f.name,
                    format!(
                        "{bytes} bytes, the manifest says {} (truncated, padded or replaced)",
                        f.bytes
                    ),
                ));
            }
            if sha != f.sha256 {
                return Err(self.bad(
                    &f.name,
                    format!(
                        "SHA-256 {sha}, the manifest says {}: the file was changed, replaced or is corrupt",
                        f.sha256
                    ),
                ));
            }
        }
        let policy = policy.expect("the manifest lists policy.rtqp and it opened");
        let h = policy.header();
        if h.task != m.task {
            return Err(PolicyError::TaskMismatch {
                path: self.policy_path(),
                found: h.task.clone(),
                expected: m.task.clone(),
            });
        }
        if h.config_hash != m.config_hash {
            return Err(PolicyError::ConfigMismatch {
                path: self.policy_path(),
                task: h.task.clone(),
                found: h.config_hash.clone(),
                expected: m.config_hash.clone(),
            });
        }
        let recorded = (
            h.solve.get("stop_reason").and_then(|v| v.as_str()),
            h.solve.get("sweeps").and_then(serde_json::Value::as_u64),
        );
        if recorded != (m.stop_reason.as_deref(), m.sweeps) {
            return Err(self.bad(
                POLICY_FILE,
                format!(
                    "its header records stop {} after {} sweeps, the manifest says {} after {}: the file is not the one the manifest vouches for",
                    recorded.0.unwrap_or("(none)"),
                    recorded.1.map_or_else(|| "?".into(), |n| n.to_string()),
                    m.stop_reason.as_deref().unwrap_or("(none)"),
                    m.sweeps.map_or_else(|| "?".into(), |n| n.to_string()),
                ),
            ));
        }
        for name in self.solve_files()? {
            if is_export_npy(&name) && !m.files.iter().any(|f| f.name == name) {
                return Err(self.bad(
                    &name,
                    "not listed in the manifest (left by another solve?); remove it or solve again",
                ));
            }
        }
        Ok((m, policy))
    }

    /// Removes temporary files (`NAME.tmpPID`) that a killed run left in the folder, when
    /// process PID no longer exists. Where `/proc` is not there to tell, nothing is removed.
    /// Returns the files removed.
    pub fn remove_stale_temporaries(&self) -> Vec<PathBuf> {
        let mut removed = Vec::new();
        if !Path::new("/proc/self").exists() {
            return removed;
        }
        let Ok(entries) = std::fs::read_dir(&self.dir) else {
            return removed;
        };
        let me = std::process::id().to_string();
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().to_string();
            let Some((_, pid)) = name.rsplit_once(".tmp") else {
                continue;
            };
            if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) || pid == me {
                continue;
            }
            if !Path::new("/proc").join(pid).exists() && std::fs::remove_file(entry.path()).is_ok()
            {
                removed.push(entry.path());
            }
        }
        removed
    }

    fn write_manifest(&self, m: &Manifest) -> Result<(), PolicyError> {
        let text = serde_json::to_vec_pretty(m).map_err(|e| PolicyError::Shape {
            what: e.to_string(),
        })?;
        write_atomically(&self.manifest_path(), |w| w.write_all(&text))
    }

    /// Writes a complete solve as one unit: an incomplete manifest, `policy.rtqp`, the NumPy
    /// export, `solve.json`, then the complete manifest with every file's size and SHA-256.
    /// NumPy exports of an earlier solve that this one does not have are removed. Each file
    /// goes through [`write_atomically`]; interrupted anywhere, the folder fails
    /// [`verify`](Self::verify) (or still holds the old solve intact) instead of mixing two
    /// solves. Call [`check_writable`](Self::check_writable) or
    /// [`plan_use`](Self::plan_use) first.
    pub fn write(&self, rec: &SolveRecord<'_>) -> Result<Manifest, PolicyError> {
        std::fs::create_dir_all(&self.dir).map_err(|e| PolicyError::io(&self.dir, e))?;
        let mut m = Manifest {
            format: MANIFEST_FORMAT,
            complete: false,
            task: rec.header.task.clone(),
            config_hash: rec.header.config_hash.clone(),
            written_by: rec.written_by.to_string(),
            stop_reason: None,
            sweeps: None,
            files: Vec::new(),
        };
        self.write_manifest(&m)?;
        // the header records the stop reason and sweeps the manifest vouches for
        // ([`open_verified`](Self::open_verified) compares them)
        let mut header = rec.header.clone();
        if header.solve.is_null() {
            header.solve = serde_json::json!({});
        }
        if let Some(o) = header.solve.as_object_mut() {
            o.insert("stop_reason".into(), rec.stop_reason.into());
            o.insert("sweeps".into(), rec.sweeps.into());
        }
        let header = &header;
        write_policy_from(&self.policy_path(), header, rec.states)?;
        let mut written = vec![self.policy_path()];
        written.extend(export_numpy_from(&self.dir, header, rec.states)?);
        let solve = serde_json::to_vec_pretty(&header.solve).map_err(|e| PolicyError::Shape {
            what: e.to_string(),
        })?;
        let solve_path = self.dir.join(SOLVE_FILE);
        write_atomically(&solve_path, |w| w.write_all(&solve))?;
        written.push(solve_path);
        for (name, bytes) in rec.task_files {
            if name.contains(['/', '\\'])
                || matches!(*name, "" | "." | ".." | MANIFEST_FILE | CHECKPOINT_FILE)
                || is_solve_file(name)
            {
                return Err(PolicyError::Shape {
                    what: format!("{name:?} cannot be a task file of a solve folder"),
                });
            }
            let path = self.dir.join(name);
            write_atomically(&path, |w| w.write_all(bytes))?;
            written.push(path);
        }
        let names: Vec<String> = written
            .iter()
            .filter_map(|p| p.file_name())
            .map(|n| n.to_string_lossy().into_owned())
            .collect();
        for stale in self.solve_files()? {
            if is_export_npy(&stale) && !names.contains(&stale) {
                let p = self.dir.join(&stale);
                std::fs::remove_file(&p).map_err(|e| PolicyError::io(&p, e))?;
            }
        }
        for (name, path) in names.iter().zip(&written) {
            let (bytes, sha256) = file_digest(path)?;
            m.files.push(ManifestEntry {
                name: name.clone(),
                bytes,
                sha256,
            });
        }
        m.complete = true;
        m.stop_reason = Some(rec.stop_reason.to_string());
        m.sweeps = Some(rec.sweeps);
        self.write_manifest(&m)?;
        Ok(m)
    }

    /// Whether the `solve` command may write the solve of `req` into this folder: yes when it
    /// is empty, holds the same task and configuration (in any state), or `req.force`;
    /// otherwise [`PolicyError::Refused`] saying what is there and how to proceed.
    pub fn check_writable(&self, req: &Request<'_>) -> Result<(), PolicyError> {
        if req.force {
            return Ok(());
        }
        let same = |task: &str, hash: &str| task == req.task && hash == req.config_hash;
        let how = "Nothing was changed. Pass --force to replace it, or choose another --out.";
        match self.contents()? {
            Contents::Empty => Ok(()),
            Contents::Manifest(m) if same(&m.task, &m.config_hash) => Ok(()),
            Contents::Manifest(m) => Err(self.refused(format!(
                "holds {}; this is a `{}` solve with configuration hash {}. {how}",
                m.describe(),
                req.task,
                req.config_hash
            ))),
            Contents::BadManifest(p) => Err(self.refused(format!(
                "its {MANIFEST_FILE} {p}, so what the folder holds is unknown. {how}"
            ))),
            Contents::Unvouched {
                policy: Some((t, h)),
                ..
            } if same(&t, &h) => Ok(()),
            Contents::Unvouched {
                policy: None,
                checkpoint: Some(h),
                files,
            } if h == req.config_hash && files == [CHECKPOINT_FILE] => Ok(()),
            Contents::Unvouched { files, policy, .. } => Err(self.refused(format!(
                "holds {} without a {MANIFEST_FILE}{}; this is a `{}` solve with configuration hash {}. {how}",
                files.join(", "),
                policy.map_or_else(String::new, |(t, h)| format!(
                    " (a `{t}` policy with configuration hash {h})"
                )),
                req.task,
                req.config_hash
            ))),
        }
    }

    /// What a command that needs the policy of `req` does with this folder: reuse the
    /// verified solve, solve into it (empty; `req.force`; or a folder this command wrote
    /// itself — not given explicitly — whose configuration changed or whose write was
    /// interrupted), or refuse with [`PolicyError::Refused`] saying what is there and how to
    /// proceed (another task's or configuration's solve it did not write, a damaged or
    /// unvouched folder, an unconverged solve without `req.allow_unconverged`).
    pub fn plan_use(&self, req: &Request<'_>) -> Result<Plan, PolicyError> {
        self.plan(req).map(|(plan, _)| plan)
    }

    /// [`plan_use`](Self::plan_use), also returning the verified policy file of a
    /// [`Plan::Reuse`] (so that it is not read and hashed again).
    fn plan(&self, req: &Request<'_>) -> Result<(Plan, Option<PolicyFile>), PolicyError> {
        let solve = |reason: String| Ok((Plan::Solve { reason }, None));
        let contents = self.contents()?;
        if req.force {
            let reason = match &contents {
                Contents::Empty => format!("no solve in {} yet", self.dir.display()),
                _ => format!("--force: solving again over {}", self.dir.display()),
            };
            return solve(reason);
        }
        let how =
            "Nothing was changed. Pass --force to solve again over it, or give another folder.";
        match contents {
            Contents::Empty => solve(format!("no solve in {} yet", self.dir.display())),
            Contents::BadManifest(p) => Err(self.refused(format!(
                "its {MANIFEST_FILE} {p}, so what the folder holds is unknown. {how}"
            ))),
            Contents::Unvouched { files, .. } => {
                let resume = if files == [CHECKPOINT_FILE] {
                    format!(
                        " It is an unfinished solve: finish it with `rtqmdp solve {} --out {} --resume`.",
                        req.task,
                        self.dir.display()
                    )
                } else {
                    format!(
                        " Solve it again with `rtqmdp solve {} --out {}` to get a manifest.",
                        req.task,
                        self.dir.display()
                    )
                };
                Err(self.refused(format!(
                    "holds {} but no {MANIFEST_FILE} (written by an older rtqmdp, copied, or damaged), so it cannot be verified.{resume} {how}",
                    files.join(", ")
                )))
            }
            Contents::Manifest(m) => {
                let own = !req.explicit && m.written_by == req.command;
                if m.task != req.task || m.config_hash != req.config_hash {
                    if own {
                        return solve(format!(
                            "{} holds {}; its configuration changed, so solving again",
                            self.dir.display(),
                            m.describe()
                        ));
                    }
                    return Err(self.refused(format!(
                        "holds {}; this command needs a `{}` solve with configuration hash {}. {how}",
                        m.describe(),
                        req.task,
                        req.config_hash
                    )));
                }
                let (m, file) = match self.open_verified() {
                    Ok(x) => x,
                    Err(e) if own => return solve(format!("{e}; solving again")),
                    Err(e) => {
                        return Err(self.refused(format!("does not verify: {e}. {how}")));
                    }
                };
                if !m.converged() && !req.allow_unconverged {
                    return Err(self.refused(format!(
                        "holds {}: it did not converge. Pass --allow-unconverged to use it anyway (reported in every output), or --force to solve again over it.",
                        m.describe()
                    )));
                }
                Ok((Plan::Reuse(m), Some(file)))
            }
        }
    }

    /// The policy of `req`: reused from the folder when [`plan_use`](Self::plan_use) says so,
    /// else produced by `solve` (which must write the folder with [`write`](Self::write)),
    /// then verified and opened. `log` receives one line saying which.
    pub fn use_or_solve<E: From<PolicyError>>(
        &self,
        req: &Request<'_>,
        log: &mut dyn FnMut(&str),
        solve: impl FnOnce() -> Result<(), E>,
    ) -> Result<Reused, E> {
        let (solved_now, verified) = match self.plan(req)? {
            (Plan::Reuse(m), file) => {
                log(&format!(
                    "reusing {} (verified against its manifest; configuration hash {} matches)",
                    self.dir.display(),
                    req.config_hash
                ));
                (false, file.map(|f| (m, f)))
            }
            (Plan::Solve { reason }, _) => {
                log(&format!("{reason}; solving"));
                solve()?;
                (true, None)
            }
        };
        // the bytes used are the bytes checked: the reused file as verified, or the folder
        // just written, verified as it is read
        let (manifest, file) = match verified {
            Some(x) => x,
            None => self.open_verified()?,
        };
        if manifest.task != req.task || manifest.config_hash != req.config_hash {
            return Err(self
                .refused(format!(
                    "changed while in use: it now holds {}",
                    manifest.describe()
                ))
                .into());
        }
        if solved_now && !manifest.converged() && !req.allow_unconverged {
            return Err(self
                .refused(format!(
                    "the solve just written stopped before converging ({}). Pass --allow-unconverged to use it anyway.",
                    manifest.describe()
                ))
                .into());
        }
        Ok(Reused {
            file,
            manifest,
            solved_now,
        })
    }
}
