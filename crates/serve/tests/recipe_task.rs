//! **The recipe for a new task, done.** A toy task — a one-dimensional corridor along the
//! keeper field's x axis — is written in this one file and registered by one line
//! (`Catalog::builtin().register::<Corridor>()`); then it is solved into a solve folder by the
//! library's one solve path, served over the JSON-lines protocol, and driven in the closed
//! loop (simulator, uniform MCL, real-time Q_MDP). Copy this file to start a task of your own:
//!
//! 1. the MDP: `impl rtqmdp_mdp::Model` (cells, actions, successors, rewards);
//! 2. the particle view: `impl rtqmdp_decide::ParticleTask` (which cell a particle is in,
//!    where an action takes it);
//! 3. the catalog's view: `impl rtqmdp_serve::ServedTask` (its configuration, how it is
//!    solved, what a request's observation is);
//! 4. one registration line: `register::<Corridor>()` here, or an `entry::<Corridor>()` in
//!    `rtqmdp_serve::TASKS` (`crates/serve/src/registry.rs`) to make it built in — then
//!    `rtqmdp solve corridor`, `rtqmdp decide`, `rtqmdp.solve("corridor")` know it.

use rtqmdp_decide::{
    Landing, ParticleClass, ParticleTask, PrepBatch, RealTimeQmdp, RtConfig, Solved, ValueTable,
};
use rtqmdp_filter::{FilterKind, Localiser};
use rtqmdp_grid::{Axis, GridSpace, StateSpace};
use rtqmdp_mdp::{ActionInfo, Backup, CellKind, ExplicitBackup, Model, Successor};
use rtqmdp_serve::{Catalog, RobotBall, ServeError, ServedTask, SolveSettings};
use rtqmdp_sim::Simulator;
use rtqmdp_sim::closed_loop::{Fixed, LoopObserver, StopWhen, simulate};
use rtqmdp_tasks::TaskError;
use rtqmdp_world::{Motion, Pose, World, WorldConfig, rng_from_seed};

/// The corridor's configuration (TOML; missing fields take the defaults).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
struct CorridorConfig {
    /// Cell width along x \[mm\].
    width: f64,
    /// The goal: every x at or beyond it is final \[mm\].
    goal_x: f64,
    /// Reward of one step.
    step: f64,
    /// Discount γ.
    discount: f64,
}

impl Default for CorridorConfig {
    fn default() -> Self {
        Self {
            width: 200.0,
            goal_x: 1400.0,
            step: -1.0,
            discount: 1.0,
        }
    }
}

/// The corridor: x from −2000 to 2000 mm in cells of `width`; the heading and y are not part
/// of the state. An action moves the robot by its nominal forward displacement (the MDP
/// assumes heading 0; a particle moves along its own heading).
struct Corridor {
    config: CorridorConfig,
    hash: String,
    space: StateSpace,
    world: World,
}

const LO: f64 = -2000.0;
const HI: f64 = 2000.0;

impl Corridor {
    fn new(config: CorridorConfig) -> Result<Self, TaskError> {
        let axis = Axis::new("x", LO, HI, config.width, false).map_err(|e| TaskError::Invalid {
            field: "width".into(),
            expected: "a cell width that divides the corridor".into(),
            got: e.to_string(),
        })?;
        let space = StateSpace::single(GridSpace::new("corridor", vec![axis]).unwrap());
        let world = WorldConfig::default().check().unwrap();
        let hash = Self::hash_of(&config);
        Ok(Self {
            config,
            hash,
            space,
            world,
        })
    }
    fn hash_of(config: &CorridorConfig) -> String {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        toml::to_string(config).unwrap().hash(&mut h);
        format!("{:016x}", h.finish())
    }
    fn axis(&self) -> &Axis {
        &self.space.subspaces()[0].axes()[0]
    }
    fn cell_of(&self, x: f64) -> Option<usize> {
        self.axis().locate(x)
    }
}

