//! The steps of building a [`KeeperTask`] from its configuration
//! ([`KeeperTask::for_decisions`]): checking the configuration, building the grids, and
//! classifying every cell (rewards (3), final states and the domain of Table 1(b)–(c)). The
//! transition tables are sampled later, on first use ([`KeeperTask::stencils`],
//! [`KeeperTask::ball_table`]).

use super::{BOUNDARY_EPS, BallView, FinalCase, KeeperClass, KeeperTask, OUT, REGULAR};
use crate::config::{
    KeeperConfig, KeeperFinals, KeeperGridConfig, KeeperRewards, check_angle, check_discount,
    check_finite, check_positive, check_reward, check_reward_structure, check_theta,
};
use crate::error::{TaskError, invalid};
use rayon::prelude::*;
use rtqmdp_grid::{Axis, GridSpace, StateSpace};
use rtqmdp_world::{Pose, World, goal_bearing};
use std::sync::OnceLock;

/// A configuration that passed [`check_config`]: the checked world, the discount γ and the
/// grid's axes (x, y \[mm\], θ \[deg\], r \[mm\], φ \[deg\]).
pub(super) struct Checked {
    world: World,
    discount: f32,
    axes: [Axis; 5],
}

/// Checks every field of `config`, in the order its errors are reported: the world, the
/// discount, the grid, the rewards, the final states, the reward structure, the transition
/// sampling and the action count.
pub(super) fn check_config(config: &KeeperConfig) -> Result<Checked, TaskError> {
    let world = crate::error::check_world(&config.world)?;
    let discount = check_discount(config.discount)? as f32;
    let axes = check_axes(&config.grid)?;
    check_rewards(&config.rewards)?;
    check_finals(&config.finals)?;
    let (rw, f) = (&config.rewards, &config.finals);
    check_reward_structure(
        config.discount,
        ("rewards.step", rw.step),
        &[
            ("rewards.ball_lost", rw.ball_lost),
            ("rewards.ball_unseen_off_goal", rw.ball_unseen_off_goal),
        ],
        &[
            ("finals.wait_in_goal.value", f.wait_in_goal.value),
            ("finals.close_post.value", f.close_post.value),
            ("finals.secure_ball.value", f.secure_ball.value),
        ],
        ("rewards.out_of_domain", rw.out_of_domain),
    )?;
    config.transitions.check("transitions")?;
    if world.actions.len() > rtqmdp_mdp::MAX_ACTIONS {
        return Err(invalid(
            "world.actions",
            format!("at most {} actions", rtqmdp_mdp::MAX_ACTIONS),
            world.actions.len(),
        ));
    }
    Ok(Checked {
        world,
        discount,
        axes,
    })
}

/// The grid's five axes (x, y, θ, r, φ), checked: r above 0, φ inside \[−180°, 180°\], fewer
/// ball cells than `u16::MAX`.
fn check_axes(g: &KeeperGridConfig) -> Result<[Axis; 5], TaskError> {
    check_theta(&g.theta, "grid.theta")?;
    let ax = g.x.to_axis("x", "grid.x", false)?;
    let ay = g.y.to_axis("y", "grid.y", false)?;
    let at = g.theta.to_axis("theta", "grid.theta", true)?;
    let ar = g.r.to_axis("r", "grid.r", false)?;
    let ap = g.phi.to_axis("phi", "grid.phi", false)?;
    if ar.lo <= 0.0 {
        return Err(invalid(
            "grid.r.lo",
            "a positive distance (closer is touching the ball)",
            ar.lo,
        ));
    }
    if ap.lo < -180.0 || ap.hi > 180.0 {
        return Err(invalid(
            "grid.phi",
            "a bearing range inside [-180, 180]",
            format!("[{}, {})", ap.lo, ap.hi),
        ));
    }
    // The ball table indexes ball cells with u16, `u16::MAX` being reserved (invisible).
    if ar.count * ap.count >= u16::MAX as usize {
        return Err(invalid(
            "grid.phi",
            format!(
                "at most {} ball cells (grid.r cells × grid.phi cells)",
                u16::MAX - 1
            ),
            format!("{} × {} = {}", ar.count, ap.count, ar.count * ap.count),
        ));
    }
    Ok([ax, ay, at, ar, ap])
}

