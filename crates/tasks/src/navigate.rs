//! Navigation on an occupancy-grid map (`rtqmdp solve navigate`): reach a goal pose (x, y, θ
//! within tolerances) on a ROS `map_server` map with a disc or rectangular footprint.
//!
//! **Units.** The configuration, the goal and the map files are in **metres and radians**, as
//! in ROS. Inside, the task is in the project's units like every other task: the pose grid,
//! policy files, the actions of its [`World`] and particle poses are in millimetres, with
//! headings in degrees on the grid axis and radians in a [`Pose`].
//!
//! The state space is the map's cells × `heading_cells` headings (`x` slowest, θ fastest).
//! A state is out of the domain when the footprint at the cell centre and heading cell meets
//! an obstacle (occupied cells, and unknown ones when `unknown_is_obstacle`), checked against
//! the map's distance transform; leaving the map is out of the domain too. Rewards are
//! `−time_per_step` per step, minus `obstacle_penalty · (1 − clearance / near_obstacle)` when
//! the step lands with a clearance (distance to the nearest obstacle beyond the footprint's
//! circumscribed radius) below `near_obstacle`, and `−time_per_step − collision_cost` for a
//! step that lands out of the domain. Goal cells are final with value 0. The transitions are
//! one Monte Carlo stencil per (heading cell, action), solved by the compiled
//! [`StencilBackup`].
//!
//! **Memory.** A building map's bounding box is mostly out of the domain, so nothing is held
//! per grid state beyond a bit: the kinds are a [`StateKinds`](rtqmdp_mdp::StateKinds), the
//! rewards are per x-y cell, and the backup (built by the first [`NavigateTask::backup`]; a
//! task opened for decisions never builds it) sweeps a compact index of the states in the
//! domain over a sparse layout. A solve folder's files keep their dense shapes, written chunk
//! by chunk (see the `stencil` module of `rtqmdp-mdp`).

use crate::config::{TransitionConfig, check_discount, check_positive, check_reward, config_hash};
use crate::error::{TaskError, invalid};
use crate::transitions::PoseStencils;
use rtqmdp_filter::{FilterSettings, LidarFilterConfig};
use rtqmdp_grid::{Axis, GridSpace, StateSpace};
use rtqmdp_map::{FreeSpaceMap, LidarConfig, Occupancy, OccupancyMap, distance_transform};
use rtqmdp_mdp::{
    ActionInfo, CellKind, Collision, Model, StateKindsBuilder, StencilBackup, StencilModel,
    Successor,
};
use rtqmdp_world::{
    ActionConfig, MapWorld, MotionNoiseConfig, Pose, World, WorldConfig, wrap_angle,
};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// The robot's footprint \[m\], centred on the pose (a rectangle's length along the heading).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum Footprint {
    /// A disc.
    Disc {
        /// Radius \[m\].
        radius: f64,
    },
    /// A rectangle.
    Rectangle {
        /// Extent along the heading \[m\].
        length: f64,
        /// Extent across the heading \[m\].
        width: f64,
    },
}

/// One action of the navigation task, per step in the robot frame (metres and radians).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NavigateAction {
    /// Unique name.
    pub name: String,
    /// Forward \[m\].
    pub forward: f64,
    /// Left \[m\].
    pub left: f64,
    /// Counter-clockwise turn \[rad\].
    pub turn: f64,
}

/// Motion noise per step (the world's model: a multiplicative error per axis, then additive
/// errors), in metres and radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavigateNoise {
    /// σ of the multiplicative error (dimensionless).
    pub scale_sigma: f64,
    /// σ of the additive error on forward and left \[m\].
    pub add_sigma_xy: f64,
    /// σ of the additive error on the turn \[rad\].
    pub add_sigma_theta: f64,
}

impl Default for NavigateNoise {
    fn default() -> Self {
        Self {
            scale_sigma: 0.1,
            add_sigma_xy: 0.01,
            add_sigma_theta: 0.03,
        }
    }
}

/// How close to the goal counts as arrived \[m, rad\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GoalTolerance {
    /// Largest distance of a cell centre from the goal position \[m\].
    pub xy: f64,
    /// Largest heading difference \[rad\].
    pub theta: f64,
}

