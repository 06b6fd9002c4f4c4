use crate::{PolicyError, write_atomically};
use memmap2::Mmap;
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
pub fn write_policy(path: &Path, header: &PolicyHeader, values: &[f32], policy: &[u8]) -> Result<(), PolicyError> {
    let n = header.space.len();
    if values.len() != n || policy.len() != n {
        return Err(PolicyError::Shape {
            what: format!("{} values and {} policy codes for a space of {n} cells", values.len(), policy.len()),
        });
    }
    let json = serde_json::to_vec(header).map_err(|e| PolicyError::Shape { what: e.to_string() })?;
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
        put(w, as_bytes(values))?;
        put(w, policy)?;
        put(w, &[0u8; 4][..tail_pad])?;
        w.write_all(&crc.finalize().to_le_bytes())
    })
}

fn as_bytes(v: &[f32]) -> &[u8] {
    // SAFETY: f32 has no padding or invalid bit patterns; u8 has alignment 1; the target is
    // little-endian (checked at compile time), which is the file's byte order.
    unsafe { std::slice::from_raw_parts(v.as_ptr().cast::<u8>(), std::mem::size_of_val(v)) }
}

/// A policy file opened through a memory map, verified before use.
pub struct PolicyFile {
    map: Mmap,
    header: PolicyHeader,
    values_at: usize,
    n: usize,
    path: PathBuf,
}

impl std::fmt::Debug for PolicyFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PolicyFile").field("path", &self.path).field("task", &self.header.task).field("states", &self.n).finish()
    }
}

impl PolicyFile {
    /// Opens and verifies `path`: magic, version, length, checksum, header. When
    /// `expected_config_hash` is given, a file for another configuration is refused.
    pub fn open(path: &Path, expected_config_hash: Option<&str>) -> Result<Self, PolicyError> {
        let file = std::fs::File::open(path).map_err(|e| PolicyError::io(path, e))?;
        // SAFETY: the map is read-only; a policy file is replaced by rename, never rewritten in
        // place, so its contents do not change under the map.
        let map = unsafe { Mmap::map(&file) }.map_err(|e| PolicyError::io(path, e))?;
        let p = path.to_path_buf();
        if map.len() < PREFIX || &map[..8] != MAGIC {
            return Err(PolicyError::NotAPolicy { path: p });
        }
        let version = u32::from_le_bytes(map[8..12].try_into().expect("4 bytes"));
        if version != FORMAT_VERSION {
            return Err(PolicyError::Version { path: p, found: version, supported: FORMAT_VERSION });
        }
        let json_len = u32::from_le_bytes(map[12..16].try_into().expect("4 bytes")) as usize;
        if PREFIX + json_len > map.len() {
            return Err(PolicyError::Truncated {
                path: p,
                len: map.len() as u64,
                expected: (PREFIX + json_len) as u64,
            });
        }
        let body = map.len() - 4;
        let stored = u32::from_le_bytes(map[body..].try_into().expect("4 bytes"));
        let computed = crc32fast::hash(&map[..body]);
        let header: Result<PolicyHeader, String> =
            serde_json::from_slice(&map[PREFIX..PREFIX + json_len]).map_err(|e| e.to_string());
        // A header that parses gives the expected length, which tells truncation apart from
        // corruption; a header that does not parse means corruption (the checksum says so).
        let header = match header {
            Ok(h) => h,
            Err(what) if stored == computed => return Err(PolicyError::Header { path: p, what }),
            Err(_) => return Err(PolicyError::Checksum { path: p, stored, computed }),
        };
        let space = header.space.clone().revalidate().map_err(|e| PolicyError::Header { path: p.clone(), what: e.to_string() })?;
        let n = space.len();
        let values_at = (PREFIX + json_len).next_multiple_of(ALIGN);
        let expected = ((values_at + 5 * n).next_multiple_of(4) + 4) as u64;
        if map.len() as u64 != expected {
            return Err(PolicyError::Truncated { path: p, len: map.len() as u64, expected });
        }
        if stored != computed {
            return Err(PolicyError::Checksum { path: p, stored, computed });
        }
        if header.actions.is_empty() || header.actions.len() > rtqmdp_mdp::MAX_ACTIONS {
            return Err(PolicyError::Header { path: p, what: format!("{} actions", header.actions.len()) });
        }
        if let Some(expected) = expected_config_hash {
            if header.config_hash != expected {
                return Err(PolicyError::ConfigMismatch {
                    path: p,
                    task: header.task.clone(),
                    found: header.config_hash.clone(),
                    expected: expected.to_string(),
                });
            }
        }
        let header = PolicyHeader { space, ..header };
        Ok(Self { map, header, values_at, n, path: p })
    }

    /// Like [`open`](Self::open), also refusing a file for another task.
    pub fn open_for(path: &Path, task: &str, config_hash: &str) -> Result<Self, PolicyError> {
        let f = Self::open(path, None)?;
        if f.header.task != task {
            return Err(PolicyError::TaskMismatch {
                path: path.to_path_buf(),
                found: f.header.task.clone(),
                expected: task.to_string(),
            });
        }
        if f.header.config_hash != config_hash {
            return Err(PolicyError::ConfigMismatch {
                path: path.to_path_buf(),
                task: f.header.task.clone(),
                found: f.header.config_hash.clone(),
                expected: config_hash.to_string(),
            });
        }
        Ok(f)
    }

    /// The header.
    pub fn header(&self) -> &PolicyHeader {
        &self.header
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// V\* by global state index, read in place from the map.
    pub fn values(&self) -> &[f32] {
        let bytes = &self.map[self.values_at..self.values_at + 4 * self.n];
        // SAFETY: `values_at` is a multiple of 64 and the map is page-aligned, so the pointer is
        // aligned for f32; the length is 4 n bytes inside the map (checked in `open`); any bit
        // pattern is a valid f32; the target is little-endian like the file.
        unsafe { std::slice::from_raw_parts(bytes.as_ptr().cast::<f32>(), self.n) }
    }

    /// π\* codes by global state index.
    pub fn policy(&self) -> &[u8] {
        &self.map[self.values_at + 4 * self.n..self.values_at + 5 * self.n]
    }
}
