//! Exact Q_MDP (paper eq. 1) from the particle histogram with the discrete P and R: the
//! reference real-time Q_MDP is measured against.

use crate::belief::{Belief, clean_weight};
use crate::decision::{BeliefPolicy, Choice, Decision, OptionValue, best_option};
use crate::error::{DecideError, bad_belief};
use crate::solved::Solved;
use crate::task::{ParticleClass, ParticleTask};
use rtqmdp_mdp::{FINAL_CODE, Model, Successor};
use std::time::Instant;

/// Exact Q_MDP: `Q(B, a) = Σ_s B(s) Σ_s' P^a_{ss'} [R^a_{ss'} + γ V*(s')]` over the distinct
/// cells of the particles (B the weight histogram, eq. 3), for every walking action and
/// standing still.
///
/// Particles are classified as in [`RealTimeQmdp`](crate::RealTimeQmdp): an out-of-domain
/// particle contributes the out-of-domain reward to every option; a final particle its final
/// value to standing still and its cell's `Σ P [R + γV*]` to walking; any other particle
/// `R(s, s) + γ V*(s)` (the step and any cost of staying in s) to standing still.
pub struct ExactQmdp<'p, T: ParticleTask> {
    solved: Solved<'p, T>,
    m: usize,
    out: f64,
    out_value: f64,
    hist: Vec<(usize, f64)>,
    q: Vec<f64>,
    votes: Vec<f64>,
    options: Vec<OptionValue>,
    cells: usize,
}

impl<'p, T: ParticleTask> ExactQmdp<'p, T> {
    /// The exact decision maker for `solved`.
    pub fn new(solved: Solved<'p, T>) -> Self {
        let task = solved.task();
        let m = Model::n_actions(task);
        Self {
            solved,
            m,
            out: task.out_of_domain_reward(),
            out_value: Model::out_of_domain_value(task) as f64,
            hist: Vec::new(),
            q: vec![0.0; m + 1],
            votes: vec![0.0; m + 1],
            options: Vec::with_capacity(m + 1),
            cells: 0,
        }
    }

    /// Distinct cells of the last belief.
    pub fn last_cells(&self) -> usize {
        self.cells
    }

    /// `Σ_s' P^a_{ss'} [R^a_{ss'} + γ V*(s')]` of one cell and action (f64 sums in the model's
    /// successor order).
    pub fn cell_q(&self, cell: usize, a: usize) -> f64 {
        let task = self.solved.task();
        let (v, g, ov) = (self.solved.values(), self.solved.discount(), self.out_value);
        let mut acc = 0.0f64;
        Model::successors(task, cell, a, &mut |succ, p, r| {
            let next = match succ {
                Successor::State(j) => v[j] as f64,
                Successor::OutOfDomain => ov,
            };
            acc += p as f64 * (r as f64 + g * next);
        });
        acc
    }

    /// Decides for `belief`.
    pub fn decide(
        &mut self,
        belief: &Belief<'_, T::Observation>,
    ) -> Result<Decision<'_>, DecideError> {
        let t0 = Instant::now();
        belief.check()?;
        let m = self.m;
        let task = self.solved.task();
        let policy = self.solved.policy();
        self.hist.clear();
        self.votes.fill(0.0);
        self.q.fill(0.0);
        let ctx = task.context(&belief.observation);
        let (mut total, mut out_mass, mut stand) = (0.0, 0.0, 0.0);
        for (pose, &w) in belief.particles.iter().zip(belief.weights) {
            let w = clean_weight(w);
            if w == 0.0 {
                continue;
            }
            total += w;
            match task.prepare(pose, &ctx).0 {
                ParticleClass::OutOfDomain => out_mass += w,
                ParticleClass::Final { value, cell } => {
                    self.votes[m] += w;
                    stand += w * value;
                    self.hist.push((cell, w));
                }
                ParticleClass::Regular { cell } => {
                    let code = policy[cell];
                    if (code as usize) < m {
                        self.votes[code as usize] += w;
                    } else if code == FINAL_CODE {
                        self.votes[m] += w;
                    }
                    stand += w
                        * (self.solved.task().stand_still_reward(cell)
                            + self.solved.discount() * self.solved.value(cell));
                    self.hist.push((cell, w));
                }
            }
        }
        if !(total > 0.0 && total.is_finite()) {
            return Err(bad_belief("no positive finite weight"));
        }
        // The histogram B(s): merge equal cells (in cell order, so sums are deterministic).
        self.hist
            .sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let mut k = 0;
        for j in 0..self.hist.len() {
            if k > 0 && self.hist[k - 1].0 == self.hist[j].0 {
                self.hist[k - 1].1 += self.hist[j].1;
            } else {
                self.hist[k] = self.hist[j];
                k += 1;
            }
        }
        self.hist.truncate(k);
        self.cells = k;
        for j in 0..self.hist.len() {
            let (cell, w) = self.hist[j];
            for a in 0..m {
                let q = self.cell_q(cell, a);
                self.q[a] += w * q;
            }
        }
        self.options.clear();
        for o in 0..=m {
            let q = if o < m {
                (self.q[o] + out_mass * self.out) / total
            } else {
                (stand + out_mass * self.out) / total
            };
            self.votes[o] /= total;
            self.options.push(OptionValue {
                choice: Choice::from_index(o, m),
                q,
                std_error: 0.0,
                votes: self.votes[o],
            });
        }
        let b = best_option(&self.options, m).expect("m + 1 options");
        let (choice, value) = (b.choice, b.q);
        Ok(Decision {
            choice,
            value,
            std_error: 0.0,
            options: &self.options,
            votes: &self.votes,
            particles: belief.len(),
            evaluated: belief.len(),
            elapsed: t0.elapsed(),
        })
    }
}

impl<T: ParticleTask> BeliefPolicy<T::Observation> for ExactQmdp<'_, T> {
    fn name(&self) -> &'static str {
        "exact"
    }
    fn decide(&mut self, belief: &Belief<'_, T::Observation>) -> Result<Decision<'_>, DecideError> {
        ExactQmdp::decide(self, belief)
    }
    fn shrink_to(&mut self, particles: usize) {
        self.hist.truncate(particles);
        self.hist.shrink_to(particles);
    }
    fn capacity(&self) -> usize {
        self.hist.capacity()
    }
}
