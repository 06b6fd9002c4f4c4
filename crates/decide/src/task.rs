//! Tasks as seen by a particle decision maker: classify a particle, find its cell, and draw a
//! continuous successor with its reward and the cell it lands in.

use crate::belief::BallEstimate;
use rtqmdp_mdp::{CellKind, Model};
use rtqmdp_tasks::keeper::{BallView, KeeperClass};
use rtqmdp_tasks::{KeeperTask, ReturnTask};
use rtqmdp_world::{Motion, MotionNoise, Pose, World, wrap_angle};

/// What one particle is at decision time (`keeper-world.md`, "Final states at decision time").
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

    /// Reward of one time step (1): what standing still costs a regular particle.
    fn step_reward(&self) -> f64;

    /// What an out-of-domain particle contributes to every option (−250).
    fn out_of_domain_reward(&self) -> f64;

    /// Classifies a particle at `pose` with the ball estimate `ball` and prepares it for
    /// successor sampling.
    fn prepare(&self, pose: &Pose, ball: &BallEstimate) -> (ParticleClass, Self::Prep);

    /// The successor of a prepared particle under the realised displacement `motion` (from
    /// [`realise_motion`]), valued at its cell as the discrete model does.
    fn successor(&self, prep: &Self::Prep, motion: &Motion) -> Landing;

    /// Draws one successor of the particle at `pose` under action `a` from the continuous
    /// motion model (convenience; the decision makers use `prepare` and `successor`).
    fn sample_successor<R: rand::Rng + ?Sized>(&self, pose: &Pose, ball: &BallEstimate, a: usize, rng: &mut R) -> (ParticleClass, Landing) {
        let (class, prep) = self.prepare(pose, ball);
        let w = ParticleTask::world(self);
        let m = w.noise.sample(&w.actions.get(a).motion, rng);
        (class, self.successor(&prep, &m))
    }
}

/// Per-particle data of the keeper: pose with its trigonometry, the ball in robot-frame
/// Cartesian coordinates.
#[derive(Debug, Clone, Copy, Default)]
pub struct KeeperPrep {
    x: f64,
    y: f64,
    theta: f64,
    cos_t: f64,
    sin_t: f64,
    /// Ball visible: (r cos φ, r sin φ).
    ball: Option<(f64, f64)>,
}

impl KeeperPrep {
    /// The particle's pose.
    pub fn pose(&self) -> Pose {
        Pose { x: self.x, y: self.y, theta: self.theta }
    }
}

/// The keeper's view of the ball from one particle.
#[inline]
pub fn keeper_ball_view(task: &KeeperTask, pose: &Pose, ball: &BallEstimate) -> BallView {
    match *ball {
        BallEstimate::NotSeen => BallView::Invisible,
        BallEstimate::RobotFrame { r, phi } => task.ball_view(r, phi),
        BallEstimate::Field { x, y } => task.ball_from_field(pose, Some((x, y))),
    }
}

impl ParticleTask for KeeperTask {
    type Prep = KeeperPrep;
    const NAME: &'static str = "keeper";

    fn config_hash(&self) -> &str {
        KeeperTask::config_hash(self)
    }
    fn world(&self) -> &World {
        KeeperTask::world(self)
    }
    fn step_reward(&self) -> f64 {
        self.config().rewards.step
    }
    fn out_of_domain_reward(&self) -> f64 {
        self.config().rewards.out_of_domain
    }

    #[inline]
    fn prepare(&self, pose: &Pose, ball: &BallEstimate) -> (ParticleClass, KeeperPrep) {
        let view = keeper_ball_view(self, pose, ball);
        let (sin_t, cos_t) = pose.theta.sin_cos();
        let prep = KeeperPrep {
            x: pose.x,
            y: pose.y,
            theta: pose.theta,
            cos_t,
            sin_t,
            ball: match view {
                BallView::Visible { r, phi } => Some((r * phi.cos(), r * phi.sin())),
                _ => None,
            },
        };
        let continuous = self.classify(pose, view);
        if continuous == KeeperClass::OutOfDomain {
            return (ParticleClass::OutOfDomain, prep);
        }
        let Some(cell) = self.cell_of(pose, view) else { return (ParticleClass::OutOfDomain, prep) };
        let class = match (continuous, Model::cell_kind(self, cell)) {
            (KeeperClass::Final(_, value), _) => ParticleClass::Final { value, cell },
            (_, CellKind::Final(value)) => ParticleClass::Final { value: value as f64, cell },
            (_, CellKind::OutOfDomain) => ParticleClass::OutOfDomain,
            (_, CellKind::Regular) => ParticleClass::Regular { cell },
        };
        (class, prep)
    }

