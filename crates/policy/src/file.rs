use crate::read::{AlignedBytes, read_aligned, sha256_hex};
use crate::states::{DenseArrays, StateArrays, for_chunks};
use crate::{PolicyError, write_atomically};
use rtqmdp_grid::StateSpace;
use rtqmdp_mdp::ActionInfo;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

#[cfg(not(target_endian = "little"))]
compile_error!("policy files are little-endian and read in place; this target is big-endian");

const MAGIC: &[u8; 8] = b"RTQMDPPF";
/// The policy-file format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;
const PREFIX: usize = 16;
const ALIGN: usize = 64;

/// What a policy file says about itself: everything needed to interpret its arrays.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyHeader {
    /// Name of the task, e.g. `"keeper"`.
    pub task: String,
    /// The state space; the arrays are indexed by its global cell index.
    pub space: StateSpace,
    /// The actions, by index (policy codes `0..m`).
    pub actions: Vec<ActionInfo>,
    /// Hash of the model configuration the policy was solved for (16 hex digits).
    pub config_hash: String,
    /// Free-form facts about the solve (sweeps, stop reason, seconds, ...).
    #[serde(default)]
    pub solve: serde_json::Value,
}

/// Writes a policy file atomically.
///
/// Layout (little-endian): magic `RTQMDPPF`, version `u32`, header length `u32`, the header as
/// JSON, zero padding to a multiple of 64 bytes, V\* as `n` `f32`, π\* as `n` `u8`, zero padding
/// to a multiple of 4, and a CRC-32 of everything before it.
pub fn write_policy(
    path: &Path,
    header: &PolicyHeader,
    values: &[f32],
    policy: &[u8],
) -> Result<(), PolicyError> {
    let n = header.space.len();
    if values.len() != n || policy.len() != n {
        return Err(PolicyError::Shape {
            what: format!(
                "{} values and {} policy codes for a space of {n} cells",
                values.len(),
                policy.len()
            ),
        });
    }
    write_policy_from(path, header, &DenseArrays { values, policy })
}

/// [`write_policy`] from `states`, chunk by chunk (a dense copy is never held).
pub fn write_policy_from(
    path: &Path,
    header: &PolicyHeader,
    states: &dyn StateArrays,
) -> Result<(), PolicyError> {
    let n = header.space.len();
    if states.len() != n {
        return Err(PolicyError::Shape {
            what: format!("{} states for a space of {n} cells", states.len()),
        });
    }
    let json = serde_json::to_vec(header).map_err(|e| PolicyError::Shape {
        what: e.to_string(),
    })?;
    let values_at = (PREFIX + json.len()).next_multiple_of(ALIGN);
    let mut head = Vec::with_capacity(values_at);
    head.extend_from_slice(MAGIC);
    head.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    head.extend_from_slice(&(json.len() as u32).to_le_bytes());
    head.extend_from_slice(&json);
    head.resize(values_at, 0);
    let tail_pad = (values_at + 5 * n).next_multiple_of(4) - (values_at + 5 * n);
    write_atomically(path, |w| {
        let mut crc = crc32fast::Hasher::new();
        let mut put = |w: &mut dyn Write, b: &[u8]| {
            crc.update(b);
            w.write_all(b)
        };
        put(w, &head)?;
        // all values, then all codes: the states are visited twice
        for_chunks(states, 0..n, |v, _| put(w, as_bytes(v)))?;
        for_chunks(states, 0..n, |_, c| put(w, c))?;
        put(w, &[0u8; 4][..tail_pad])?;
        w.write_all(&crc.finalize().to_le_bytes())
    })
}

fn as_bytes(v: &[f32]) -> &[u8] {
    // SAFETY: f32 has no padding or invalid bit patterns; u8 has alignment 1; the target is
    // little-endian (checked at compile time), which is the file's byte order.
    unsafe { std::slice::from_raw_parts(v.as_ptr().cast::<u8>(), std::mem::size_of_val(v)) }
}

