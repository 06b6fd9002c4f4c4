//! Real-time Q_MDP (paper eqs. 4 and 5), with an anytime mode for a hard deadline.

use crate::belief::{Belief, clean_weight};
use crate::decision::{BeliefPolicy, Choice, Decision, OptionValue, best_option};
use crate::error::{DecideError, bad_config};
use crate::solved::Solved;
use crate::task::{ParticleClass, ParticleTask, realise_motion};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};
use rtqmdp_mdp::{FINAL_CODE, Model};
use rtqmdp_world::{Motion, MotionNoise, rng_from_seed};
use std::time::{Duration, Instant};

/// Which options the voting stage keeps for the Q stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "c")]
pub enum Candidates {
    /// Every option with g ≠ 0 (the paper's implementation, §3.3).
    NonZero,
    /// The `c` options with the largest g (ties by option index), zero votes included when
    /// fewer than `c` have votes.
    Top(usize),
    /// Every walking action (and standing still unless [`StandStillRule::Never`]).
    All,
}

/// Whether standing still is a candidate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StandStillRule {
    /// Like any action: when the voting keeps it (final particles vote for it).
    Voted,
    /// Always evaluated, whatever the votes.
    Always,
    /// Never.
    Never,
}

/// Configuration of [`RealTimeQmdp`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RtConfig {
    /// Candidate selection.
    pub candidates: Candidates,
    /// Standing still as a candidate.
    pub stand_still: StandStillRule,
    /// Seed; decision k of a policy draws its successors from streams derived from
    /// `rng_from_seed(seed, k)`.
    pub seed: u64,
    /// Anytime mode: stop evaluating particles once this much time has passed since the call
    /// began (particles are then evaluated in a random order). `None`: evaluate all.
    pub deadline: Option<Duration>,
}

impl Default for RtConfig {
    fn default() -> Self {
        Self { candidates: Candidates::NonZero, stand_still: StandStillRule::Voted, seed: 0, deadline: None }
    }
}

impl RtConfig {
    /// Checks the values (`Top(c)` needs c ≥ 1).
    pub fn check(&self) -> Result<(), DecideError> {
        if self.candidates == Candidates::Top(0) {
            return Err(bad_config("candidates.c", "at least 1", 0));
        }
        Ok(())
    }
}

/// Running weighted sums of one candidate.
#[derive(Debug, Clone, Copy, Default)]
struct Acc {
    swq: f64,
    swq2: f64,
}

/// Real-time Q_MDP over particles.
///
/// 1. **Voting** (eq. 4): g(a) = Σ w δ(π\*(s(i)) = a) over the particles' cells; a final
///    particle votes for standing still, an out-of-domain particle for nothing. The
///    [`Candidates`] rule keeps options.
/// 2. **Q from particles** (eq. 5): for each candidate and particle, one successor is drawn
///    from the continuous motion model applied to the particle's own continuous state and
///    valued `R + γ V*(cell of the successor)`. Standing still is worth the final value for a
///    final particle and `step + γ V*(s)` otherwise; an out-of-domain particle contributes the
///    out-of-domain reward to every option.
///
/// The six normal draws of a particle's motion noise come from its own stream
/// (`rng_from_seed(key, i)`, key from the decision's seed) and are shared by the candidates
/// (common random numbers): each (particle, candidate) still gets one successor drawn from
/// p^a, the candidates' differences have less noise, and a particle's successors do not
/// depend on the order particles are evaluated in (so an anytime run that reaches every
/// particle gives the full result).
pub struct RealTimeQmdp<'p, T: ParticleTask> {
    solved: Solved<'p, T>,
    config: RtConfig,
    calls: u64,
    m: usize,
    nominal: Vec<Motion>,
    noise: MotionNoise,
    step: f64,
    out: f64,
    class: Vec<ParticleClass>,
    prep: Vec<T::Prep>,
    weight: Vec<f64>,
    votes: Vec<f64>,
    rank: Vec<usize>,
    cand: Vec<usize>,
    acc: Vec<Acc>,
    options: Vec<OptionValue>,
    order: Vec<u32>,
}