    #[inline]
    fn successor(&self, p: &KeeperPrep, m: &Motion) -> Landing {
        let rw = &self.config().rewards;
        let out = Landing { reward: rw.step + rw.out_of_domain, cell: None };
        let x = p.x + m.dx * p.cos_t - m.dy * p.sin_t;
        let y = p.y + m.dx * p.sin_t + m.dy * p.cos_t;
        let theta = wrap_angle(p.theta + m.dtheta);
        let grid = self.pose_grid();
        let (ax, st) = (grid.axes(), grid.strides());
        let (Some(ix), Some(iy), Some(it)) = (ax[0].locate(x), ax[1].locate(y), ax[2].locate(theta.to_degrees())) else {
            return out;
        };
        let pc = ix * st[0] + iy * st[1] + it * st[2];
        if !self.pose_cell_free(pc) {
            return out;
        }
        let nb = self.n_ball();
        let inv = grid.len() * nb + pc;
        let unseen = self.unseen_reward(pc) as f64;
        let Some((bx, by)) = p.ball else {
            return Landing { reward: rw.step + unseen, cell: Some(inv) };
        };
        // As `ball_after_motion`: R(−dθ)·((r cos φ, r sin φ) − (dx, dy)).
        let (px, py) = (bx - m.dx, by - m.dy);
        let (s, c) = m.dtheta.sin_cos();
        let (qx, qy) = (c * px + s * py, -s * px + c * py);
        let r = qx.hypot(qy);
        let vis = Model::space(self).subspace(0).axes();
        let (ar, ap) = (&vis[3], &vis[4]);
        if r < ar.lo {
            return out;
        }
        match (ar.locate(r), ap.locate(qy.atan2(qx).to_degrees())) {
            (Some(ir), Some(ip)) => Landing { reward: rw.step, cell: Some(pc * nb + ir * ap.count + ip) },
            _ => Landing { reward: rw.step + rw.ball_lost + unseen, cell: Some(inv) },
        }
    }
}

/// Per-particle data of the return-to-goal task: the pose with its trigonometry.
#[derive(Debug, Clone, Copy, Default)]
pub struct ReturnPrep {
    x: f64,
    y: f64,
    theta: f64,
    cos_t: f64,
    sin_t: f64,
}

impl ParticleTask for ReturnTask {
    type Prep = ReturnPrep;
    const NAME: &'static str = "return";

    fn config_hash(&self) -> &str {
        ReturnTask::config_hash(self)
    }
    fn world(&self) -> &World {
        ReturnTask::world(self)
    }
    fn step_reward(&self) -> f64 {
        self.config().step
    }
    fn out_of_domain_reward(&self) -> f64 {
        self.config().out_of_domain
    }

    #[inline]
    fn prepare(&self, pose: &Pose, _ball: &BallEstimate) -> (ParticleClass, ReturnPrep) {
        let (sin_t, cos_t) = pose.theta.sin_cos();
        let prep = ReturnPrep { x: pose.x, y: pose.y, theta: pose.theta, cos_t, sin_t };
        if !ReturnTask::world(self).field.is_pose_free(pose) {
            return (ParticleClass::OutOfDomain, prep);
        }
        let Some(cell) = self.cell_of(pose) else { return (ParticleClass::OutOfDomain, prep) };
        let class = match Model::cell_kind(self, cell) {
            _ if self.is_final(pose) => ParticleClass::Final { value: self.config().final_value, cell },
            CellKind::Final(value) => ParticleClass::Final { value: value as f64, cell },
            CellKind::OutOfDomain => ParticleClass::OutOfDomain,
            CellKind::Regular => ParticleClass::Regular { cell },
        };
        (class, prep)
    }

    #[inline]
    fn successor(&self, p: &ReturnPrep, m: &Motion) -> Landing {
        let c = self.config();
        let out = Landing { reward: c.step + c.out_of_domain, cell: None };
        let x = p.x + m.dx * p.cos_t - m.dy * p.sin_t;
        let y = p.y + m.dx * p.sin_t + m.dy * p.cos_t;
        let theta = wrap_angle(p.theta + m.dtheta);
        let grid = self.grid();
        let (ax, st) = (grid.axes(), grid.strides());
        let (Some(ix), Some(iy), Some(it)) = (ax[0].locate(x), ax[1].locate(y), ax[2].locate(theta.to_degrees())) else {
            return out;
        };
        let cell = ix * st[0] + iy * st[1] + it * st[2];
        if Model::cell_kind(self, cell) == CellKind::OutOfDomain {
            return out;
        }
        Landing { reward: c.step, cell: Some(cell) }
    }
}
