//! Real-time Q_MDP (paper eqs. 4 and 5), with an anytime mode for a hard deadline.

use crate::belief::{Belief, clean_weight};
use crate::decision::{BeliefPolicy, Choice, Decision, OptionValue, best_option};
use crate::error::{DecideError, bad_config};
use crate::normals::{NormalTable, six_normals};
use crate::solved::Solved;
use crate::task::{MotionFactors, ParticleBatch, ParticleClass, ParticleTask};
use rand::RngExt;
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

/// Whether standing still is a candidate. Its value needs no sampling (N additions), so the
/// default is [`StandStillRule::Always`]: with a wide belief standing still often beats every
/// walking action (the paper's Fig. 6 robot waits), even when no particle is final and so
/// none votes for it.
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
        Self {
            candidates: Candidates::NonZero,
            stand_still: StandStillRule::Always,
            seed: 0,
            deadline: None,
        }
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
///    final particle and `R(s, s) + γ V*(s)` otherwise (the step and any cost of staying in s); an out-of-domain particle contributes the
///    out-of-domain reward to every option.
///
/// Decision k of a policy draws from one stream, `rng_from_seed(seed, k)`: six standard
/// normals per particle (two `u64`s through a quantile table, see `normals.rs`: unit
/// variance, tails cut at ≈ ±3.6σ), in particle order, during the voting stage. A particle's draws are
/// shared by the candidates (common random numbers): each (particle, candidate) still gets one
/// successor drawn from p^a, the candidates' differences have less noise, and a particle's
/// successors do not depend on the order the Q stage visits particles in (so an anytime run
/// that reaches every particle gives the full result, and one cut short evaluates exactly the
/// successors the full run would have for those particles).
pub struct RealTimeQmdp<'p, T: ParticleTask> {
    solved: Solved<'p, T>,
    config: RtConfig,
    calls: u64,
    m: usize,
    nominal: Vec<Motion>,
    noise: MotionNoise,
    out: f64,
    /// Per particle after voting (anytime mode only; the full computation sums as it
    /// classifies): prepared state, motion factors, weight (0 for unusable
    /// weights), value of standing still (the out-of-domain reward for an out-of-domain
    /// particle), whether walking is sampled (false: out of the domain, or weight 0).
    preps: Vec<T::Prep>,
    factors: Vec<MotionFactors>,
    weights: Vec<f64>,
    stand: Vec<f64>,
    walk: Vec<bool>,
    /// The walking particles of the block being evaluated, with their weights and the
    /// successors of one candidate.
    batch: T::Batch,
    /// The task's classification tables.
    tables: T::Tables,
    batch_w: Vec<f64>,
    /// Successor values of up to four candidates.
    q: Vec<f64>,
    votes: Vec<f64>,
    rank: Vec<usize>,
    cand: Vec<usize>,
    acc: Vec<Acc>,
    options: Vec<OptionValue>,
    order: Vec<u32>,
    /// The quantile table of the motion-noise draws.
    normals: NormalTable,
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
            out: task.out_of_domain_reward(),
            preps: Vec::new(),
            factors: Vec::new(),
            weights: Vec::new(),
            stand: Vec::new(),
            walk: Vec::new(),
            batch: T::Batch::default(),
            tables: task.tables(),
            batch_w: Vec::new(),
            q: Vec::new(),
            votes: vec![0.0; m + 1],
            rank: Vec::with_capacity(m + 1),
            cand: Vec::with_capacity(m + 1),
            acc: Vec::with_capacity(m + 1),
            options: Vec::with_capacity(m + 1),
            order: Vec::new(),
            normals: NormalTable::get(),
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
        self.reseed_at(seed, 0);
    }

    /// Sets the random streams so that the next decision is decision `k` of `seed` (it draws
    /// from `rng_from_seed(seed, k)`), whatever came before: a server that calls this with the
    /// index of each request gives every reply independently of the earlier requests.
    pub fn reseed_at(&mut self, seed: u64, k: u64) {
        self.config.seed = seed;
        self.calls = k;
    }

    /// The solved task.
    pub fn solved(&self) -> &Solved<'p, T> {
        &self.solved
    }

    /// Gives back the memory of the per-particle scratch beyond room for `particles`
    /// particles (a server calls it after a large belief, so that one large request does not
    /// keep its memory for the life of the decision maker). Decisions are unchanged: the
    /// scratch is refilled from the belief on every call.
    pub fn shrink_to(&mut self, particles: usize) {
        fn shrink<X>(v: &mut Vec<X>, n: usize) {
            v.truncate(n);
            v.shrink_to(n);
        }
        shrink(&mut self.preps, particles);
        shrink(&mut self.factors, particles);
        shrink(&mut self.weights, particles);
        shrink(&mut self.stand, particles);
        shrink(&mut self.walk, particles);
        shrink(&mut self.batch_w, particles);
        shrink(&mut self.order, particles);
        shrink(&mut self.q, 4 * particles);
        self.batch.shrink_to(particles);
    }

    /// Particles the per-particle scratch holds without allocating: the largest capacity
    /// among its buffers (what [`shrink_to`](Self::shrink_to) bounds).
    pub fn capacity(&self) -> usize {
        [
            self.preps.capacity(),
            self.factors.capacity(),
            self.weights.capacity(),
            self.stand.capacity(),
            self.walk.capacity(),
            self.batch_w.capacity(),
            self.order.capacity(),
            self.q.capacity() / 4,
            self.batch.capacity(),
        ]
        .into_iter()
        .max()
        .unwrap_or(0)
    }

    /// Decides with the configured deadline (if any).
    pub fn decide(
        &mut self,
        belief: &Belief<'_, T::Observation>,
    ) -> Result<Decision<'_>, DecideError> {
        let d = self.config.deadline;
        self.run(belief, d, Instant::now())
    }

    /// Anytime mode: decides within `budget` of wall time from now. Voting is always complete;
    /// the Q stage evaluates particles in a random order, all candidates per particle, checks
    /// the clock every 8 particles and stops at the deadline (at least one particle
    /// evaluated). The value and standard error are those of the evaluated particles.
    pub fn decide_within(
        &mut self,
        belief: &Belief<'_, T::Observation>,
        budget: Duration,
    ) -> Result<Decision<'_>, DecideError> {
        self.run(belief, Some(budget), Instant::now())
    }

    fn run(
        &mut self,
        belief: &Belief<'_, T::Observation>,
        deadline: Option<Duration>,
        t0: Instant,
    ) -> Result<Decision<'_>, DecideError> {
        belief.check()?;
        let n = belief.len();
        let m = self.m;
        let task = self.solved.task();
        let policy = self.solved.policy();
        let gamma = self.solved.discount();
        let mut rng = rng_from_seed(self.config.seed, self.calls);
        self.calls += 1;

        // Stage 1: classify, vote, value standing still, draw the noise. Walking particles
        // go straight into the batch in particle order (the full computation), or are kept
        // per particle for the anytime order.
        let anytime = deadline.is_some();
        let ctx = task.context(&belief.observation);
        self.preps.clear();
        self.factors.clear();
        self.weights.clear();
        self.stand.clear();
        self.walk.clear();
        self.batch.clear();
        self.batch_w.clear();
        self.votes.fill(0.0);
        let mut total = 0.0;
        // The full computation's stage-2 sums over every particle, accumulated here in
        // particle order (the same operations as the anytime loop below): Σw, Σw², Σw q and
        // Σw q² of standing still, the out-of-domain weight, the particles with weight.
        let (mut f_sw, mut f_sw2, mut f_q, mut f_q2, mut f_out, mut f_eval) =
            (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64, 0usize);
        for (pose, &w) in belief.particles.iter().zip(belief.weights) {
            let w = clean_weight(w);
            let (class, prep) = task.prepare_with(pose, &ctx, &self.tables);
            let stand = match class {
                ParticleClass::OutOfDomain => self.out,
                ParticleClass::Final { value, .. } => {
                    self.votes[m] += w;
                    value
                }
                ParticleClass::Regular { cell } => {
                    let code = policy[cell];
                    if (code as usize) < m {
                        self.votes[code as usize] += w;
                    } else if code == FINAL_CODE {
                        self.votes[m] += w;
                    }
                    task.stand_still_reward(cell) + gamma * self.solved.value(cell)
                }
            };
            let walk = w > 0.0 && class != ParticleClass::OutOfDomain;
            let factors = if walk {
                let z = six_normals(&mut rng, &self.normals);
                MotionFactors::new(&self.noise, &z)
            } else {
                MotionFactors::default()
            };
            total += w;
            if anytime {
                self.preps.push(prep);
                self.factors.push(factors);
                self.weights.push(w);
                self.stand.push(stand);
                self.walk.push(walk);
            } else if w != 0.0 {
                f_eval += 1;
                f_sw += w;
                f_sw2 += w * w;
                f_q += w * stand;
                f_q2 += w * stand * stand;
                if walk {
                    self.batch.push(&prep, &factors);
                    self.batch_w.push(w);
                } else {
                    f_out += w;
                }
            }
        }
        if !(total > 0.0 && total.is_finite()) {
            return Err(crate::error::bad_belief("no positive finite weight"));
        }
        for g in &mut self.votes {
            *g /= total;
        }
        self.select_candidates();

        // Stage 2: Q from particles. Standing still (if a candidate) is the last entry of
        // `cand`; walking candidates come first. Particles are evaluated in blocks (all of
        // them at once, or 8 at a time in the anytime order); per block, one pass over its
        // walking particles per candidate. Every sum runs in particle (or anytime) order.
        let n_walk = self.cand.iter().filter(|&&o| o < m).count();
        let stand_cand = n_walk < self.cand.len();
        self.acc.clear();
        self.acc.resize(self.cand.len(), Acc::default());
        let (mut sw, mut sw2, mut out_w, mut evaluated) = (0.0f64, 0.0f64, 0.0f64, 0usize);
        if !anytime {
            (sw, sw2, out_w, evaluated) = (f_sw, f_sw2, f_out, f_eval);
            if stand_cand {
                self.acc[n_walk] = Acc {
                    swq: f_q,
                    swq2: f_q2,
                };
            }
        }
        if anytime {
            self.order.clear();
            self.order.extend(0..n as u32);
            for i in (1..n).rev() {
                let j = rng.random_range(0..=i);
                self.order.swap(i, j);
            }
        }
        let budget = deadline.unwrap_or(Duration::MAX);
        let block = if anytime { 8 } else { n.max(1) };
        if self.q.len() < 4 * block {
            self.q.resize(4 * block, 0.0);
        }
        let mut k = 0;
        while k < n {
            if anytime && evaluated > 0 && t0.elapsed() >= budget {
                break;
            }
            let end = (k + block).min(n);
            if anytime {
                self.batch.clear();
                self.batch_w.clear();
            }
            for kk in (k..end).filter(|_| anytime) {
                let i = self.order[kk] as usize;
                let w = self.weights[i];
                if w == 0.0 {
                    continue;
                }
                evaluated += 1;
                sw += w;
                sw2 += w * w;
                if stand_cand {
                    let a = &mut self.acc[n_walk];
                    let q = self.stand[i];
                    a.swq += w * q;
                    a.swq2 += w * q * q;
                }
                if !self.walk[i] {
                    out_w += w;
                } else if anytime {
                    self.batch.push(&self.preps[i], &self.factors[i]);
                    self.batch_w.push(w);
                }
            }
            k = end;
            let len = self.batch_w.len();
            if len == 0 {
                continue;
            }
            // Up to four candidates at a time: their values, then one pass accumulating all
            // four (independent sums, each still in particle order).
            let q = &mut self.q[..4 * len];
            let solved = self.solved;
            for (accs, cands) in self.acc[..n_walk]
                .chunks_mut(4)
                .zip(self.cand[..n_walk].chunks(4))
            {
                for (g, &o) in cands.iter().enumerate() {
                    task.batch_values(
                        &mut self.batch,
                        &ctx,
                        &self.nominal[o],
                        solved.table(),
                        &mut q[g * len..(g + 1) * len],
                    );
                }
                let mut s = [(0.0f64, 0.0f64); 4];
                for (s, a) in s.iter_mut().zip(accs.iter()) {
                    *s = (a.swq, a.swq2);
                }
                let (q0, rest) = q.split_at(len);
                let (q1, rest) = rest.split_at(len);
                let (q2, q3) = rest.split_at(len);
                match cands.len() {
                    4 => {
                        for j in 0..len {
                            let w = self.batch_w[j];
                            for (s, qv) in s.iter_mut().zip([q0[j], q1[j], q2[j], q3[j]]) {
                                s.0 += w * qv;
                                s.1 += w * qv * qv;
                            }
                        }
                    }
                    g => {
                        for (j, &w) in self.batch_w.iter().enumerate() {
                            for (s, qv) in s.iter_mut().zip([q0[j], q1[j], q2[j]]).take(g) {
                                s.0 += w * qv;
                                s.1 += w * qv * qv;
                            }
                        }
                    }
                }
                for (a, s) in accs.iter_mut().zip(s) {
                    (a.swq, a.swq2) = s;
                }
            }
        }
        for acc in &mut self.acc[..n_walk] {
            acc.swq += out_w * self.out;
            acc.swq2 += out_w * self.out * self.out;
        }
        self.options.clear();
        let n_eff = if sw2 > 0.0 { sw * sw / sw2 } else { 0.0 };
        for (acc, &o) in self.acc.iter().zip(&self.cand) {
            let q = acc.swq / sw;
            let var = (acc.swq2 / sw - q * q).max(0.0);
            self.options.push(OptionValue {
                choice: Choice::from_index(o, m),
                q,
                std_error: if n_eff > 0.0 {
                    (var / n_eff).sqrt()
                } else {
                    f64::NAN
                },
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

    /// Fills `self.cand` from the votes and the rules: walking actions in index order, then
    /// standing still if it is a candidate.
    fn select_candidates(&mut self) {
        let m = self.m;
        self.cand.clear();
        let stand = self.config.stand_still;
        let considered = |o: usize| o < m || stand != StandStillRule::Never;
        match self.config.candidates {
            Candidates::NonZero => self
                .cand
                .extend((0..=m).filter(|&o| self.votes[o] > 0.0 && considered(o))),
            Candidates::All => self.cand.extend((0..=m).filter(|&o| considered(o))),
            Candidates::Top(c) => {
                self.rank.clear();
                self.rank.extend((0..=m).filter(|&o| considered(o)));
                let votes = &self.votes;
                self.rank
                    .sort_unstable_by(|&a, &b| votes[b].total_cmp(&votes[a]).then(a.cmp(&b)));
                self.cand.extend(self.rank.iter().take(c));
                self.cand.sort_unstable();
            }
        }
        if stand == StandStillRule::Always && self.cand.last() != Some(&m) {
            self.cand.push(m);
        }
    }
}

impl<T: ParticleTask> BeliefPolicy<T::Observation> for RealTimeQmdp<'_, T> {
    fn name(&self) -> &'static str {
        "rtqmdp"
    }
    fn decide(&mut self, belief: &Belief<'_, T::Observation>) -> Result<Decision<'_>, DecideError> {
        RealTimeQmdp::decide(self, belief)
    }
    fn reseed_at(&mut self, seed: u64, k: u64) {
        RealTimeQmdp::reseed_at(self, seed, k)
    }
    fn shrink_to(&mut self, particles: usize) {
        RealTimeQmdp::shrink_to(self, particles)
    }
    fn capacity(&self) -> usize {
        RealTimeQmdp::capacity(self)
    }
}