impl Default for GoalTolerance {
    fn default() -> Self {
        Self {
            xy: 0.15,
            theta: 0.35,
        }
    }
}

/// The navigation task's configuration (TOML; metres and radians).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavigateConfig {
    /// The map's YAML file (`--map` overrides it).
    pub map: PathBuf,
    /// The goal pose `[x m, y m, θ rad]` (`--goal` overrides it).
    pub goal: Option<[f64; 3]>,
    /// Discount γ in (0, 1].
    pub discount: f64,
    /// Heading cells over 360°.
    pub heading_cells: usize,
    /// Cost of one step \[s\]; the step reward is its negative.
    pub time_per_step: f64,
    /// Extra cost of a step that collides (lands out of the domain).
    pub collision_cost: f64,
    /// Largest extra cost of a step landing next to an obstacle.
    pub obstacle_penalty: f64,
    /// Clearance below which the obstacle penalty applies \[m\] (0: none).
    pub near_obstacle: f64,
    /// Whether unknown cells are obstacles.
    pub unknown_is_obstacle: bool,
    /// The footprint.
    pub footprint: Footprint,
    /// The goal's tolerances.
    pub goal_tolerance: GoalTolerance,
    /// The actions, in index order; every action needs a mirror (left and turn negated).
    pub actions: Vec<NavigateAction>,
    /// Motion noise.
    pub motion_noise: NavigateNoise,
    /// Monte Carlo estimation of the stencils (`ball_samples` is unused).
    pub transitions: TransitionConfig,
    /// The simulated lidar of `rtqmdp navigate` (not part of the MDP: not in the hash).
    pub lidar: LidarConfig,
    /// The lidar localisers' parameters (the filter crate's; not part of the MDP: not in the
    /// hash). The world's filter section carries them as its `lidar` part.
    pub localisation: LidarFilterConfig,
}

impl Default for NavigateConfig {
    fn default() -> Self {
        let a = |name: &str, forward, left, turn| NavigateAction {
            name: name.into(),
            forward,
            left,
            turn,
        };
        Self {
            map: PathBuf::new(),
            goal: None,
            discount: 1.0,
            heading_cells: 36,
            time_per_step: 1.0,
            collision_cost: 100.0,
            obstacle_penalty: 1.0,
            near_obstacle: 0.2,
            unknown_is_obstacle: true,
            footprint: Footprint::Disc { radius: 0.2 },
            goal_tolerance: GoalTolerance::default(),
            actions: vec![
                a("F25", 0.25, 0.0, 0.0),
                a("F15L", 0.15, 0.0, 0.35),
                a("F15R", 0.15, 0.0, -0.35),
                a("TL", 0.0, 0.0, 0.35),
                a("TR", 0.0, 0.0, -0.35),
                a("B10", -0.10, 0.0, 0.0),
            ],
            motion_noise: NavigateNoise::default(),
            transitions: TransitionConfig {
                pose_samples: 4000,
                ..TransitionConfig::default()
            },
            lidar: LidarConfig::default(),
            localisation: LidarFilterConfig::default(),
        }
    }
}

fn map_error(e: rtqmdp_map::MapError) -> TaskError {
    TaskError::Invalid {
        field: "map".into(),
        expected: "a readable map_server map".into(),
        got: e.to_string(),
    }
}

impl NavigateConfig {
    /// Loads the map the configuration names.
    pub fn load_map(&self) -> Result<OccupancyMap, TaskError> {
        if self.map.as_os_str().is_empty() {
            return Err(invalid(
                "map",
                "a map YAML file (`--map FILE.yaml` or `map = \"FILE.yaml\"`)",
                "nothing",
            ));
        }
        OccupancyMap::load(&self.map).map_err(map_error)
    }

    /// The number of states (map cells × heading cells), reading the map.
    pub fn state_count(&self) -> Result<u64, TaskError> {
        let m = self.load_map()?;
        Ok((m.width() as u64 * m.height() as u64).saturating_mul(self.heading_cells.max(1) as u64))
    }

