//! What a decision maker is given: weighted particles of the pose and the task's own
//! observation (the keeper's ball estimate, say).

use crate::error::{DecideError, bad_belief};
use rtqmdp_world::Pose;

/// A particle belief: poses with weights (not necessarily normalised) and an observation `O`
/// that is the same for every particle — the task's
/// [`Observation`](crate::ParticleTask::Observation) (the keeper's ball estimate; `()` for a
/// task without one).
///
/// Non-finite or negative weights count as 0, as in the filter.
///
/// # Examples
///
/// ```
/// use rtqmdp_decide::Belief;
/// use rtqmdp_world::Pose;
/// let poses = [Pose { x: 0.0, y: 0.0, theta: 0.0 }];
/// let belief = Belief::poses(&poses, &[1.0]);
/// assert!(belief.check().is_ok());
/// ```
#[derive(Debug, Clone, Copy)]
pub struct Belief<'a, O = ()> {
    /// Particle poses.
    pub particles: &'a [Pose],
    /// One weight per particle.
    pub weights: &'a [f64],
    /// The task's observation, common to all particles.
    pub observation: O,
}

impl<'a> Belief<'a, ()> {
    /// A belief of poses alone, for a task without an observation.
    pub fn poses(particles: &'a [Pose], weights: &'a [f64]) -> Self {
        Self::new(particles, weights, ())
    }
}

impl<'a, O> Belief<'a, O> {
    /// A belief from particles, weights and the task's observation.
    pub fn new(particles: &'a [Pose], weights: &'a [f64], observation: O) -> Self {
        Self {
            particles,
            weights,
            observation,
        }
    }

    /// The current particles of a localiser (any filter kind) with the task's observation.
    pub fn from_filter<L: rtqmdp_filter::Localiser + ?Sized>(
        filter: &'a L,
        observation: O,
    ) -> Self {
        Self {
            particles: filter.particles(),
            weights: filter.weights(),
            observation,
        }
    }

    /// Number of particles N.
    pub fn len(&self) -> usize {
        self.particles.len()
    }

    /// True when there is no particle.
    pub fn is_empty(&self) -> bool {
        self.particles.is_empty()
    }

    /// Checks the shape (no allocation): at least one particle, one weight per particle.
    pub fn check(&self) -> Result<(), DecideError> {
        if self.particles.is_empty() {
            return Err(bad_belief("no particle"));
        }
        if self.particles.len() != self.weights.len() {
            return Err(bad_belief(format!(
                "{} particles but {} weights",
                self.particles.len(),
                self.weights.len()
            )));
        }
        Ok(())
    }
}

/// A weight as the decision makers use it: non-finite and negative weights are 0.
#[inline]
pub(crate) fn clean_weight(w: f64) -> f64 {
    // (the same as `w.is_finite() && w > 0.0`: NaN fails both tests, ±∞ one of them)
    if w > 0.0 && w < f64::INFINITY { w } else { 0.0 }
}
