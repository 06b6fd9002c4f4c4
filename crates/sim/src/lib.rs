//! The world simulator for the keeper and the localisation scenario runner.
//!
//! [`Simulator`] holds the true pose and steps actions frame by frame: noisy walking motion,
//! wall collisions, the panning head and camera detections. [`localize`] runs a seeded
//! localisation scenario with a particle filter and writes its CSV and snapshots.

pub mod localize;
mod sim;

pub use sim::{Frame, HeadMode, Simulator, StepOutcome};

/// Errors of the simulator and the scenario runner.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A pose given to the simulator is not free (or not finite).
    #[error("pose ({x} mm, {y} mm) is not free for the robot disc")]
    NotFree {
        /// x \[mm\].
        x: f64,
        /// y \[mm\].
        y: f64,
    },
    /// A scenario names an action the world does not have.
    #[error("{path}: unknown action {name:?}")]
    UnknownAction {
        /// Field path, e.g. `script[2]`.
        path: String,
        /// The name.
        name: String,
    },
    /// A scenario value is out of range.
    #[error("{path}: expected {expected}, found {found}")]
    InvalidScenario {
        /// Field path.
        path: String,
        /// What was expected.
        expected: String,
        /// What was found.
        found: String,
    },
    /// Writing an output failed.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// Drawing a plot failed.
    #[error(transparent)]
    Plot(#[from] rtqmdp_plot::PlotError),
}
