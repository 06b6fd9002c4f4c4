//! The return-to-goal task (paper §3.4; `docs/world.md`): a pose-only MDP over the whole
//! field whose final states are the free cells inside the goal mouth (x > 2100).

use crate::config::{
    ReturnConfig, check_discount, check_finite, check_reward, check_reward_structure, check_theta,
    config_hash,
};
use crate::error::TaskError;
use crate::transitions::PoseStencils;
use rtqmdp_grid::{GridSpace, StateSpace};
use rtqmdp_mdp::{ActionInfo, CellKind, MdpError, Model, StencilModel, Successor};
use rtqmdp_world::{Pose, World};
use std::sync::OnceLock;

/// The checked return-to-goal task.
pub struct ReturnTask {
    config: ReturnConfig,
    world: World,
    space: StateSpace,
    dims: [usize; 3],
    kinds: Vec<CellKind>,
    /// The sampled pose stencils: filled by [`ReturnTask::new`], or on first use by a task
    /// built with [`ReturnTask::for_decisions`].
    stencils: OnceLock<PoseStencils>,
    step: f32,
    out_reward: f32,
    hash: String,
}

impl ReturnTask {
    /// Validates `config` and samples the pose stencils.
    pub fn new(config: ReturnConfig) -> Result<Self, TaskError> {
        let task = Self::for_decisions(config)?;
        task.stencils();
        Ok(task)
    }

    /// Validates `config` and classifies the cells without sampling the pose stencils (a
    /// decision maker over particles never reads them); they are sampled on first use, as
    /// [`new`](Self::new) samples them.
    pub fn for_decisions(config: ReturnConfig) -> Result<Self, TaskError> {
        let world = crate::error::check_world(&config.world)?;
        check_discount(config.discount)?;
        check_theta(&config.grid.theta, "grid.theta")?;
        let ax = config.grid.x.to_axis("x", "grid.x", false)?;
        let ay = config.grid.y.to_axis("y", "grid.y", false)?;
        let at = config.grid.theta.to_axis("theta", "grid.theta", true)?;
        let step = check_reward("step", config.step)? as f32;
        let out_reward = check_reward("out_of_domain", config.out_of_domain)? as f32;
        let final_value = check_reward("final_value", config.final_value)? as f32;
        check_finite("final_x_above", config.final_x_above)?;
        check_reward_structure(
            config.discount,
            ("step", config.step),
            &[],
            &[("final_value", config.final_value)],
            ("out_of_domain", config.out_of_domain),
        )?;
        config.transitions.check("transitions")?;
        let pose = GridSpace::new("pose", vec![ax.clone(), ay.clone(), at.clone()])?;
        let dims = [ax.count, ay.count, at.count];
        let mut c = [0.0; 3];
        let kinds = (0..pose.len())
            .map(|p| {
                pose.centre(p, &mut c);
                if !world.field.is_free(c[0], c[1]) {
                    CellKind::OutOfDomain
                } else if c[0] > config.final_x_above {
                    CellKind::Final(final_value)
                } else {
                    CellKind::Regular
                }
            })
            .collect::<Vec<_>>();
        if !kinds.iter().any(|k| matches!(k, CellKind::Final(_))) {
            return Err(crate::error::invalid(
                "final_x_above",
                "a threshold below the x of some free cell centre of the grid (value iteration needs a final state to reach)",
                config.final_x_above,
            ));
        }
        let hash = Self::config_hash_for(&config);
        Ok(Self {
            config,
            world,
            space: StateSpace::single(pose),
            dims,
            kinds,
            stencils: OnceLock::new(),
            step,
            out_reward,
            hash,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ReturnConfig {
        &self.config
    }

    /// The checked world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The configuration hash a task built from `config` has ([`config_hash`](Self::config_hash)),
    /// computed without building it. Only the parts that change the MDP count.
    pub fn config_hash_for(config: &ReturnConfig) -> String {
        config_hash(
            // the task's one spelling of its name
            <ReturnTask as rtqmdp_decide::ParticleTask>::NAME,
            &(
                &config.discount,
                &config.grid,
                &config.final_x_above,
                &config.final_value,
                &config.step,
                &config.out_of_domain,
                &config.transitions,
                &config.world.field,
                &config.world.actions,
                &config.world.motion_noise,
            ),
        )
    }

    /// Hash of everything in the configuration that changes the MDP.
    pub fn config_hash(&self) -> &str {
        &self.hash
    }

    /// The pose stencils (sampled on the first call for a task built by
    /// [`for_decisions`](Self::for_decisions)).
    pub fn stencils(&self) -> &PoseStencils {
        self.stencils.get_or_init(|| {
            let t = &self.config.transitions;
            PoseStencils::sample_on(
                &self.world,
                self.space.subspace(0).axes(),
                t.pose_samples,
                t.seed,
            )
        })
    }

    /// The pose grid.
    pub fn grid(&self) -> &GridSpace {
        self.space.subspace(0)
    }

    /// The cell of a continuous pose, if it is on the grid.
    pub fn cell_of(&self, pose: &Pose) -> Option<usize> {
        self.grid()
            .locate(&[pose.x, pose.y, pose.theta.to_degrees()])
            .cell()
    }

    /// The same MDP as a [`StencilModel`] (the same sampled stencils, kinds and rewards), for
    /// the compiled [`rtqmdp_mdp::StencilBackup`]: its solutions are bit-identical to those of
    /// [`rtqmdp_mdp::ExplicitBackup`] over this task (`tests/stencil_return.rs`).
    pub fn stencil_model(&self) -> Result<StencilModel, MdpError> {
        let [nx, ny, _] = self.dims;
        StencilModel::new(
            self.grid().clone(),
            self.n_actions(),
            self.stencils().to_lists(),
            self.kinds.clone(),
            vec![self.step; nx * ny],
            self.step + self.out_reward,
            self.config.discount,
            self.out_of_domain_value(),
        )
    }

    /// Whether a continuous pose has reached the goal (x > `final_x_above` and free).
    pub fn is_final(&self, pose: &Pose) -> bool {
        pose.x > self.config.final_x_above && self.world.field.is_free(pose.x, pose.y)
    }
}

impl Model for ReturnTask {
    fn space(&self) -> &StateSpace {
        &self.space
    }
    fn n_actions(&self) -> usize {
        self.world.actions.len()
    }
    fn action_info(&self, a: usize) -> ActionInfo {
        crate::walking_action_info(&self.world, a)
    }
    fn discount(&self) -> f64 {
        self.config.discount
    }
    fn cell_kind(&self, s: usize) -> CellKind {
        self.kinds[s]
    }
    #[inline]
    fn successors(&self, s: usize, a: usize, visit: &mut dyn FnMut(Successor, f32, f32)) {
        let [nx, ny, nt] = self.dims;
        let (ix, iy) = ((s / (ny * nt)) as i32, ((s / nt) % ny) as i32);
        for st in self.stencils().get(s % nt, a) {
            let (jx, jy) = (ix + st.dix, iy + st.diy);
            if jx < 0 || jy < 0 || jx >= nx as i32 || jy >= ny as i32 {
                visit(Successor::OutOfDomain, st.p, self.step + self.out_reward);
                continue;
            }
            let q = (jx as usize * ny + jy as usize) * nt + st.itheta as usize;
            if self.kinds[q] == CellKind::OutOfDomain {
                visit(Successor::OutOfDomain, st.p, self.step + self.out_reward);
            } else {
                visit(Successor::State(q), st.p, self.step);
            }
        }
    }
}
