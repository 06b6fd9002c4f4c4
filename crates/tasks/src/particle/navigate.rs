//! The map-navigation task as a particle task (`rtqmdp_decide::ParticleTask`): poses in mm
//! and radians (the project's units; the task's configuration is in metres), no observation
//! besides the pose particles. A successor's reward is the MDP's landing reward of the cell
//! it lands in (the step and the obstacle penalty), or, for a collision, the step and the
//! collision cost with the particle's own cell (a collision keeps the robot where it was).

use crate::navigate::NavigateTask;
use rtqmdp_decide::pose_grid::pose_cell_exact;
use rtqmdp_decide::{FastPoseGrid, Landing, ParticleClass, ParticleTask, PrepBatch, ValueTable};
use rtqmdp_mdp::{CellKind, Model};
use rtqmdp_world::{Motion, Pose, World};

/// Per-particle data of the navigation task: the pose with its trigonometry.
pub type NavigatePrep = super::PosePrep;

/// What a navigation decision prepares once: the grid constants and the collision reward.
#[derive(Debug, Clone, Copy)]
pub struct NavigateCtx {
    pose: FastPoseGrid,
    /// Cells per x-slice (`ny · nt`) and heading cells.
    slice: usize,
    nt: usize,
    collide: f64,
}

impl ParticleTask for NavigateTask {
    type Prep = NavigatePrep;
    type Observation = ();
    type Ctx = NavigateCtx;
    type Batch = PrepBatch<NavigatePrep>;
    type Tables = ();
    const NAME: &'static str = "navigate";

    fn config_hash(&self) -> &str {
        NavigateTask::config_hash(self)
    }
    fn world(&self) -> &World {
        NavigateTask::world(self)
    }
    fn step_reward(&self) -> f64 {
        NavigateTask::step_reward(self)
    }
    fn stand_still_reward(&self, cell: usize) -> f64 {
        let [_, ny, nt] = self.model().dims();
        self.landing_reward(cell / (ny * nt), (cell / nt) % ny)
    }
    fn out_of_domain_reward(&self) -> f64 {
        -self.config().collision_cost
    }
    fn context(&self, _observation: &()) -> NavigateCtx {
        let [_, ny, nt] = self.model().dims();
        NavigateCtx {
            pose: FastPoseGrid::new(self.grid()),
            slice: ny * nt,
            nt,
            collide: self.step_reward() + self.out_of_domain_reward(),
        }
    }
    fn tables(&self) {}

    fn batch_values(
        &self,
        batch: &mut PrepBatch<NavigatePrep>,
        ctx: &NavigateCtx,
        nominal: &Motion,
        values: &ValueTable<'_>,
        q: &mut [f64],
    ) {
        super::pose_batch_values(self, batch, ctx, nominal, values, q)
    }

    #[inline]
    fn prepare_with(
        &self,
        pose: &Pose,
        ctx: &NavigateCtx,
        _t: &(),
    ) -> (ParticleClass, NavigatePrep) {
        self.prepare(pose, ctx)
    }

    #[inline]
    fn prepare(&self, pose: &Pose, _ctx: &NavigateCtx) -> (ParticleClass, NavigatePrep) {
        let prep = NavigatePrep::new(pose);
        let Some(cell) = pose_cell_exact(self.grid(), pose.x, pose.y, pose.theta) else {
            return (ParticleClass::OutOfDomain, prep);
        };
        let class = match Model::cell_kind(self, cell) {
            CellKind::OutOfDomain => ParticleClass::OutOfDomain,
            CellKind::Final(value) => ParticleClass::Final {
                value: value as f64,
                cell,
            },
            CellKind::Regular if self.is_final(pose) => ParticleClass::Final { value: 0.0, cell },
            CellKind::Regular => ParticleClass::Regular { cell },
        };
        (class, prep)
    }

    #[inline]
    fn successor(&self, p: &NavigatePrep, c: &NavigateCtx, m: &Motion) -> Landing {
        let (x, y, theta) = p.moved(m);
        match c.pose.cell(x, y, theta) {
            Some(cell) if Model::cell_kind(self, cell) != CellKind::OutOfDomain => Landing {
                reward: self.landing_reward(cell / c.slice, (cell / c.nt) % (c.slice / c.nt)),
                cell: Some(cell),
            },
            // A collision keeps the robot where it was (the MDP's `Collision::Stay`): the
            // particle's own cell, valued as it is.
            _ => Landing {
                reward: c.collide,
                cell: c
                    .pose
                    .cell(p.x, p.y, p.theta)
                    .filter(|&own| Model::cell_kind(self, own) != CellKind::OutOfDomain),
            },
        }
    }
}