    /// An upper estimate of a solve's peak memory \[bytes\], reading the map: the solve holds
    /// per grid state about a bit (the kinds) and a chunk of the files it writes, and per state
    /// in the domain its values, policy, sparse layout and halos — so
    /// [`SOLVE_BYTES_PER_FREE_STATE`] per free map cell and heading (the domain lies within the
    /// free cells) plus [`SOLVE_BYTES_PER_GRID_STATE`] per grid state.
    pub fn solve_bytes_estimate(&self) -> Result<u64, TaskError> {
        let m = self.load_map()?;
        let nt = self.heading_cells.max(1) as u64;
        let free = m.cells().iter().filter(|&&o| !self.is_obstacle(o)).count() as u64;
        let grid = (m.width() as u64 * m.height() as u64).saturating_mul(nt);
        Ok(free
            .saturating_mul(nt)
            .saturating_mul(SOLVE_BYTES_PER_FREE_STATE)
            .saturating_add(grid.saturating_mul(SOLVE_BYTES_PER_GRID_STATE)))
    }

    /// Sets the map file.
    pub fn with_map(mut self, map: &Path) -> Self {
        self.map = map.to_path_buf();
        self
    }

    /// The world of this configuration on `map`, without the MDP: the footprint's free space
    /// (unknown cells obstacles when `unknown_is_obstacle`), the lidar, the actions, motion
    /// noise and localisers' settings. What a replay of a recording or a simulated run needs;
    /// [`NavigateTask::with_map`] builds the same world beside its MDP.
    pub fn map_world(&self, map: OccupancyMap) -> Result<World, TaskError> {
        let (_, covering) = footprint_discs(&self.footprint)?;
        let lidar = check_lidar(&self.lidar)?;
        let world = crate::error::check_world(&world_config(self)?)?;
        let space = FreeSpaceMap::new(&map, |o| self.is_obstacle(o), covering);
        Ok(world.on_map(MapWorld::new(map, space, lidar)))
    }

    /// Whether a cell of this occupancy blocks the footprint.
    fn is_obstacle(&self, o: Occupancy) -> bool {
        o == Occupancy::Occupied || (self.unknown_is_obstacle && o == Occupancy::Unknown)
    }
}

/// The checked lidar of a configuration (errors name `lidar.FIELD`).
fn check_lidar(l: &LidarConfig) -> Result<rtqmdp_map::Lidar, TaskError> {
    l.check("lidar").map_err(|e| match e {
        rtqmdp_map::MapError::Invalid {
            field,
            expected,
            got,
        } => TaskError::Invalid {
            field,
            expected: expected.into(),
            got,
        },
        other => map_error(other),
    })
}

/// Parses the goal `X,Y,THETA` (m, m, rad).
pub fn parse_goal(text: &str) -> Result<[f64; 3], TaskError> {
    parse_xyt("goal", text)
}

/// Parses a pose `X,Y,THETA` (m, m, rad), e.g. a start.
pub fn parse_pose(text: &str) -> Result<[f64; 3], TaskError> {
    parse_xyt("pose", text)
}

fn parse_xyt(field: &str, text: &str) -> Result<[f64; 3], TaskError> {
    let parts: Vec<Option<f64>> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
        .collect();
    match parts.as_slice() {
        &[Some(x), Some(y), Some(t)] => Ok([x, y, t]),
        _ => Err(invalid(
            field,
            "three finite numbers X,Y,THETA (metres, metres, radians)",
            format!("{text:?}"),
        )),
    }
}

/// The share of a map's states that cannot reach the goal, found before the solve by the
/// reachability pass over the stencils ([`StencilModel::block_unreachable`]), and, after it,
/// the share whose best action is more likely than not to collide: the check every solve of
/// the map task records (`solve.json` → `task_facts.reachability`) and warns about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Reachability {
    /// Free, non-goal states (regular before the reachability pass).
    pub regular_states: u64,
    /// Of those, the states from which no policy reaches the goal (the free space is split by
    /// a wall, or a gap narrower than the footprint): classified out of the domain.
    pub unreachable_states: u64,
    /// Regular states (after the pass) whose best action collides with probability ≥ ½
    /// (`None` before a solve).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collision_preferring_states: Option<u64>,
}

