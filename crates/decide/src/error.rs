use std::path::PathBuf;

/// Errors of the decision makers.
#[derive(Debug, thiserror::Error)]
pub enum DecideError {
    /// A belief has no particle, or particles and weights differ in length.
    #[error("bad belief: {what}")]
    Belief {
        /// What is wrong.
        what: String,
    },
    /// V\* or π\* does not match the task's state space or action count.
    #[error("policy tables do not fit the task: {what}")]
    Shape {
        /// What is wrong.
        what: String,
    },
    /// A configuration value is out of range.
    #[error("{field}: expected {expected}, found {found}")]
    Config {
        /// The field.
        field: String,
        /// What was expected.
        expected: String,
        /// What was found.
        found: String,
    },
    /// A decision method that is not registered.
    #[error("unknown decision method {name:?}: expected one of {known}")]
    UnknownMethod {
        /// The name asked for (at most 40 characters of it).
        name: String,
        /// The registered names, comma-separated.
        known: String,
    },
    /// Opening a policy file failed.
    #[error("policy {path}: {source}")]
    Policy {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: rtqmdp_policy::PolicyError,
    },
}

pub(crate) fn bad_belief(what: impl Into<String>) -> DecideError {
    DecideError::Belief { what: what.into() }
}

pub(crate) fn bad_config(
    field: &str,
    expected: impl Into<String>,
    found: impl ToString,
) -> DecideError {
    DecideError::Config {
        field: field.into(),
        expected: expected.into(),
        found: found.to_string(),
    }
}