/// Checks the rewards of Table 1(b).
fn check_rewards(rw: &KeeperRewards) -> Result<(), TaskError> {
    for (k, v) in [
        ("rewards.step", rw.step),
        ("rewards.ball_lost", rw.ball_lost),
        ("rewards.ball_unseen_off_goal", rw.ball_unseen_off_goal),
        ("rewards.out_of_domain", rw.out_of_domain),
    ] {
        check_reward(k, v)?;
    }
    check_angle("rewards.unseen_goal_bearing", rw.unseen_goal_bearing)?;
    check_finite("rewards.unseen_x_below", rw.unseen_x_below)?;
    Ok(())
}

/// Checks the final states of Table 1(c).
fn check_finals(f: &KeeperFinals) -> Result<(), TaskError> {
    for (k, v) in [
        ("finals.wait_in_goal.value", f.wait_in_goal.value),
        ("finals.close_post.value", f.close_post.value),
        ("finals.secure_ball.value", f.secure_ball.value),
    ] {
        check_reward(k, v)?;
    }
    for (k, v) in [
        ("finals.wait_in_goal.x", f.wait_in_goal.x),
        ("finals.close_post.x_min", f.close_post.x_min),
        ("finals.close_post.x_max", f.close_post.x_max),
        ("finals.close_post.y_offset", f.close_post.y_offset),
    ] {
        check_finite(k, v)?;
    }
    for (k, v) in [
        ("finals.wait_in_goal.half_x", f.wait_in_goal.half_x),
        ("finals.wait_in_goal.half_y", f.wait_in_goal.half_y),
        ("finals.close_post.max_abs_phi", f.close_post.max_abs_phi),
        ("finals.secure_ball.max_abs_phi", f.secure_ball.max_abs_phi),
        ("finals.secure_ball.max_r", f.secure_ball.max_r),
    ] {
        check_positive(k, v)?;
    }
    for (k, v) in [
        (
            "finals.wait_in_goal.min_abs_theta",
            f.wait_in_goal.min_abs_theta,
        ),
        (
            "finals.close_post.min_abs_theta",
            f.close_post.min_abs_theta,
        ),
        ("finals.close_post.max_abs_phi", f.close_post.max_abs_phi),
        ("finals.secure_ball.max_abs_phi", f.secure_ball.max_abs_phi),
        (
            "finals.secure_ball.min_abs_theta",
            f.secure_ball.min_abs_theta,
        ),
        (
            "finals.secure_ball.min_abs_goal_bearing",
            f.secure_ball.min_abs_goal_bearing,
        ),
    ] {
        check_angle(k, v)?;
    }
    if f.close_post.x_max <= f.close_post.x_min {
        return Err(invalid(
            "finals.close_post.x_max",
            format!(
                "a number greater than finals.close_post.x_min = {}",
                f.close_post.x_min
            ),
            f.close_post.x_max,
        ));
    }
    Ok(())
}

impl KeeperTask {
    /// The task of a checked `config` with its grids built, before its cells are classified
    /// ([`classify_cells`](Self::classify_cells)) and with its transition tables unsampled.
    pub(super) fn with_grids(config: KeeperConfig, checked: Checked) -> Result<Self, TaskError> {
        let Checked {
            world,
            discount,
            axes: [ax, ay, at, ar, ap],
        } = checked;
        let (rw, f) = (config.rewards, config.finals);
        let pose = GridSpace::new("invisible", vec![ax.clone(), ay.clone(), at.clone()])?;
        let visible = GridSpace::new(
            "visible",
            vec![ax.clone(), ay.clone(), at.clone(), ar.clone(), ap.clone()],
        )?;
        let space = StateSpace::new(vec![visible, pose.clone()])?;
        let dims = [ax.count, ay.count, at.count];
        let n_pose = pose.len();
        let n_ball = ar.count * ap.count;

        let hash = Self::config_hash_for(&config);
        let task = Self {
            final_values: [
                0.0,
                f.wait_in_goal.value as f32,
                f.close_post.value as f32,
                f.secure_ball.value as f32,
            ],
            step: rw.step as f32,
            ball_lost: rw.ball_lost as f32,
            out_reward: rw.out_of_domain as f32,
            config,
            world,
            space,
            pose,
            dims,
            n_ball,
            n_pose,
            pose_free: Vec::new(),
            r3: Vec::new(),
            kinds: Vec::new(),
            // sampled on first use (`new` samples them at once)
            stencils: OnceLock::new(),
            ball: OnceLock::new(),
            discount,
            hash,
        };
        Ok(task)
    }

