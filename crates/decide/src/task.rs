//! Tasks as seen by a particle decision maker: classify a particle, find its cell, and draw a
//! continuous successor with its reward and the cell it lands in.

use crate::values::ValueTable;
use rtqmdp_mdp::Model;
use rtqmdp_world::{Motion, MotionNoise, Pose, World};

/// What one particle is at decision time (`docs/world.md`, "Final states at decision time").
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParticleClass {
    /// Out of the domain: the continuous state is (a wall, off the task's grid, the ball
    /// touched), or its cell is. Contributes [`ParticleTask::out_of_domain_reward`] to every
    /// option and votes for nothing.
    OutOfDomain,
    /// Final: the continuous state is final (its value from the task's final-state table), or
    /// it is regular but lies in a cell the discrete model treats as final (the cell's value),
    /// as the keeper's rollouts do. Votes for standing still.
    Final {
        /// Value of standing still here (the final value).
        value: f64,
        /// The cell (walking from a final particle is valued from here).
        cell: usize,
    },
    /// An ordinary state in a regular cell; votes for π\*(cell).
    Regular {
        /// Global cell index.
        cell: usize,
    },
}

impl ParticleClass {
    /// The cell, unless out of the domain.
    pub fn cell(&self) -> Option<usize> {
        match *self {
            ParticleClass::OutOfDomain => None,
            ParticleClass::Final { cell, .. } | ParticleClass::Regular { cell } => Some(cell),
        }
    }
}

/// Where one sampled successor lands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landing {
    /// Reward of the transition, step cost (1) included; for the keeper also (2)–(4).
    pub reward: f64,
    /// Global cell reached; `None` when the successor is out of the domain (its reward then
    /// holds the out-of-domain cost and its value is the model's
    /// [`out_of_domain_value`](Model::out_of_domain_value)).
    pub cell: Option<usize>,
}

/// The realised displacement of one action given six standard normal draws `z`, in the order
/// [`MotionNoise::sample`] draws them (scale then additive error for dx, dy, dθ): with `z`
/// drawn from a generator, this equals `noise.sample(nominal, generator)` bit for bit.
#[inline]
pub fn realise_motion(noise: &MotionNoise, nominal: &Motion, z: &[f64; 6]) -> Motion {
    Motion {
        dx: nominal.dx * (1.0 + noise.scale_sigma * z[0]) + noise.add_sigma_xy * z[1],
        dy: nominal.dy * (1.0 + noise.scale_sigma * z[2]) + noise.add_sigma_xy * z[3],
        dtheta: nominal.dtheta * (1.0 + noise.scale_sigma * z[4]) + noise.add_sigma_theta * z[5],
    }
}

/// One particle's six motion-noise draws folded into the factors of [`realise_motion`]:
/// `[1 + σ_s z0, σ_xy z1, 1 + σ_s z2, σ_xy z3, 1 + σ_s z4, σ_θ z5]`, so that
/// [`realise`](Self::realise) of a nominal motion costs three multiply-adds per candidate and
/// equals `realise_motion(noise, nominal, z)` bit for bit (the same operations in the same
/// order, the per-particle subexpressions computed once).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MotionFactors(pub [f64; 6]);

impl MotionFactors {
    /// The factors of the draws `z` (in [`MotionNoise::sample`]'s order) under `noise`.
    #[inline]
    pub fn new(noise: &MotionNoise, z: &[f64; 6]) -> Self {
        Self([
            1.0 + noise.scale_sigma * z[0],
            noise.add_sigma_xy * z[1],
            1.0 + noise.scale_sigma * z[2],
            noise.add_sigma_xy * z[3],
            1.0 + noise.scale_sigma * z[4],
            noise.add_sigma_theta * z[5],
        ])
    }

    /// The realised displacement of `nominal` (= [`realise_motion`] of the draws).
    #[inline(always)]
    pub fn realise(&self, nominal: &Motion) -> Motion {
        let f = &self.0;
        Motion {
            dx: nominal.dx * f[0] + f[1],
            dy: nominal.dy * f[2] + f[3],
            dtheta: nominal.dtheta * f[4] + f[5],
        }
    }
}

/// A buffer of prepared particles with their motion factors, filled in evaluation order for
/// [`ParticleTask::batch_values`] (typically structure-of-arrays, so that the successor
/// loop over the particles of one candidate action vectorises). Buffers grow but are never
/// shrunk, so refilling a warm buffer does not allocate.
pub trait ParticleBatch<P>: Default + Send {
    /// Empties the buffer (keeps its capacity).
    fn clear(&mut self);
    /// Appends a particle.
    fn push(&mut self, prep: &P, factors: &MotionFactors);
    /// Particles in the buffer.
    fn len(&self) -> usize;
    /// True when empty.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Empties the buffer and gives back memory beyond room for `particles` particles (a
    /// server calls it after a large request so that its memory returns to the allocator).
    /// Whatever does not depend on the particles (tables of the task) is kept.
    fn shrink_to(&mut self, particles: usize);
    /// Particles the buffer holds without allocating.
    fn capacity(&self) -> usize;
}

/// A plain array-of-structures [`ParticleBatch`]: the preps and factors as pushed.
#[derive(Debug, Clone)]
pub struct PrepBatch<P> {
    /// Prepared particles.
    pub preps: Vec<P>,
    /// Their motion factors.
    pub factors: Vec<MotionFactors>,
}