impl Model for Corridor {
    fn space(&self) -> &StateSpace {
        &self.space
    }
    fn n_actions(&self) -> usize {
        self.world.actions.len()
    }
    fn action_info(&self, a: usize) -> ActionInfo {
        ActionInfo::named(self.world.actions.get(a).name.clone())
    }
    fn discount(&self) -> f64 {
        self.config.discount
    }
    fn cell_kind(&self, s: usize) -> CellKind {
        if self.axis().centre(s) >= self.config.goal_x {
            CellKind::Final(0.0)
        } else {
            CellKind::Regular
        }
    }
    fn successors(&self, s: usize, a: usize, visit: &mut dyn FnMut(Successor, f32, f32)) {
        let x = self.axis().centre(s) + self.world.actions.get(a).motion.dx;
        let to = self
            .cell_of(x)
            .map_or(Successor::OutOfDomain, Successor::State);
        visit(to, 1.0, self.config.step as f32);
    }
}

impl ParticleTask for Corridor {
    type Prep = Pose;
    type Observation = ();
    type Ctx = ();
    type Tables = ();
    type Batch = PrepBatch<Pose>;
    const NAME: &'static str = "corridor";

    fn config_hash(&self) -> &str {
        &self.hash
    }
    fn world(&self) -> &World {
        &self.world
    }
    fn step_reward(&self) -> f64 {
        self.config.step
    }
    fn out_of_domain_reward(&self) -> f64 {
        -100.0
    }
    fn context(&self, _observation: &()) {}
    fn prepare(&self, pose: &Pose, _ctx: &()) -> (ParticleClass, Pose) {
        let class = match self.cell_of(pose.x) {
            None => ParticleClass::OutOfDomain,
            Some(cell) => match self.cell_kind(cell) {
                CellKind::Final(v) => ParticleClass::Final {
                    value: v as f64,
                    cell,
                },
                _ => ParticleClass::Regular { cell },
            },
        };
        (class, *pose)
    }
    fn tables(&self) {}
    fn prepare_with(&self, pose: &Pose, ctx: &(), _tables: &()) -> (ParticleClass, Pose) {
        self.prepare(pose, ctx)
    }
    fn successor(&self, p: &Pose, _ctx: &(), m: &Motion) -> Landing {
        let x = p.x + m.dx * p.theta.cos() - m.dy * p.theta.sin();
        match self.cell_of(x) {
            Some(cell) => Landing {
                reward: self.config.step,
                cell: Some(cell),
            },
            None => Landing {
                reward: self.config.step - 100.0,
                cell: None,
            },
        }
    }
    fn batch_values(
        &self,
        batch: &mut PrepBatch<Pose>,
        ctx: &(),
        nominal: &Motion,
        values: &ValueTable<'_>,
        q: &mut [f64],
    ) {
        for (j, (p, f)) in batch.preps.iter().zip(&batch.factors).enumerate() {
            q[j] = values.value_of(&self.successor(p, ctx, &f.realise(nominal)));
        }
    }
}

impl ServedTask for Corridor {
    type Config = CorridorConfig;
    const HAS_BALL: bool = false;
    const ABOUT: &'static str = "A toy corridor along the field's x axis (the task recipe).";
    fn config_hash_of(config: &CorridorConfig) -> Result<String, TaskError> {
        Ok(Self::hash_of(config))
    }
    fn state_count(config: &CorridorConfig) -> Result<u64, TaskError> {
        Ok(((HI - LO) / config.width).ceil() as u64)
    }
    fn discount_mut(config: &mut CorridorConfig) -> &mut f64 {
        &mut config.discount
    }
    fn for_decisions(config: CorridorConfig) -> Result<Self, TaskError> {
        Self::new(config)
    }
    fn build(config: CorridorConfig) -> Result<Self, TaskError> {
        Self::new(config)
    }
    fn observation(_ball: Option<RobotBall>) -> Result<(), ServeError> {
        Ok(())
    }
    fn with_backup<R>(&self, f: impl FnOnce(&dyn Backup) -> R) -> Result<R, TaskError> {
        Ok(f(&ExplicitBackup::new(self)?))
    }
}

