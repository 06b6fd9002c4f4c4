//! The baselines of paper §3.4, which ignore the uncertainty: take the weighted mean pose
//! (circular mean θ) as the state and act by π\* of its cell; impl 2 also stands still while
//! the particles are spread too widely.

use crate::belief::Belief;
use crate::decision::{BeliefPolicy, Choice, Decision, OptionValue};
use crate::error::{DecideError, bad_belief, bad_config};
use crate::solved::Solved;
use crate::task::{ParticleClass, ParticleTask};
use rtqmdp_filter::PoseEstimate;
use rtqmdp_mdp::Model;
use std::time::Instant;

/// The stop rule of impl 2: stand still while the standard deviation of x or of y exceeds
/// `max_std_xy` or that of θ exceeds `max_std_theta_deg` (strictly: at the threshold it acts).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StopRule {
    /// Threshold on std x and std y \[mm\] (paper: 1000).
    pub max_std_xy: f64,
    /// Threshold on std θ \[deg\] (paper: 90).
    pub max_std_theta_deg: f64,
}

impl StopRule {
    /// The paper's thresholds: 1 m in x or y, 90° in θ.
    pub const PAPER: StopRule = StopRule {
        max_std_xy: 1000.0,
        max_std_theta_deg: 90.0,
    };

    /// Whether the rule says stand still for standard deviations `std_x`, `std_y` \[mm\] and
    /// `std_theta` \[rad\].
    pub fn stops(&self, std_x: f64, std_y: f64, std_theta: f64) -> bool {
        std_x > self.max_std_xy
            || std_y > self.max_std_xy
            || std_theta.to_degrees() > self.max_std_theta_deg
    }

    /// [`stops`](Self::stops) for a pose estimate.
    pub fn stops_for(&self, e: &PoseEstimate) -> bool {
        self.stops(e.std_x, e.std_y, e.std_theta)
    }

    fn check(&self) -> Result<(), DecideError> {
        if !(self.max_std_xy.is_finite() && self.max_std_xy >= 0.0) {
            return Err(bad_config(
                "stop_rule.max_std_xy",
                "a finite number >= 0",
                self.max_std_xy,
            ));
        }
        if !(self.max_std_theta_deg.is_finite() && self.max_std_theta_deg >= 0.0) {
            return Err(bad_config(
                "stop_rule.max_std_theta_deg",
                "a finite number >= 0",
                self.max_std_theta_deg,
            ));
        }
        Ok(())
    }
}

/// Impl 1 (no stop rule) or impl 2 (with one): π\* of the mean pose's cell.
///
/// When the mean state is final, or its cell is final, the baseline stands still; when it is
/// out of the domain (the mean of a spread belief can fall into a wall) it stands still too.
/// The ball estimate is seen from the mean pose. The reported value is V\* of the cell
/// (the final value when final, the out-of-domain reward when out of the domain).
pub struct MeanPosePolicy<'p, T: ParticleTask> {
    solved: Solved<'p, T>,
    stop: Option<StopRule>,
    options: [OptionValue; 1],
    estimate: Option<PoseEstimate>,
}

impl<'p, T: ParticleTask> MeanPosePolicy<'p, T> {
    /// Impl 1: always acts by π\* of the mean pose.
    pub fn impl1(solved: Solved<'p, T>) -> Self {
        Self {
            solved,
            stop: None,
            options: [placeholder()],
            estimate: None,
        }
    }

    /// Impl 2: like impl 1, but stands still while the paper's [`StopRule::PAPER`] holds.
    pub fn impl2(solved: Solved<'p, T>) -> Self {
        Self {
            solved,
            stop: Some(StopRule::PAPER),
            options: [placeholder()],
            estimate: None,
        }
    }

    /// A mean-pose policy with any stop rule (checked).
    pub fn with_stop_rule(
        solved: Solved<'p, T>,
        stop: Option<StopRule>,
    ) -> Result<Self, DecideError> {
        if let Some(s) = &stop {
            s.check()?;
        }
        Ok(Self {
            solved,
            stop,
            options: [placeholder()],
            estimate: None,
        })
    }

    /// The stop rule, if any.
    pub fn stop_rule(&self) -> Option<StopRule> {
        self.stop
    }

    /// The pose estimate of the last decision.
    pub fn last_estimate(&self) -> Option<PoseEstimate> {
        self.estimate
    }

    /// Decides for `belief`.
    pub fn decide(
        &mut self,
        belief: &Belief<'_, T::Observation>,
    ) -> Result<Decision<'_>, DecideError> {
        let t0 = Instant::now();
        belief.check()?;
        let e = PoseEstimate::from_particles(belief.particles, belief.weights)
            .ok_or_else(|| bad_belief("no positive finite weight"))?;
        self.estimate = Some(e);
        let task = self.solved.task();
        let m = Model::n_actions(task);
        let class = task.classify_particle(&e.mean, &belief.observation);
        let (choice, value) = match class {
            ParticleClass::OutOfDomain => (Choice::StandStill, task.out_of_domain_reward()),
            ParticleClass::Final { value, .. } => (Choice::StandStill, value),
            ParticleClass::Regular { cell } => {
                let code = self.solved.policy()[cell] as usize;
                (
                    if code < m {
                        Choice::Walk(code)
                    } else {
                        Choice::StandStill
                    },
                    self.solved.value(cell),
                )
            }
        };
        let choice = match self.stop {
            Some(rule) if rule.stops_for(&e) => Choice::StandStill,
            _ => choice,
        };
        self.options[0] = OptionValue {
            choice,
            q: value,
            std_error: f64::NAN,
            votes: f64::NAN,
        };
        Ok(Decision {
            choice,
            value,
            std_error: f64::NAN,
            options: &self.options,
            votes: &[],
            particles: belief.len(),
            evaluated: belief.len(),
            elapsed: t0.elapsed(),
        })
    }
}

fn placeholder() -> OptionValue {
    OptionValue {
        choice: Choice::StandStill,
        q: f64::NAN,
        std_error: f64::NAN,
        votes: f64::NAN,
    }
}

impl<T: ParticleTask> BeliefPolicy<T::Observation> for MeanPosePolicy<'_, T> {
    fn name(&self) -> &'static str {
        if self.stop.is_some() {
            "impl2"
        } else {
            "impl1"
        }
    }
    fn decide(&mut self, belief: &Belief<'_, T::Observation>) -> Result<Decision<'_>, DecideError> {
        MeanPosePolicy::decide(self, belief)
    }
}
