//! Trajectories of π\* with the state known (the paper's Fig. 4): [`Rollout`],
//! [`RolloutEnd`] and [`KeeperTask::rollout`].

use super::{FinalCase, KeeperClass, KeeperTask};
use rtqmdp_mdp::{FINAL_CODE, OUT_OF_DOMAIN_CODE};
use rtqmdp_world::Pose;

/// How a [`KeeperTask::rollout`] ended.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RolloutEnd {
    /// A final state was reached.
    Final(FinalCase),
    /// The state left the domain (a wall, the grid's box, or the ball touched).
    OutOfDomain,
    /// The step limit was reached first.
    StepLimit,
}

/// A trajectory of π\* with the state known (the paper's Fig. 4).
#[derive(Debug, Clone)]
pub struct Rollout {
    /// Poses from the start to the last one, one per step.
    pub poses: Vec<Pose>,
    /// Action index taken at each pose but the last.
    pub actions: Vec<u8>,
    /// How it ended.
    pub end: RolloutEnd,
}

impl KeeperTask {
    /// Follows π\* (`policy`, indexed by global cell) with the state known, from `start` with
    /// the ball static at field position `ball` (or invisible), drawing the motion noise from
    /// `rng`, until a final state, leaving the domain, or `max_steps`.
    pub fn rollout<R: rand::Rng + ?Sized>(
        &self,
        policy: &[u8],
        start: Pose,
        ball: Option<(f64, f64)>,
        max_steps: usize,
        rng: &mut R,
    ) -> Rollout {
        let mut poses = vec![start];
        let mut actions = Vec::new();
        let mut pose = start;
        let end = loop {
            let view = self.ball_from_field(&pose, ball);
            match self.classify(&pose, view) {
                KeeperClass::Final(case, _) => break RolloutEnd::Final(case),
                KeeperClass::OutOfDomain => break RolloutEnd::OutOfDomain,
                KeeperClass::Regular => {}
            }
            if actions.len() >= max_steps {
                break RolloutEnd::StepLimit;
            }
            let Some(cell) = self.cell_of(&pose, view) else {
                break RolloutEnd::OutOfDomain;
            };
            let a = policy[cell];
            match a {
                FINAL_CODE => {
                    // The cell's centre is final although this point is not: stop as the MDP does.
                    let case = match self.kinds[cell] {
                        1 => FinalCase::WaitInGoal,
                        2 => FinalCase::ClosePost,
                        _ => FinalCase::SecureBall,
                    };
                    break RolloutEnd::Final(case);
                }
                OUT_OF_DOMAIN_CODE => break RolloutEnd::OutOfDomain,
                _ => {}
            }
            let m = self
                .world
                .noise
                .sample(&self.world.actions.get(a as usize).motion, rng);
            pose = pose.compose(&m);
            actions.push(a);
            poses.push(pose);
        };
        Rollout {
            poses,
            actions,
            end,
        }
    }
}