#[test]
fn a_task_registered_by_one_line_is_solved_served_and_driven_in_the_closed_loop() {
    // the one registration line
    let catalog = Catalog::builtin().register::<Corridor>();
    assert!(catalog.find("corridor").is_some(), "{}", catalog.names());
    assert!(catalog.find("keeper").is_some());

    // solved into a folder by the library's one solve path
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("corridor");
    let task = Corridor::new(CorridorConfig::default()).unwrap();
    let settings = SolveSettings {
        threads: 1,
        ..SolveSettings::default()
    };
    let solution = rtqmdp_serve::solve_into(
        &task,
        CorridorConfig::default(),
        &folder,
        &settings,
        &mut rtqmdp_serve::Quiet,
    )
    .unwrap();
    assert_eq!(solution.stop_reason.to_string(), "converged");
    let manifest = rtqmdp_policy::SolveFolder::new(&folder).verify().unwrap();
    assert_eq!(manifest.task, "corridor");
    // V* counts the steps to the goal: the cell just before it is one step away
    let before_goal = task.cell_of(1300.0).unwrap();
    assert!(solution.values[before_goal] < 0.0 && solution.values[before_goal] >= -1.0);
    assert!(solution.values[task.cell_of(-1900.0).unwrap()] < solution.values[before_goal]);

    // served over the JSON-lines protocol
    let mut policy = rtqmdp_serve::DecisionPolicy::open_in(
        &catalog,
        &folder,
        &rtqmdp_serve::OpenOptions::default(),
    )
    .unwrap();
    let requests = concat!(
        r#"{"particles": [[-1000, 0, 0], [-900, 0, 0], [-1100, 0, 0]], "units": "mm-deg"}"#,
        "\n",
        r#"{"particles": [[0, 0, 0]], "ball": {"r": 500, "phi": 0}, "units": "mm-deg"}"#,
        "\n"
    );
    let mut out = Vec::new();
    rtqmdp_serve::serve(&mut policy, &mut requests.as_bytes(), &mut out).unwrap();
    let lines: Vec<serde_json::Value> = String::from_utf8(out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    let name = lines[0]["action"].as_str().expect("an action");
    let forward = task
        .world
        .actions
        .iter()
        .find(|a| a.name == name)
        .unwrap()
        .motion
        .dx;
    assert!(forward > 0.0, "the corridor's goal is ahead: {name}");
    // the corridor has no ball: a request with one is refused, naming the field
    assert!(
        lines[1]["error"].as_str().unwrap().contains("ball"),
        "{:?}",
        lines[1]
    );

    // driven in the closed loop: simulator, uniform MCL, real-time Q_MDP
    let file = rtqmdp_policy::PolicyFile::open(&folder.join("policy.rtqp"), None).unwrap();
    let solved = Solved::from_file(&task, &file).unwrap();
    let mut decider = RealTimeQmdp::new(solved, RtConfig::default()).unwrap();
    let start = Pose::from_degrees(-1200.0, 0.0, 0.0);
    let mut sim = Simulator::new(&task.world, start, 7).unwrap();
    let mut rng = rng_from_seed(7, 2);
    let mut filter: Box<dyn Localiser> = FilterKind::UNIFORM
        .build(&task.world, 300, &mut rng)
        .unwrap();
    let goal_x = task.config.goal_x;
    let mut stop = StopWhen(|sim: &Simulator| sim.pose().x >= goal_x);
    let mut observers: Vec<&mut dyn LoopObserver<()>> = vec![&mut stop];
    let end = simulate(
        &mut sim,
        &mut filter,
        &mut Fixed(()),
        &mut decider,
        &mut rng,
        400,
        &mut observers,
    )
    .unwrap();
    assert!(
        sim.pose().x >= goal_x,
        "the robot did not reach the corridor's goal in {} steps: {:?}",
        end.steps,
        sim.pose()
    );
}