/// The share of states above which [`Reachability::warnings`] warns (2 %; `docs/world.md`,
/// "What a collision costs on a map").
pub const REACHABILITY_WARNING_SHARE: f64 = 0.02;

impl Reachability {
    /// The share of free, non-goal states that cannot reach the goal (0 when there are none).
    pub fn unreachable_share(&self) -> f64 {
        share(self.unreachable_states, self.regular_states)
    }

    /// The share of the remaining regular states whose best action more likely than not
    /// collides (`None` before a solve).
    pub fn collision_preferring_share(&self) -> Option<f64> {
        self.collision_preferring_states
            .map(|c| share(c, self.regular_states - self.unreachable_states))
    }

    /// Warnings for the user: when more than [`REACHABILITY_WARNING_SHARE`] of the states
    /// cannot reach the goal, or prefer a collision.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.unreachable_share() > REACHABILITY_WARNING_SHARE {
            out.push(format!(
                "the goal cannot be reached from {} of the {} free states ({:.1} %): the free space is split (by a wall, or a gap narrower than the footprint); those states are treated as blocked (out of the domain)",
                self.unreachable_states,
                self.regular_states,
                100.0 * self.unreachable_share()
            ));
        }
        if let (Some(c), Some(f)) = (
            self.collision_preferring_states,
            self.collision_preferring_share(),
        ) && f > REACHABILITY_WARNING_SHARE
        {
            out.push(format!(
                "the best action of {c} of the {} reachable states ({:.1} %) collides with probability >= 1/2: check the footprint, the actions and collision_cost",
                self.regular_states - self.unreachable_states,
                100.0 * f
            ));
        }
        out
    }
}

fn share(part: u64, whole: u64) -> f64 {
    if whole == 0 {
        0.0
    } else {
        part as f64 / whole as f64
    }
}

/// Bytes per free map cell and heading in [`NavigateConfig::solve_bytes_estimate`]: measured
/// peaks were 62 B per regular state on an 82 M-state building map (296 MB for 4.8 M regular
/// states) and about 45 B per grid state on a mostly free 9 M-state floor (390 MiB); 64 bounds both.
pub const SOLVE_BYTES_PER_FREE_STATE: u64 = 64;
/// Bytes per grid state in [`NavigateConfig::solve_bytes_estimate`] (the kinds' bit and rank,
/// the chunk buffers of the dense files, rounded up).
pub const SOLVE_BYTES_PER_GRID_STATE: u64 = 1;

/// The map's YAML in a solve folder (beside [`RECORDED_IMAGE`]).
pub const RECORDED_MAP: &str = "map.yaml";
/// The map's image in a solve folder.
pub const RECORDED_IMAGE: &str = "map.pgm";

impl NavigateConfig {
    /// This configuration as recorded in the solve folder `dir`: a relative map path is
    /// taken relative to the folder (where [`NavigateTask::recorded_files`] put the map).
    pub fn resolved_in(mut self, dir: &Path) -> Self {
        if self.map.is_relative() && !self.map.as_os_str().is_empty() {
            self.map = dir.join(&self.map);
        }
        self
    }
}

/// The checked navigation task.
pub struct NavigateTask {
    config: NavigateConfig,
    map: OccupancyMap,
    world: World,
    /// The MDP: kinds a bit per state, rewards per x-y cell, the stencils.
    model: StencilModel,
    /// Its compiled Bellman operator, built by the first [`backup`](NavigateTask::backup)
    /// (a task opened for decisions never builds it).
    backup: std::sync::OnceLock<StencilBackup>,
    /// Goal in mm, mm, rad.
    goal: [f64; 3],
    hash: String,
    /// What the reachability pass found (before any solve).
    reachability: Reachability,
}

const MM: f64 = 1000.0;

/// What a collision does in the navigation task's MDP, as its configuration hash records it.
const COLLISION_SEMANTICS: &str = "collision keeps the robot in place";

