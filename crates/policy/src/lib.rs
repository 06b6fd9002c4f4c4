//! Files for solved policies and data exports.
//!
//! * [`write_policy`] / [`PolicyFile::open`] — the binary policy format: a versioned header
//!   describing the state space, the actions and a hash of the model configuration, the values
//!   V\* (`f32`) and codes π\* (`u8`), and a CRC-32; written atomically, read into memory
//!   once (never mapped: a file changed or truncated under a reader cannot change or fault it), refused with a precise [`PolicyError`] when truncated, corrupt, of another version or
//!   for another configuration. [`verify_bytes`] makes the same checks on a byte buffer.
//! * [`export_numpy`] — `value_<subspace>.npy`, `policy_<subspace>.npy` and `grid.json` for
//!   NumPy users, who need none of this code.
//! * [`npy`] — a small `.npy`/`.npz` writer (and header reader) used by the exports.
//! * [`mdp_export`] — a model as explicit CSR matrices in an `.npz` for scipy/pymdptoolbox.
//! * [`SolveFolder`] — a solve output folder as one unit: writing a complete solve with its
//!   `manifest.json` last, verifying the folder against it, and deciding whether a command may
//!   reuse a folder, solve into it, or must refuse.
//! * [`write_atomically`] — temporary file, `fsync`, rename, `fsync` of the folder: nothing is
//!   ever left half-written. The one writer of the workspace; [`faults`] injects failures.

mod atomic;
mod error;
mod export;
mod file;
mod folder;
pub mod mdp_export;
pub mod npy;
mod read;
mod states;

pub use atomic::{faults, write_atomically, write_bytes_atomically};
pub use error::PolicyError;
pub use export::{GridJson, export_numpy, export_numpy_from};
pub use file::{
    FORMAT_VERSION, MAX_POLICY_BYTES, PolicyFile, PolicyHeader, VerifiedLayout, verify_bytes,
    write_policy, write_policy_from,
};
pub use folder::{
    CHECKPOINT_FILE, Contents, GRID_FILE, MANIFEST_FILE, MANIFEST_FORMAT, Manifest, ManifestEntry,
    POLICY_FILE, Plan, Request, Reused, SOLVE_FILE, SolveFolder, SolveRecord,
};
pub use read::{file_digest, open_regular, sha256_hex};
pub use states::{CHUNK, DenseArrays, StateArrays};