impl<'p, T: ParticleTask> RealTimeQmdp<'p, T> {
    /// A decision maker for `solved` with `config`.
    pub fn new(solved: Solved<'p, T>, config: RtConfig) -> Result<Self, DecideError> {
        config.check()?;
        let task = solved.task();
        let m = Model::n_actions(task);
        let world = ParticleTask::world(task);
        Ok(Self {
            solved,
            config,
            calls: 0,
            m,
            nominal: world.actions.iter().map(|a| a.motion).collect(),
            noise: world.noise,
            step: task.step_reward(),
            out: task.out_of_domain_reward(),
            class: Vec::new(),
            prep: Vec::new(),
            weight: Vec::new(),
            votes: vec![0.0; m + 1],
            rank: Vec::with_capacity(m + 1),
            cand: Vec::with_capacity(m + 1),
            acc: Vec::with_capacity(m + 1),
            options: Vec::with_capacity(m + 1),
            order: Vec::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &RtConfig {
        &self.config
    }

    /// Changes the configuration (checked).
    pub fn set_config(&mut self, config: RtConfig) -> Result<(), DecideError> {
        config.check()?;
        self.config = config;
        Ok(())
    }

    /// Restarts the random streams: the next decision is decision 0 of `seed`.
    pub fn reseed(&mut self, seed: u64) {
        self.config.seed = seed;
        self.calls = 0;
    }

    /// The solved task.
    pub fn solved(&self) -> &Solved<'p, T> {
        &self.solved
    }

    /// Decides with the configured deadline (if any).
    pub fn decide(&mut self, belief: &Belief<'_>) -> Result<Decision<'_>, DecideError> {
        let d = self.config.deadline;
        self.run(belief, d, Instant::now())
    }

    /// Anytime mode: decides within `budget` of wall time from now (voting is always
    /// complete; the Q stage evaluates particles in a random order, all candidates per
    /// particle, and stops at the deadline, at least one particle evaluated).
    pub fn decide_within(&mut self, belief: &Belief<'_>, budget: Duration) -> Result<Decision<'_>, DecideError> {
        self.run(belief, Some(budget), Instant::now())
    }

    fn run(&mut self, belief: &Belief<'_>, deadline: Option<Duration>, t0: Instant) -> Result<Decision<'_>, DecideError> {
        belief.check()?;
        let n = belief.len();
        let m = self.m;
        let task = self.solved.task();
        let policy = self.solved.policy();
        let key = rng_from_seed(self.config.seed, self.calls).next_u64();
        self.calls += 1;

        // Stage 1: classify and vote.
        self.class.clear();
        self.prep.clear();
        self.weight.clear();
        self.votes.fill(0.0);
        let mut total = 0.0;
        for (pose, &w) in belief.particles.iter().zip(belief.weights) {
            let w = clean_weight(w);
            let (class, prep) = task.prepare(pose, &belief.ball);
            match class {
                ParticleClass::OutOfDomain => {}
                ParticleClass::Final { .. } => self.votes[m] += w,
                ParticleClass::Regular { cell } => {
                    let code = policy[cell];
                    if (code as usize) < m {
                        self.votes[code as usize] += w;
                    } else if code == FINAL_CODE {
                        self.votes[m] += w;
                    }
                }
            }
            total += w;
            self.class.push(class);
            self.prep.push(prep);
            self.weight.push(w);
        }
        if !(total > 0.0 && total.is_finite()) {
            return Err(crate::error::bad_belief("no positive finite weight"));
        }
        for g in &mut self.votes {
            *g /= total;
        }
        self.select_candidates();

        // Stage 2: Q from particles.
        self.acc.clear();
        self.acc.resize(self.cand.len(), Acc::default());
        let walking = self.cand.iter().any(|&o| o < m);
        let (mut sw, mut sw2, mut evaluated) = (0.0f64, 0.0f64, 0usize);
        let anytime = deadline.is_some();
        if anytime {
            self.order.clear();
            self.order.extend(0..n as u32);
            let mut rng = rng_from_seed(key, u64::MAX);
            for i in (1..n).rev() {
                let j = rng.random_range(0..=i);
                self.order.swap(i, j);
            }
        }
        let budget = deadline.unwrap_or(Duration::MAX);
        for k in 0..n {
            if anytime && evaluated > 0 && k % 8 == 0 && t0.elapsed() >= budget {
                break;
            }
            let i = if anytime { self.order[k] as usize } else { k };
            let w = self.weight[i];
            if w == 0.0 {
                continue;
            }
            evaluated += 1;
            sw += w;
            sw2 += w * w;
            let class = self.class[i];
            let z: [f64; 6] = if walking && class != ParticleClass::OutOfDomain {
                let mut rng = rng_from_seed(key, i as u64);
                std::array::from_fn(|_| StandardNormal.sample(&mut rng))
            } else {
                [0.0; 6]
            };
            for (acc, &o) in self.acc.iter_mut().zip(&self.cand) {
                let q = match class {
                    ParticleClass::OutOfDomain => self.out,
                    ParticleClass::Final { value, .. } if o == m => value,
                    ParticleClass::Regular { cell } if o == m => self.step + self.solved.discount() * self.solved.value(cell),
                    _ => {
                        let motion = realise_motion(&self.noise, &self.nominal[o], &z);
                        self.solved.value_of(&task.successor(&self.prep[i], &motion))
                    }
                };
                acc.swq += w * q;
                acc.swq2 += w * q * q;
            }
        }
        // Evaluated only zero-weight particles? Then every particle had weight 0 — excluded above.
        self.options.clear();
        let n_eff = if sw2 > 0.0 { sw * sw / sw2 } else { 0.0 };
        for (acc, &o) in self.acc.iter().zip(&self.cand) {
            let q = acc.swq / sw;
            let var = (acc.swq2 / sw - q * q).max(0.0);
            self.options.push(OptionValue {
                choice: Choice::from_index(o, m),
                q,
                std_error: if n_eff > 0.0 { (var / n_eff).sqrt() } else { f64::NAN },
                votes: self.votes[o],
            });
        }
        let (choice, value, std_error) = match best_option(&self.options, m) {
            Some(b) => (b.choice, b.q, b.std_error),
            // No candidate: every particle is out of the domain.
            None => (Choice::StandStill, self.out, 0.0),
        };
        Ok(Decision {
            choice,
            value,
            std_error,
            options: &self.options,
            votes: &self.votes,
            particles: n,
            evaluated,
            elapsed: t0.elapsed(),
        })
    }

    /// Fills `self.cand` from the votes and the rules.
    fn select_candidates(&mut self) {
        let m = self.m;
        self.cand.clear();
        let stand = self.config.stand_still;
        let considered = |o: usize| o < m || stand != StandStillRule::Never;
        match self.config.candidates {
            Candidates::NonZero => self.cand.extend((0..=m).filter(|&o| self.votes[o] > 0.0 && considered(o))),
            Candidates::All => self.cand.extend((0..=m).filter(|&o| o < m || stand != StandStillRule::Never)),
            Candidates::Top(c) => {
                self.rank.clear();
                self.rank.extend((0..=m).filter(|&o| considered(o)));
                let votes = &self.votes;
                self.rank.sort_unstable_by(|&a, &b| votes[b].total_cmp(&votes[a]).then(a.cmp(&b)));
                self.cand.extend(self.rank.iter().take(c));
                self.cand.sort_unstable();
            }
        }
        if stand == StandStillRule::Always && !self.cand.contains(&m) {
            self.cand.push(m);
        }
    }
}

impl<T: ParticleTask> BeliefPolicy for RealTimeQmdp<'_, T> {
    fn name(&self) -> &'static str {
        "rtqmdp"
    }
    fn decide(&mut self, belief: &Belief<'_>) -> Result<Decision<'_>, DecideError> {
        RealTimeQmdp::decide(self, belief)
    }
}