impl NavigateTask {
    /// Checks `config`, loads its map, classifies the cells and samples the stencils.
    pub fn new(config: NavigateConfig) -> Result<Self, TaskError> {
        let map = config.load_map()?;
        Self::with_map(config, map)
    }

    /// As [`new`](Self::new) with the map given (`config.map` is only recorded).
    pub fn with_map(config: NavigateConfig, map: OccupancyMap) -> Result<Self, TaskError> {
        let c = &config;
        check_discount(c.discount)?;
        let Some(goal) = c.goal else {
            return Err(invalid(
                "goal",
                "a goal pose (`--goal X,Y,THETA` or `goal = [x, y, theta]`)",
                "nothing",
            ));
        };
        if goal.iter().any(|v| !v.is_finite()) {
            return Err(invalid("goal", "three finite numbers", format!("{goal:?}")));
        }
        if !(2..=360).contains(&c.heading_cells) {
            return Err(invalid(
                "heading_cells",
                "a number in 2..=360",
                c.heading_cells,
            ));
        }
        let step = check_positive("time_per_step", c.time_per_step)?;
        check_reward("time_per_step", step)?;
        let collision = check_reward("collision_cost", c.collision_cost)?;
        if collision < 0.0 {
            return Err(invalid("collision_cost", "a cost >= 0", collision));
        }
        let penalty = check_reward("obstacle_penalty", c.obstacle_penalty)?;
        if penalty < 0.0 {
            return Err(invalid("obstacle_penalty", "a cost >= 0", penalty));
        }
        if !(c.near_obstacle.is_finite() && c.near_obstacle >= 0.0) {
            return Err(invalid(
                "near_obstacle",
                "a distance >= 0 (m)",
                c.near_obstacle,
            ));
        }
        let (radius, covering) = footprint_discs(&c.footprint)?;
        check_positive("goal_tolerance.xy", c.goal_tolerance.xy)?;
        if !(c.goal_tolerance.theta.is_finite() && c.goal_tolerance.theta >= 0.0) {
            return Err(invalid(
                "goal_tolerance.theta",
                "an angle >= 0 (rad)",
                c.goal_tolerance.theta,
            ));
        }
        c.transitions.check("transitions")?;
        let lidar = check_lidar(&c.lidar)?;
        let world = crate::error::check_world(&world_config(c)?)?;

        let (w, h, nt) = (map.width(), map.height(), c.heading_cells);
        let res = map.resolution() * MM;
        let [ox, oy] = map.origin();
        let theta = Axis::new("theta", -180.0, 180.0, 360.0 / nt as f64, true)?;
        let grid = GridSpace::new(
            "pose",
            vec![
                Axis::with_count("x", ox * MM, res, w, false)?,
                Axis::with_count("y", oy * MM, res, h, false)?,
                theta.clone(),
            ],
        )?;
        let obstacle = |o: Occupancy| c.is_obstacle(o);
        let dt = distance_transform(&map, obstacle);
        let space = FreeSpaceMap::new(&map, obstacle, covering.clone());
        let world = world.on_map(MapWorld::new(map.clone(), space, lidar));
        let r = map.resolution();
        // The obstacle cell's half-width, and the disc centre's distance from its cell centre.
        let margin = r / 2.0;
        let half_cell = PI / nt as f64;
        let mut kinds = StateKindsBuilder::with_capacity(w * h * nt);
        let (mut finals, mut regular_states) = (0usize, 0u64);
        let gx = goal[0];
        let gy = goal[1];
        for ix in 0..w {
            for iy in 0..h {
                let [cx, cy] = map.centre(ix, iy);
                let near_goal = (cx - gx).hypot(cy - gy) <= c.goal_tolerance.xy;
                for it in 0..nt {
                    let th = theta.centre(it).to_radians();
                    let blocked = covering.iter().any(|&(off, rho)| {
                        if off == 0.0 {
                            return dt[ix * h + iy] < rho + margin;
                        }
                        let (px, py) = (cx + off * th.cos(), cy + off * th.sin());
                        match map.cell_of(px, py) {
                            // The disc centre within a cell of its lookup, and within the
                            // heading cell's rotation.
                            Some((jx, jy)) => {
                                dt[jx * h + jy]
                                    < rho + margin + r / 2f64.sqrt() + off.abs() * half_cell.sin()
                            }
                            None => true,
                        }
                    });
                    kinds.push(if blocked {
                        CellKind::OutOfDomain
                    } else if near_goal
                        && wrap_angle(th - goal[2]).abs() <= c.goal_tolerance.theta + half_cell
                    {
                        finals += 1;
                        CellKind::Final(0.0)
                    } else {
                        regular_states += 1;
                        CellKind::Regular
                    });
                }
            }
        }
        if finals == 0 {
            return Err(invalid(
                "goal",
                "a pose with a free cell (for the footprint) within goal_tolerance of it",
                format!(
                    "({:?}, {:?}, {:?}) on {}",
                    goal[0],
                    goal[1],
                    goal[2],
                    c.map.display()
                ),
            ));
        }
        let landing = dt
            .iter()
            .map(|&d| {
                let clearance = (d - radius).max(0.0);
                let near = if c.near_obstacle > 0.0 && clearance < c.near_obstacle {
                    penalty * (1.0 - clearance / c.near_obstacle)
                } else {
                    0.0
                };
                (-step - near) as f32
            })
            .collect();
        let stencils = PoseStencils::sample(
            &world,
            res,
            res,
            &theta,
            c.transitions.pose_samples,
            c.transitions.seed,
        );
        let mut model = StencilModel::new(
            grid,
            world.actions.len(),
            stencils.to_lists(),
            kinds.finish(),
            landing,
            (-step - collision) as f32,
            c.discount,
            0.0,
        )?
        .with_collision(Collision::Stay);
        let reachability = Reachability {
            regular_states,
            unreachable_states: model.block_unreachable(),
            collision_preferring_states: None,
        };
        let hash = Self::config_hash_with_map(&config, &map)?;
        Ok(Self {
            goal: [goal[0] * MM, goal[1] * MM, goal[2]],
            config,
            map,
            world,
            model,
            backup: std::sync::OnceLock::new(),
            hash,
            reachability,
        })
    }

