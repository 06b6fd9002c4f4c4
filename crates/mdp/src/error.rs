/// Errors of the MDP interface, the solver and its checkpoints.
#[derive(Debug, thiserror::Error)]
pub enum MdpError {
    /// The model has more actions than the `u8` policy codes can hold, or none.
    #[error("a model needs between 1 and {max} actions, this one has {got}")]
    ActionCount {
        /// Largest supported number of actions.
        max: usize,
        /// Number of actions of the model.
        got: usize,
    },
    /// A solver parameter is out of range.
    #[error("solver parameter `{field}`: expected {expected}, got {got}")]
    BadParameter {
        /// The parameter's name.
        field: &'static str,
        /// What was expected.
        expected: &'static str,
        /// The value found.
        got: String,
    },
    /// A successor distribution or a terminal value is malformed.
    #[error("model error at state {state}, action {action}: {what}")]
    BadModel {
        /// Global state index.
        state: usize,
        /// Action index.
        action: usize,
        /// What is wrong.
        what: String,
    },
    /// Starting values have the wrong length or contain non-finite numbers.
    #[error("initial values: {0}")]
    BadStart(String),
    /// A checkpoint file could not be read or written.
    #[error("checkpoint `{path}`: {what}")]
    Checkpoint {
        /// The file.
        path: String,
        /// What went wrong.
        what: String,
    },
    /// An observer asked the solver to stop with an error.
    #[error("observer failed: {0}")]
    Observer(String),
    /// An input exceeds a resource limit of this machine (threads, memory).
    #[error("{field}: {what}")]
    Limit {
        /// The input at fault (`--threads`, `threads`, `grid`, …).
        field: String,
        /// What is exceeded, and the limit.
        what: String,
    },
    /// The thread pool could not be created.
    #[error("thread pool: {0}")]
    ThreadPool(String),
}
