//! Decisions and the policy interface over particle beliefs.

use crate::belief::Belief;
use crate::error::DecideError;
use std::time::Duration;

/// What to do for the next time step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Choice {
    /// Walking action `0..m`.
    Walk(usize),
    /// Stand still (costs the time step; not one of the m actions).
    StandStill,
}

impl Choice {
    /// The action index, `None` for standing still (what the simulator takes).
    pub fn action(self) -> Option<usize> {
        match self {
            Choice::Walk(a) => Some(a),
            Choice::StandStill => None,
        }
    }

    /// Option index: `a` for `Walk(a)`, `m` for standing still.
    #[inline]
    pub fn index(self, m: usize) -> usize {
        match self {
            Choice::Walk(a) => a,
            Choice::StandStill => m,
        }
    }

    /// Inverse of [`index`](Self::index).
    #[inline]
    pub fn from_index(i: usize, m: usize) -> Self {
        if i >= m {
            Choice::StandStill
        } else {
            Choice::Walk(i)
        }
    }
}

/// One option a decision maker considered.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OptionValue {
    /// The option.
    pub choice: Choice,
    /// Its Q_MDP value (estimated, for real-time Q_MDP).
    pub q: f64,
    /// Standard error of `q` over the evaluated particles (0 when exact; NaN when not known).
    pub std_error: f64,
    /// Its share of the votes g (normalised to the total weight).
    pub votes: f64,
}

/// A decision, borrowing the decision maker's buffers (no allocation per call).
#[derive(Debug, Clone, Copy)]
pub struct Decision<'a> {
    /// What to do.
    pub choice: Choice,
    /// Value of the choice (Q_MDP for the Q_MDP makers, V\* of the mean pose's cell for the
    /// baselines; the out-of-domain reward when nothing better is known).
    pub value: f64,
    /// Standard error of `value` (0 when exact; NaN when not applicable).
    pub std_error: f64,
    /// The options considered, in evaluation order.
    pub options: &'a [OptionValue],
    /// Votes g per option index (`0..m` walking actions, `m` standing still), normalised to
    /// the total weight; empty for decision makers that do not vote.
    pub votes: &'a [f64],
    /// Particles in the belief.
    pub particles: usize,
    /// Particles whose successors were evaluated (fewer than `particles` only when an anytime
    /// deadline cut the evaluation short).
    pub evaluated: usize,
    /// Wall time of the call.
    pub elapsed: Duration,
}

impl Decision<'_> {
    /// Number of walking actions with a positive vote.
    pub fn voted_actions(&self) -> usize {
        let m = self.votes.len().saturating_sub(1);
        self.votes[..m].iter().filter(|&&g| g > 0.0).count()
    }

    /// The value of `choice` if it was considered.
    pub fn q_of(&self, choice: Choice) -> Option<f64> {
        self.options
            .iter()
            .find(|o| o.choice == choice)
            .map(|o| o.q)
    }

    /// An owned copy (allocates; for logs and experiment outputs).
    pub fn to_owned(&self) -> OwnedDecision {
        OwnedDecision {
            choice: self.choice,
            value: self.value,
            std_error: self.std_error,
            options: self.options.to_vec(),
            votes: self.votes.to_vec(),
            particles: self.particles,
            evaluated: self.evaluated,
            elapsed_us: self.elapsed.as_secs_f64() * 1e6,
        }
    }
}

/// An owned [`Decision`], serialisable.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OwnedDecision {
    /// What to do.
    pub choice: Choice,
    /// Value of the choice.
    pub value: f64,
    /// Its standard error.
    pub std_error: f64,
    /// Options considered.
    pub options: Vec<OptionValue>,
    /// Votes per option index.
    pub votes: Vec<f64>,
    /// Particles in the belief.
    pub particles: usize,
    /// Particles evaluated.
    pub evaluated: usize,
    /// Wall time \[µs\].
    pub elapsed_us: f64,
}

/// A decision maker over particle beliefs (the `action(policy, b)` of POMDPs.jl): real-time
/// Q_MDP, exact Q_MDP, the mean-pose baselines. Implementations reuse their own buffers, so a
/// call does not allocate once they have seen a belief of the same size.
///
/// `O` is the belief's observation (the task's
/// [`Observation`](crate::ParticleTask::Observation): the keeper's ball estimate, `()` for the
/// return task).
pub trait BeliefPolicy<O = ()> {
    /// Short name for logs (`"rtqmdp"`, `"exact"`, `"impl1"`, `"impl2"`).
    fn name(&self) -> &'static str;

    /// Decides for `belief`.
    fn decide(&mut self, belief: &Belief<'_, O>) -> Result<Decision<'_>, DecideError>;

    /// Decides and returns only the action for the simulator (`None` = stand still); a bad
    /// belief also stands still.
    fn act(&mut self, belief: &Belief<'_, O>) -> Option<usize> {
        self.decide(belief).ok().and_then(|d| d.choice.action())
    }

    /// Makes the next decision draw its random numbers as decision `k` of `seed` (real-time
    /// Q_MDP's streams); nothing for a decision maker that draws none (the default).
    fn reseed_at(&mut self, _seed: u64, _k: u64) {}

    /// Gives back the memory of per-particle buffers beyond room for `particles` particles
    /// (nothing by default).
    fn shrink_to(&mut self, _particles: usize) {}

    /// Particles the per-particle buffers hold without allocating (0 by default: none kept).
    fn capacity(&self) -> usize {
        0
    }
}

/// Picks the best option: highest value; ties go to standing still, then to the lowest action
/// index (so that the choice does not depend on evaluation order).
pub(crate) fn best_option(options: &[OptionValue], m: usize) -> Option<&OptionValue> {
    let key = |o: &OptionValue| {
        let i = o.choice.index(m);
        // standing still first on ties, then low action indices
        if i == m { 0 } else { i + 1 }
    };
    options
        .iter()
        .fold(None, |best: Option<&OptionValue>, o| match best {
            None => Some(o),
            Some(b) if o.q > b.q || (o.q == b.q && key(o) < key(b)) => Some(o),
            Some(b) => Some(b),
        })
}