    /// The goal pose (mm, mm, rad).
    pub fn goal(&self) -> [f64; 3] {
        self.goal
    }
    /// The configuration.
    pub fn config(&self) -> &NavigateConfig {
        &self.config
    }
    /// The map.
    pub fn map(&self) -> &OccupancyMap {
        &self.map
    }
    /// The world: the actions (mm, rad) and motion noise of the particle view.
    pub fn world(&self) -> &World {
        &self.world
    }
    /// The compiled Bellman operator the solver sweeps, built on the first call (its sparse
    /// Jacobi layout; the sweep buffers are allocated by the first sweep). Its states are the
    /// compact index of the states in the domain: [`Backup::to_dense`](rtqmdp_mdp::Backup::to_dense)
    /// or [`Backup::expand`](rtqmdp_mdp::Backup::expand) give a solution over the task's states.
    pub fn backup(&self) -> Result<&StencilBackup, TaskError> {
        if let Some(b) = self.backup.get() {
            return Ok(b);
        }
        let b = StencilBackup::new(self.model.clone())?;
        Ok(self.backup.get_or_init(|| b))
    }
    /// Solves the task with `vi` through its [`backup`](Self::backup) and returns V\* and π\*
    /// over all the task's states (a dense copy of the compact solution: for small maps, tests
    /// and examples; a solve folder is written chunk by chunk instead).
    pub fn solve_dense(
        &self,
        vi: &rtqmdp_mdp::ValueIteration,
    ) -> Result<rtqmdp_mdp::Solution, TaskError> {
        use rtqmdp_mdp::Backup;
        let b = self.backup()?;
        let mut sol = vi.solve(b)?;
        (sol.values, sol.policy) = b.to_dense(&sol.values, &sol.policy);
        Ok(sol)
    }
    /// The MDP as a stencil model (the kinds of the states, the rewards, the stencils).
    pub fn model(&self) -> &StencilModel {
        &self.model
    }
    /// The pose grid (x, y in mm; θ in degrees).
    pub fn grid(&self) -> &GridSpace {
        self.model.space().subspace(0)
    }