/// What [`verify_bytes`] found in the bytes of a valid policy file: the header and where the
/// arrays lie.
///
/// The ranges are byte ranges into the verified buffer; they are checked to lie inside it
/// (`values_range().end == policy_range().start`, `policy_range().end <= len - 4`).
#[derive(Debug, Clone, PartialEq)]
pub struct VerifiedLayout {
    header: PolicyHeader,
    values_at: usize,
    n: usize,
}

impl VerifiedLayout {
    /// The header, with its state space revalidated (derived fields rebuilt).
    pub fn header(&self) -> &PolicyHeader {
        &self.header
    }

    /// The header, by value.
    pub fn into_header(self) -> PolicyHeader {
        self.header
    }

    /// Number of states `n` (the length of both arrays).
    pub fn states(&self) -> usize {
        self.n
    }

    /// Byte range of V\* (`n` little-endian `f32`); starts at a multiple of 64.
    pub fn values_range(&self) -> std::ops::Range<usize> {
        self.values_at..self.values_at + 4 * self.n
    }

    /// Byte range of π\* (`n` `u8` codes), right after V\*.
    pub fn policy_range(&self) -> std::ops::Range<usize> {
        self.values_at + 4 * self.n..self.values_at + 5 * self.n
    }
}

/// Verifies the bytes of a policy file, the checks [`PolicyFile::open`] makes on its bytes:
/// magic, version, header length, header JSON, state space (revalidated), total length,
/// checksum, action count and, when `expected_config_hash` is given, the configuration hash.
///
/// `path` only names the file in errors. Every error is the one `open` returns for a file with
/// these contents; nothing is read outside `bytes` and nothing panics, whatever `bytes` hold.
///
/// # Examples
///
/// ```
/// use rtqmdp_policy::{PolicyError, verify_bytes};
/// use std::path::Path;
/// let e = verify_bytes(b"not a policy file", Path::new("x.rtqp"), None).unwrap_err();
/// assert!(matches!(e, PolicyError::NotAPolicy { .. }));
/// ```
pub fn verify_bytes(
    bytes: &[u8],
    path: &Path,
    expected_config_hash: Option<&str>,
) -> Result<VerifiedLayout, PolicyError> {
    let p = path.to_path_buf();
    if bytes.len() < PREFIX || &bytes[..8] != MAGIC {
        return Err(PolicyError::NotAPolicy { path: p });
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if version != FORMAT_VERSION {
        return Err(PolicyError::Version {
            path: p,
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().expect("4 bytes")) as usize;
    if PREFIX + json_len > bytes.len() {
        return Err(PolicyError::Truncated {
            path: p,
            len: bytes.len() as u64,
            expected: (PREFIX + json_len) as u64,
        });
    }
    let body = bytes.len() - 4;
    let stored = u32::from_le_bytes(bytes[body..].try_into().expect("4 bytes"));
    let computed = crc32fast::hash(&bytes[..body]);
    let header: Result<PolicyHeader, String> =
        serde_json::from_slice(&bytes[PREFIX..PREFIX + json_len]).map_err(|e| e.to_string());
    // A header that parses gives the expected length, which tells truncation apart from
    // corruption; a header that does not parse means corruption (the checksum says so).
    let header = match header {
        Ok(h) => h,
        Err(what) if stored == computed => return Err(PolicyError::Header { path: p, what }),
        Err(_) => {
            return Err(PolicyError::Checksum {
                path: p,
                stored,
                computed,
            });
        }
    };
    let space = header
        .space
        .clone()
        .revalidate()
        .map_err(|e| PolicyError::Header {
            path: p.clone(),
            what: e.to_string(),
        })?;
    let n = space.len();
    let values_at = (PREFIX + json_len).next_multiple_of(ALIGN);
    let expected = ((values_at + 5 * n).next_multiple_of(4) + 4) as u64;
    if bytes.len() as u64 != expected {
        return Err(PolicyError::Truncated {
            path: p,
            len: bytes.len() as u64,
            expected,
        });
    }
    if stored != computed {
        return Err(PolicyError::Checksum {
            path: p,
            stored,
            computed,
        });
    }
    if header.actions.is_empty() || header.actions.len() > rtqmdp_mdp::MAX_ACTIONS {
        return Err(PolicyError::Header {
            path: p,
            what: format!("{} actions", header.actions.len()),
        });
    }
    if let Some(expected) = expected_config_hash
        && header.config_hash != expected
    {
        return Err(PolicyError::ConfigMismatch {
            path: p,
            task: header.task.clone(),
            found: header.config_hash.clone(),
            expected: expected.to_string(),
        });
    }
    let header = PolicyHeader { space, ..header };
    Ok(VerifiedLayout {
        header,
        values_at,
        n,
    })
}

/// Largest policy file read: 2³² states (the most a state index can address) at 5 bytes a
/// state, plus 64 MiB for the header.
pub const MAX_POLICY_BYTES: u64 = 5 * (1 << 32) + (64 << 20);

/// A policy file read into memory and verified before use.
///
/// The bytes are this value's own copy, read once when it is opened: whatever happens to the
/// file afterwards (replaced, rewritten in place, truncated) changes nothing it answers and
/// cannot fault it. [`sha256`](Self::sha256) is the digest of exactly the bytes verified and
/// used, so that [`SolveFolder`](crate::SolveFolder) binds them to the folder's manifest.
pub struct PolicyFile {
    bytes: AlignedBytes,
    layout: VerifiedLayout,
    path: PathBuf,
    sha256: String,
}

impl std::fmt::Debug for PolicyFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PolicyFile")
            .field("path", &self.path)
            .field("task", &self.layout.header.task)
            .field("states", &self.layout.n)
            .finish()
    }
}

impl PolicyFile {
    /// Reads `path` into memory (a regular file only: a FIFO or a device is refused before
    /// anything is read) and verifies it: magic, version, length, checksum, header (see
    /// [`verify_bytes`]). When `expected_config_hash` is given, a file for another
    /// configuration is refused.
    pub fn open(path: &Path, expected_config_hash: Option<&str>) -> Result<Self, PolicyError> {
        let bytes = read_aligned(path, MAX_POLICY_BYTES)?;
        let layout = verify_bytes(bytes.as_slice(), path, expected_config_hash)?;
        let sha256 = sha256_hex(bytes.as_slice());
        Ok(Self {
            bytes,
            layout,
            path: path.to_path_buf(),
            sha256,
        })
    }

    /// SHA-256 of the file's bytes as read and verified (64 lowercase hex digits).
    pub fn sha256(&self) -> &str {
        &self.sha256
    }

    /// Size of the file as read, in bytes.
    pub fn len_bytes(&self) -> u64 {
        self.bytes.as_slice().len() as u64
    }

    /// Like [`open`](Self::open), also refusing a file for another task.
    pub fn open_for(path: &Path, task: &str, config_hash: &str) -> Result<Self, PolicyError> {
        let f = Self::open(path, None)?;
        let h = f.header();
        if h.task != task {
            return Err(PolicyError::TaskMismatch {
                path: path.to_path_buf(),
                found: h.task.clone(),
                expected: task.to_string(),
            });
        }
        if h.config_hash != config_hash {
            return Err(PolicyError::ConfigMismatch {
                path: path.to_path_buf(),
                task: h.task.clone(),
                found: h.config_hash.clone(),
                expected: config_hash.to_string(),
            });
        }
        Ok(f)
    }

    /// The header.
    pub fn header(&self) -> &PolicyHeader {
        &self.layout.header
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// V\* by global state index, read in place from the file's bytes.
    pub fn values(&self) -> &[f32] {
        let bytes = &self.bytes.as_slice()[self.layout.values_range()];
        // SAFETY: the range starts at a multiple of 64 and the buffer is 64-byte aligned, so
        // the pointer is aligned for f32; the slice is 4 n bytes inside the buffer (indexing checks
        // it; `verify_bytes` made sure it fits); any bit pattern is a valid f32; the target is
        // little-endian like the file.
        unsafe { std::slice::from_raw_parts(bytes.as_ptr().cast::<f32>(), self.layout.n) }
    }

    /// π\* codes by global state index.
    pub fn policy(&self) -> &[u8] {
        &self.bytes.as_slice()[self.layout.policy_range()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rtqmdp_grid::{Axis, GridSpace};

    fn sample(dir: &Path) -> (PathBuf, Vec<f32>, Vec<u8>) {
        let space = StateSpace::single(
            GridSpace::new(
                "pose",
                vec![
                    Axis::new("x", 0.0, 300.0, 100.0, false).unwrap(),
                    Axis::new("t", -180.0, 180.0, 90.0, true).unwrap(),
                ],
            )
            .unwrap(),
        );
        let n = space.len();
        let header = PolicyHeader {
            task: "toy".into(),
            space,
            actions: vec![ActionInfo::named("a"), ActionInfo::named("b")],
            config_hash: "0123456789abcdef".into(),
            solve: serde_json::Value::Null,
        };
        let values: Vec<f32> = (0..n).map(|i| i as f32 - 3.5).collect();
        let policy: Vec<u8> = (0..n).map(|i| (i % 2) as u8).collect();
        let path = dir.join("p.rtqp");
        write_policy(&path, &header, &values, &policy).unwrap();
        (path, values, policy)
    }

    #[test]
    fn verify_bytes_gives_the_layout_open_reads() {
        let dir = tempfile::tempdir().unwrap();
        let (path, values, policy) = sample(dir.path());
        let bytes = std::fs::read(&path).unwrap();
        let layout = verify_bytes(&bytes, &path, Some("0123456789abcdef")).unwrap();
        let file = PolicyFile::open(&path, None).unwrap();
        assert_eq!(layout.header(), file.header());
        assert_eq!(layout.states(), values.len());
        assert_eq!(layout.values_range().start % ALIGN, 0);
        assert_eq!(layout.values_range().end, layout.policy_range().start);
        assert!(layout.policy_range().end <= bytes.len() - 4);
        let read: Vec<f32> = bytes[layout.values_range()]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(read, values);
        assert_eq!(file.values(), &values[..]);
        assert_eq!(&bytes[layout.policy_range()], &policy[..]);
        assert_eq!(file.policy(), &policy[..]);
    }

    #[test]
    fn verify_bytes_refuses_like_open() {
        let dir = tempfile::tempdir().unwrap();
        let (path, _, _) = sample(dir.path());
        let good = std::fs::read(&path).unwrap();
        let mut cases: Vec<Vec<u8>> = vec![
            Vec::new(),
            b"RTQMDPPF".to_vec(),
            good[..good.len() - 1].to_vec(),
            good[..40].to_vec(),
        ];
        for i in [0, 8, 12, 20, good.len() - 10, good.len() - 1] {
            let mut b = good.clone();
            b[i] ^= 0x41;
            cases.push(b);
        }
        let mut longer = good.clone();
        longer.extend_from_slice(&[0; 4]);
        cases.push(longer);
        let bad = dir.path().join("bad.rtqp");
        for (k, b) in cases.iter().enumerate() {
            std::fs::write(&bad, b).unwrap();
            let from_bytes = verify_bytes(b, &bad, None).unwrap_err().to_string();
            let from_file = PolicyFile::open(&bad, None).unwrap_err().to_string();
            assert_eq!(from_bytes, from_file, "case {k}");
        }
        let e = verify_bytes(&good, &path, Some("ffffffffffffffff")).unwrap_err();
        assert!(matches!(e, PolicyError::ConfigMismatch { .. }), "{e}");
    }
}