    /// Refuses a task none of whose cell centres is final (value iteration needs a final
    /// state to reach).
    pub(super) fn require_a_final_cell(&self) -> Result<(), TaskError> {
        if !self.kinds.iter().any(|&k| (1..=3).contains(&k)) {
            return Err(invalid(
                "finals",
                "final regions that contain at least one cell centre of the grid (value iteration needs a final state to reach)",
                "none",
            ));
        }
        Ok(())
    }

    /// Classifies every cell at its centre: the free pose cells, the rewards (3) of entering a
    /// pose with the ball invisible, and the kind of every cell (regular, final (i)–(iii) or
    /// out of the domain; Table 1(b)–(c)).
    pub(super) fn classify_cells(&mut self) {
        let mut c = [0.0; 5];
        self.pose_free = (0..self.n_pose)
            .map(|p| {
                self.pose.centre(p, &mut c[..3]);
                self.world.field.is_free(c[0], c[1])
            })
            .collect();
        let rw = self.config.rewards;
        self.r3 = (0..self.n_pose)
            .map(|p| {
                self.pose.centre(p, &mut c[..3]);
                let pose = Pose::from_degrees(c[0], c[1], c[2]);
                let phi_g = goal_bearing(&pose, &self.world).to_degrees().abs();
                if phi_g > rw.unseen_goal_bearing + BOUNDARY_EPS
                    && c[0] < rw.unseen_x_below - BOUNDARY_EPS
                {
                    rw.ball_unseen_off_goal as f32
                } else {
                    0.0
                }
            })
            .collect();
        let vis = self.space.subspace(0).clone();
        let n_vis = vis.len();
        // The ball cells meeting the ball conditions of final case (iii) (at their centres).
        let s = &self.config.finals.secure_ball;
        let secure_ball_cells: Vec<bool> = (0..self.n_ball)
            .map(|b| {
                let mut c = [0.0; 5];
                vis.centre(b, &mut c);
                c[4].abs() < s.max_abs_phi - BOUNDARY_EPS && c[3] < s.max_r - BOUNDARY_EPS
            })
            .collect();
        let mut kinds = vec![0u8; self.space.len()];
        let (kv, ki) = kinds.split_at_mut(n_vis);
        kv.par_chunks_mut(self.n_ball)
            .enumerate()
            .for_each(|(p, row)| {
                let mut c = [0.0; 5];
                // `classify_deg` per cell, with the domain test (which depends on the pose
                // only, and is the expensive part) done once per pose row
                vis.centre(p * self.n_ball, &mut c);
                if !self.in_free_domain(c[0], c[1]) {
                    row.fill(self.kind_code(KeeperClass::OutOfDomain));
                    return;
                }
                // Where the pose conditions of case (ii) fail, only case (iii) can hold, and
                // only in the ball cells that meet its ball conditions: the others are regular.
                let cp = &self.config.finals.close_post;
                let close = c[0] > cp.x_min + BOUNDARY_EPS
                    && c[0] < cp.x_max - BOUNDARY_EPS
                    && c[2].abs() > cp.min_abs_theta + BOUNDARY_EPS;
                if !close {
                    row.fill(REGULAR);
                }
                for (b, k) in row.iter_mut().enumerate() {
                    if !close && !secure_ball_cells[b] {
                        continue;
                    }
                    vis.centre(p * self.n_ball + b, &mut c);
                    *k = self.kind_code(self.finals_deg(
                        c[0],
                        c[1],
                        c[2],
                        BallView::Visible { r: c[3], phi: c[4] },
                    ));
                }
            });
        for (p, k) in ki.iter_mut().enumerate() {
            let mut c = [0.0; 3];
            self.pose.centre(p, &mut c);
            *k = self.kind_code(self.classify_deg(c[0], c[1], c[2], BallView::Invisible));
        }
        self.kinds = kinds;
    }

    /// The code of class `c` in the task's cell kinds.
    pub(super) fn kind_code(&self, c: KeeperClass) -> u8 {
        match c {
            KeeperClass::Regular => REGULAR,
            KeeperClass::Final(FinalCase::WaitInGoal, _) => 1,
            KeeperClass::Final(FinalCase::ClosePost, _) => 2,
            KeeperClass::Final(FinalCase::SecureBall, _) => 3,
            KeeperClass::OutOfDomain => OUT,
        }
    }
}