    /// What the reachability pass found when the task was built: how many free, non-goal
    /// states cannot reach the goal (classified out of the domain). See [`Reachability`].
    pub fn reachability(&self) -> Reachability {
        self.reachability
    }

    /// [`reachability`](Self::reachability) with the count of regular states whose action in
    /// `policy` collides with probability ≥ ½. `policy` holds π\* codes by state, either over
    /// every state (as a solve folder's files) or over the backup's compact index of the states
    /// in the domain (as a solve's `Solution` holds them).
    pub fn checked_policy(&self, policy: &[u8]) -> Reachability {
        let model = &self.model;
        let kinds = model.kinds();
        let m = model.n_actions();
        let dense = policy.len() == kinds.len();
        let preferring = policy
            .iter()
            .enumerate()
            .filter(|&(i, &a)| {
                let s = if dense { i } else { kinds.dense(i) };
                (a as usize) < m
                    && model.cell_kind(s) == CellKind::Regular
                    && model.collision_probability(s, a as usize) >= 0.5
            })
            .count() as u64;
        Reachability {
            collision_preferring_states: Some(preferring),
            ..self.reachability
        }
    }

    /// The configuration a solve folder records for this task: the map named as
    /// [`RECORDED_MAP`], the copy the folder holds ([`recorded_files`](Self::recorded_files)),
    /// so that the folder opens from anywhere (the path as typed did not).
    pub fn recorded_config(&self) -> NavigateConfig {
        NavigateConfig {
            map: PathBuf::from(RECORDED_MAP),
            ..self.config.clone()
        }
    }

    /// The map as files to keep in a solve folder: [`RECORDED_MAP`] and [`RECORDED_IMAGE`]
    /// (the cells as loaded, so the configuration hash is the same).
    pub fn recorded_files(&self) -> Vec<(&'static str, Vec<u8>)> {
        let (yaml, pgm) = self.map.encode(RECORDED_IMAGE);
        vec![(RECORDED_MAP, yaml.into_bytes()), (RECORDED_IMAGE, pgm)]
    }

    /// The configuration hash a task built from `config` has ([`config_hash`](Self::config_hash)),
    /// computed without building it: only the map is read (its cells are part of the hash).
    pub fn config_hash_for(config: &NavigateConfig) -> Result<String, TaskError> {
        let map = config.load_map()?;
        Self::config_hash_with_map(config, &map)
    }

    /// [`config_hash_for`](Self::config_hash_for) with the map given.
    pub fn config_hash_with_map(
        config: &NavigateConfig,
        map: &OccupancyMap,
    ) -> Result<String, TaskError> {
        let c = config;
        let Some(goal) = c.goal else {
            return Err(invalid(
                "goal",
                "a goal pose (`--goal X,Y,THETA` or `goal = [x, y, theta]`)",
                "nothing",
            ));
        };
        let mut fingerprint = rtqmdp_world::FNV1A64_OFFSET;
        for &o in map.cells() {
            fingerprint = rtqmdp_world::fnv1a64_step(fingerprint, o as u8);
        }
        Ok(config_hash(
            // the task's one spelling of its name
            <NavigateTask as rtqmdp_decide::ParticleTask>::NAME,
            &(
                (
                    map.width(),
                    map.height(),
                    map.resolution(),
                    map.origin(),
                    fingerprint,
                ),
                goal,
                &c.discount,
                &c.heading_cells,
                &c.time_per_step,
                &c.collision_cost,
                &c.obstacle_penalty,
                &c.near_obstacle,
                &c.unknown_is_obstacle,
                &c.footprint,
                &c.goal_tolerance,
                &c.actions,
                &c.motion_noise,
                &c.transitions,
                // what a collision does (issue #31): a solve with terminal collisions, made
                // before it, has another hash and is never reused
                COLLISION_SEMANTICS,
            ),
        ))
    }

