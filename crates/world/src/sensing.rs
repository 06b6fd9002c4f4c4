//! The sensor messages a robot produces and a localiser consumes: camera detections and
//! odometry. They live here, in the world's vocabulary, so the simulator writes them and the
//! filter reads them without either owning the other (a real robot's driver writes them too).

use crate::Motion;

/// What a detection is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Target {
    /// Landmark `i` of [`World::landmarks`](crate::World::landmarks).
    Landmark(usize),
    /// The ball.
    Ball,
}

/// One camera detection: identity, bearing in the robot frame and distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// What was seen.
    pub target: Target,
    /// Bearing in the robot frame \[rad\], positive to the left.
    pub bearing: f64,
    /// Distance \[mm\].
    pub distance: f64,
}

/// Odometry of one sub-step of an action: the control of a localiser's motion update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Odometry {
    /// Commanded displacement of this sub-step, in the robot frame at its start.
    pub delta: Motion,
    /// Fraction of one action this sub-step covers, in `(0, 1]` (scales the noise so that the
    /// sub-steps of an action add up to one action's noise).
    pub fraction: f64,
}
