use std::path::PathBuf;

/// Errors reading or writing policy files and exports. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// An operating-system error on a file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file does not start with the policy-file magic bytes.
    #[error("{path}: not an rtqmdp policy file (bad magic bytes)")]
    NotAPolicy {
        /// The file.
        path: PathBuf,
    },
    /// The file is of a format version this build cannot read.
    #[error("{path}: policy format version {found}, this build reads version {supported}")]
    Version {
        /// The file.
        path: PathBuf,
        /// Version in the file.
        found: u32,
        /// Version this build reads.
        supported: u32,
    },
    /// The file is shorter or longer than its header says.
    #[error("{path}: truncated or padded: {len} bytes, the header implies {expected}")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Actual length.
        len: u64,
        /// Length implied by the header.
        expected: u64,
    },
    /// The checksum does not match the contents.
    #[error(
        "{path}: checksum mismatch (stored {stored:08x}, computed {computed:08x}): the file is corrupt"
    )]
    Checksum {
        /// The file.
        path: PathBuf,
        /// Checksum stored in the file.
        stored: u32,
        /// Checksum of the contents.
        computed: u32,
    },
    /// The header is not valid.
    #[error("{path}: bad header: {what}")]
    Header {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// The file was solved for another model configuration.
    #[error(
        "{path}: solved for configuration {found} of task `{task}`, but this run's configuration is {expected}; re-solve or pass the matching config"
    )]
    ConfigMismatch {
        /// The file.
        path: PathBuf,
        /// Task named in the file.
        task: String,
        /// Hash in the file.
        found: String,
        /// Hash expected by the caller.
        expected: String,
    },
    /// The file is for another task.
    #[error("{path}: a policy for task `{found}`, expected `{expected}`")]
    TaskMismatch {
        /// The file.
        path: PathBuf,
        /// Task in the file.
        found: String,
        /// Task expected.
        expected: String,
    },
    /// A file of a solve folder does not verify against the folder's manifest.
    #[error("{path}: {problem}")]
    BadFolder {
        /// The first bad file (or the manifest).
        path: PathBuf,
        /// What is wrong with it.
        problem: String,
    },
    /// A command refuses to use or overwrite a folder it did not create.
    #[error("{dir} {message}")]
    Refused {
        /// The folder.
        dir: PathBuf,
        /// What the folder holds and how to proceed.
        message: String,
    },
    /// A file a reader must read is not a regular file (a FIFO, a device, a folder, …).
    #[error("{path}: {kind}, not a regular file")]
    NotRegular {
        /// The file.
        path: PathBuf,
        /// What it is instead.
        kind: &'static str,
    },
    /// Arrays given to a writer do not match the state space.
    #[error("{what}")]
    Shape {
        /// What does not match.
        what: String,
    },
}

impl PolicyError {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        PolicyError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}