    /// Hash of everything that changes the MDP (the map's cells included, not its path).
    pub fn config_hash(&self) -> &str {
        &self.hash
    }
    /// The step reward (−time_per_step).
    pub fn step_reward(&self) -> f64 {
        -self.config.time_per_step
    }
    /// Reward of landing in x-y cell `(ix, iy)` (the step and the obstacle penalty).
    pub fn landing_reward(&self, ix: usize, iy: usize) -> f64 {
        self.model.landing_reward(ix, iy) as f64
    }
    /// Whether a continuous pose (mm, rad) is within the goal's tolerances.
    pub fn is_final(&self, pose: &Pose) -> bool {
        let t = &self.config.goal_tolerance;
        (pose.x - self.goal[0]).hypot(pose.y - self.goal[1]) <= t.xy * MM
            && wrap_angle(pose.theta - self.goal[2]).abs() <= t.theta
    }
}

/// The footprint's circumscribed radius and its covering discs `(offset along the heading,
/// radius)` \[m\].
fn footprint_discs(f: &Footprint) -> Result<(f64, Vec<(f64, f64)>), TaskError> {
    match *f {
        Footprint::Disc { radius } => {
            let r = check_positive("footprint.radius", radius)?;
            Ok((r, vec![(0.0, r)]))
        }
        Footprint::Rectangle { length, width } => {
            let l = check_positive("footprint.length", length)?;
            let w = check_positive("footprint.width", width)?;
            let k = (l / w).ceil().clamp(1.0, 64.0) as usize;
            let seg = l / k as f64;
            let rho = (w / 2.0).hypot(seg / 2.0);
            let discs = (0..k)
                .map(|i| ((i as f64 + 0.5) * seg - l / 2.0, rho))
                .collect();
            Ok(((l / 2.0).hypot(w / 2.0), discs))
        }
    }
}

/// The world whose actions and noise are the task's (in mm and degrees, as a world is).
fn world_config(c: &NavigateConfig) -> Result<WorldConfig, TaskError> {
    let n = &c.motion_noise;
    for (k, v) in [
        ("motion_noise.scale_sigma", n.scale_sigma),
        ("motion_noise.add_sigma_xy", n.add_sigma_xy),
        ("motion_noise.add_sigma_theta", n.add_sigma_theta),
    ] {
        if !(v.is_finite() && (0.0..=1e3).contains(&v)) {
            return Err(invalid(k, "a standard deviation in [0, 1000]", v));
        }
    }
    for (i, a) in c.actions.iter().enumerate() {
        for (k, v) in [("forward", a.forward), ("left", a.left), ("turn", a.turn)] {
            if !(v.is_finite() && v.abs() <= 100.0) {
                return Err(invalid(
                    format!("actions[{i}].{k}"),
                    "a finite number of magnitude <= 100",
                    v,
                ));
            }
        }
    }
    c.localisation.check("localisation").map_err(|e| match e {
        rtqmdp_filter::FilterError::Invalid {
            path,
            expected,
            found,
        } => invalid(path, expected, found),
        other => invalid("localisation", "the lidar localisers' parameters", other),
    })?;
    let mut world = WorldConfig {
        actions: c
            .actions
            .iter()
            .map(|a| ActionConfig {
                name: a.name.clone(),
                dx: a.forward * MM,
                dy: a.left * MM,
                dtheta: a.turn.to_degrees(),
            })
            .collect(),
        motion_noise: MotionNoiseConfig {
            scale_sigma: n.scale_sigma,
            add_sigma_xy: n.add_sigma_xy * MM,
            add_sigma_theta: n.add_sigma_theta.to_degrees(),
        },
        ..WorldConfig::default()
    };
    FilterSettings {
        lidar: c.localisation.clone(),
        ..FilterSettings::default()
    }
    .store(&mut world);
    Ok(world)
}

impl Model for NavigateTask {
    fn space(&self) -> &StateSpace {
        self.model.space()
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
        self.model.cell_kind(s)
    }
    fn successors(&self, s: usize, a: usize, visit: &mut dyn FnMut(Successor, f32, f32)) {
        self.model.successors(s, a, visit)
    }
}