impl<P> Default for PrepBatch<P> {
    fn default() -> Self {
        Self {
            preps: Vec::new(),
            factors: Vec::new(),
        }
    }
}

impl<P: Copy + Send> ParticleBatch<P> for PrepBatch<P> {
    fn clear(&mut self) {
        self.preps.clear();
        self.factors.clear();
    }
    #[inline]
    fn push(&mut self, prep: &P, factors: &MotionFactors) {
        self.preps.push(*prep);
        self.factors.push(*factors);
    }
    fn len(&self) -> usize {
        self.preps.len()
    }
    fn shrink_to(&mut self, particles: usize) {
        self.clear();
        self.preps.shrink_to(particles);
        self.factors.shrink_to(particles);
    }
    fn capacity(&self) -> usize {
        self.preps.capacity().min(self.factors.capacity())
    }
}

/// A task a particle decision maker can act on: an MDP ([`Model`]) whose cells are located
/// from continuous particle states, with the continuous motion model for successors.
///
/// [`prepare`](Self::prepare) runs once per particle and decision; [`successor`](Self::successor)
/// once per particle and candidate action, so it must be cheap and must not allocate.
pub trait ParticleTask: Model {
    /// Per-particle data [`successor`](Self::successor) needs (the continuous state, with
    /// trigonometry done once).
    type Prep: Copy + Default + Send + Sync + std::fmt::Debug;

    /// Task name as written in policy files (`"keeper"`, `"return"`).
    const NAME: &'static str;

    /// Hash of the configuration the task was built from (policy files carry it).
    fn config_hash(&self) -> &str;

    /// The checked world (actions, motion noise, field).
    fn world(&self) -> &World;

    /// Reward of one time step (1).
    fn step_reward(&self) -> f64;

    /// Reward of standing still in regular cell `cell`: the reward of the self-transition
    /// s → s, i.e. the step (1) plus any cost the task charges for being in s' = s (the
    /// keeper's reward (3) for an invisible ball off the goal bearing). By default the step.
    fn stand_still_reward(&self, _cell: usize) -> f64 {
        self.step_reward()
    }

    /// What an out-of-domain particle contributes to every option (−250).
    fn out_of_domain_reward(&self) -> f64;

    /// What the belief carries besides the pose particles, the same for every particle: the
    /// task's own observation (the keeper's ball estimate; `()` for a task without one).
    type Observation: Copy + Default + Send + Sync + std::fmt::Debug;

    /// What a decision prepares once: the belief's observation (its trigonometry, say) and
    /// the grid constants of the successor loop.
    type Ctx: Copy + Send + Sync + std::fmt::Debug;

    /// The context of a decision on a belief with observation `observation`.
    fn context(&self, observation: &Self::Observation) -> Self::Ctx;

    /// Classifies a particle at `pose` and prepares it for successor sampling.
    fn prepare(&self, pose: &Pose, ctx: &Self::Ctx) -> (ParticleClass, Self::Prep);

    /// Tables a decision maker builds once ([`tables`](Self::tables)) to make
    /// [`prepare_with`](Self::prepare_with) cheaper.
    type Tables: Send + Sync;

    /// Builds the [`Tables`](Self::Tables).
    fn tables(&self) -> Self::Tables;

    /// [`prepare`](Self::prepare) with the tables: the same class, faster. The prep may leave
    /// out what the task's [`Batch`](Self::Batch) computes itself on
    /// [`push`](ParticleBatch::push) (the keeper's heading trigonometry), so it is meant for
    /// the batch, not for [`successor`](Self::successor).
    fn prepare_with(
        &self,
        pose: &Pose,
        ctx: &Self::Ctx,
        tables: &Self::Tables,
    ) -> (ParticleClass, Self::Prep);

    /// Classifies a particle at `pose` with the observation `observation` (convenience).
    fn classify_particle(&self, pose: &Pose, observation: &Self::Observation) -> ParticleClass {
        self.prepare(pose, &self.context(observation)).0
    }

    /// The successor of a prepared particle under the realised displacement `motion` (from
    /// [`realise_motion`]), with the reward and cell of the discrete model.
    fn successor(&self, prep: &Self::Prep, ctx: &Self::Ctx, motion: &Motion) -> Landing;

    /// The batch buffer of the successor loop.
    type Batch: ParticleBatch<Self::Prep>;

    /// The values of the successors of every particle of `batch` (in push order) under one
    /// action with nominal displacement `nominal`, each realised with the particle's own
    /// factors: `q[j]` is exactly `values.value_of(&self.successor(prep_j, ctx,
    /// &factors_j.realise(nominal)))`, bit for bit. `q` has at least `batch.len()` entries;
    /// `values` are this task's solved values.
    fn batch_values(
        &self,
        batch: &mut Self::Batch,
        ctx: &Self::Ctx,
        nominal: &Motion,
        values: &ValueTable<'_>,
        q: &mut [f64],
    );

    /// Draws one successor of the particle at `pose` under action `a` from the continuous
    /// motion model (convenience; the decision makers use `prepare` and `successor`).
    fn sample_successor<R: rand::Rng + ?Sized>(
        &self,
        pose: &Pose,
        observation: &Self::Observation,
        a: usize,
        rng: &mut R,
    ) -> (ParticleClass, Landing) {
        let ctx = self.context(observation);
        let (class, prep) = self.prepare(pose, &ctx);
        let w = ParticleTask::world(self);
        let m = w.noise.sample(&w.actions.get(a).motion, rng);
        (class, self.successor(&prep, &ctx, &m))
    }
}
