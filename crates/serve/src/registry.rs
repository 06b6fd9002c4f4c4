//! **The one registration point of a task for decisions**: a task is served (by `rtqmdp
//! decide`, the Python binding, [`DecisionPolicy::open`](crate::DecisionPolicy::open)) once it
//! implements [`ServedTask`] and has one entry in [`TASKS`].

use crate::error::ServeError;
use crate::policy::{Decider, Served};
use crate::request::RobotBall;
use rtqmdp_decide::ParticleTask;
use rtqmdp_mdp::{Backup, Model, StencilBackup, SweepMode};
use rtqmdp_policy::{PolicyFile, StateArrays};
use rtqmdp_tasks::{
    BallEstimate, KeeperConfig, KeeperTask, NavigateConfig, NavigateTask, ReturnConfig, ReturnTask,
    TaskError,
};

/// A task of the catalog: everything the tools ask of a task by its name — its configuration
/// (`config show`), solving (the Bellman operator and sweep mode it prefers), export, what a
/// solve folder records, its figures, opening for decisions and serving. Implement it for the
/// task's type and add one [`entry`] to [`TASKS`] (or [`Catalog::register`] it at run time).
pub trait ServedTask: ParticleTask + Model + Send + Sync + Sized + 'static {
    /// Its configuration (TOML; missing fields take the defaults).
    type Config: serde::de::DeserializeOwned + serde::Serialize + Default + Clone + Send + Sync;

    /// Whether a request may carry a ball estimate.
    const HAS_BALL: bool;

    /// Other names the command line accepts for it.
    const ALIASES: &'static [&'static str] = &[];

    /// One line saying what the task is (the command line's help).
    const ABOUT: &'static str;

    /// The configuration hash of the task `config` gives, computed without building it (a
    /// map task reads its map): compared with a policy's before anything large is built.
    fn config_hash_of(config: &Self::Config) -> Result<String, TaskError>;

    /// The number of states a solve of `config` has, computed from its axes (a map task
    /// reads its map) without building anything.
    fn state_count(config: &Self::Config) -> Result<u64, TaskError>;

    /// An upper estimate of a solve's peak memory \[bytes\] for `config`, checked against the
    /// available memory before anything large is built: by default
    /// [`state_count`](Self::state_count) × [`BYTES_PER_STATE`](rtqmdp_tasks::config::BYTES_PER_STATE);
    /// the map task counts its free cells (its solve holds little per state out of the domain).
    fn solve_bytes(config: &Self::Config) -> Result<u64, TaskError> {
        Ok(Self::state_count(config)?.saturating_mul(rtqmdp_tasks::config::BYTES_PER_STATE))
    }

    /// The discount γ of `config`, to override it (`--discount`).
    fn discount_mut(config: &mut Self::Config) -> &mut f64;

    /// Sets the map file and the goal pose (metres, radians) of a task on a map; returns
    /// `false`, changing nothing, for a task without a map.
    fn set_map_goal(
        _config: &mut Self::Config,
        _map: Option<&std::path::Path>,
        _goal: Option<[f64; 3]>,
    ) -> bool {
        false
    }

    /// `config` with every default written out (`rtqmdp config show`): the sections the
    /// task carries unread, such as the world's `[filter]`, filled in by their owners.
    fn completed(config: Self::Config) -> Result<Self::Config, ServeError> {
        Ok(config)
    }

    /// Why `config` cannot be checked as it stands (a map task without its map), if it cannot.
    fn unchecked_note(_config: &Self::Config) -> Option<&'static str> {
        None
    }

    /// The task for decisions: the grid, the cell kinds and the rewards, never the sampled
    /// transition tables (they are sampled on first use only, which decisions never make).
    fn for_decisions(config: Self::Config) -> Result<Self, TaskError>;

    /// The task's observation for a request's ball (`None`: not seen).
    fn observation(ball: Option<RobotBall>) -> Result<Self::Observation, ServeError>;

    /// The complete task for solving (transition tables sampled).
    fn build(config: Self::Config) -> Result<Self, TaskError>;

    /// The sweep mode a solve uses unless told otherwise.
    fn default_mode() -> SweepMode {
        SweepMode::BlockGaussSeidel {
            block: crate::solve::DEFAULT_BLOCK,
        }
    }

    /// Runs `f` on the Bellman operator a solve sweeps (a factorised or compiled backup,
    /// bit-identical to the task's explicit model).
    fn with_backup<R>(&self, f: impl FnOnce(&dyn Backup) -> R) -> Result<R, TaskError>;

    /// Statistics of the task's transition tables for `solve.json` (null when it has none).
    fn table_stats(&self) -> serde_json::Value {
        serde_json::Value::Null
    }

    /// Facts about the task and its solved policy (π\* codes by state) that a solve records in
    /// `solve.json` under `task_facts` (null: none), with warnings for the user: the map task's
    /// reachability of the goal and its collision-preferring states.
    fn solve_facts(&self, _policy: &[u8]) -> (serde_json::Value, Vec<String>) {
        (serde_json::Value::Null, Vec::new())
    }

    /// The warnings of the `task_facts` a solve recorded (what [`solve_facts`] warned about),
    /// for the tools that open the folder later: the server and Python repeat them.
    ///
    /// [`solve_facts`]: ServedTask::solve_facts
    fn facts_warnings(_facts: &serde_json::Value) -> Vec<String> {
        Vec::new()
    }

    /// The configuration a solve folder records for this task, built from `config` (a map
    /// task names the copy of its map the folder keeps).
    fn recorded_config(&self, config: Self::Config) -> Self::Config {
        config
    }

    /// Files a solve folder keeps with the task (a map task's map), by name.
    fn recorded_files(&self) -> Vec<(&'static str, Vec<u8>)> {
        Vec::new()
    }

    /// A configuration recorded in the solve folder `dir`, with its paths made usable from
    /// anywhere (a map task's relative map path taken relative to the folder).
    fn resolved_in(config: Self::Config, _dir: &std::path::Path) -> Self::Config {
        config
    }

    /// Figures a solve writes into its folder `dir` beside its files, from V\* and π\* of every
    /// state (`states`, handed out chunk by chunk): the map task's heat map per heading layer.
    /// Returns the files written.
    fn figures(
        &self,
        _dir: &std::path::Path,
        _states: &dyn StateArrays,
    ) -> Result<Vec<std::path::PathBuf>, ServeError> {
        Ok(Vec::new())
    }
}

/// The world's `[filter]` section completed with the filter crate's defaults.
fn with_filter_defaults(world: &mut rtqmdp_world::WorldConfig) -> Result<(), ServeError> {
    rtqmdp_filter::FilterSettings::of_config(world)
        .map_err(|e| crate::error::bad("world.filter", e.to_string()))?
        .store(world);
    Ok(())
}

impl ServedTask for KeeperTask {
    type Config = KeeperConfig;
    const HAS_BALL: bool = true;
    const ABOUT: &'static str = "The goalkeeper of the paper's Table 1 (2,980,152 states).";
    fn discount_mut(config: &mut KeeperConfig) -> &mut f64 {
        &mut config.discount
    }
    fn completed(mut config: KeeperConfig) -> Result<KeeperConfig, ServeError> {
        with_filter_defaults(&mut config.world)?;
        Ok(config)
    }
    fn state_count(config: &KeeperConfig) -> Result<u64, TaskError> {
        config.state_count()
    }
    fn config_hash_of(config: &KeeperConfig) -> Result<String, TaskError> {
        Ok(KeeperTask::config_hash_for(config))
    }
    fn for_decisions(config: KeeperConfig) -> Result<Self, TaskError> {
        KeeperTask::for_decisions(config)
    }
    fn build(config: KeeperConfig) -> Result<Self, TaskError> {
        KeeperTask::new(config)
    }
    fn with_backup<R>(&self, f: impl FnOnce(&dyn Backup) -> R) -> Result<R, TaskError> {
        // the factorised backup of the task itself
        Ok(f(self))
    }
    fn table_stats(&self) -> serde_json::Value {
        KeeperTask::table_stats(self)
    }
    fn observation(ball: Option<RobotBall>) -> Result<BallEstimate, ServeError> {
        Ok(match ball {
            None => BallEstimate::NotSeen,
            Some(b) => BallEstimate::RobotFrame {
                r: b.r_mm,
                phi: b.phi_rad,
            },
        })
    }
}

impl ServedTask for ReturnTask {
    type Config = ReturnConfig;
    const HAS_BALL: bool = false;
    const ALIASES: &'static [&'static str] = &["return-to-goal"];
    const ABOUT: &'static str = "Return to the goal from anywhere on the field (21,870 states).";
    fn discount_mut(config: &mut ReturnConfig) -> &mut f64 {
        &mut config.discount
    }
    fn completed(mut config: ReturnConfig) -> Result<ReturnConfig, ServeError> {
        with_filter_defaults(&mut config.world)?;
        Ok(config)
    }
    fn state_count(config: &ReturnConfig) -> Result<u64, TaskError> {
        config.state_count()
    }
    fn config_hash_of(config: &ReturnConfig) -> Result<String, TaskError> {
        Ok(ReturnTask::config_hash_for(config))
    }
    fn for_decisions(config: ReturnConfig) -> Result<Self, TaskError> {
        ReturnTask::for_decisions(config)
    }
    fn build(config: ReturnConfig) -> Result<Self, TaskError> {
        ReturnTask::new(config)
    }
    fn with_backup<R>(&self, f: impl FnOnce(&dyn Backup) -> R) -> Result<R, TaskError> {
        // the compiled stencils, bit-identical to the explicit model
        Ok(f(&StencilBackup::new(self.stencil_model()?)?))
    }
    fn observation(_ball: Option<RobotBall>) -> Result<(), ServeError> {
        // (a ball is refused before: `HAS_BALL` is false)
        Ok(())
    }
}

impl ServedTask for NavigateTask {
    type Config = NavigateConfig;
    const HAS_BALL: bool = false;
    const ABOUT: &'static str = "Navigation to a goal pose on an occupancy-grid map (`--map FILE.yaml --goal X,Y,THETA`, metres and radians).";
    fn discount_mut(config: &mut NavigateConfig) -> &mut f64 {
        &mut config.discount
    }
    fn set_map_goal(
        config: &mut NavigateConfig,
        map: Option<&std::path::Path>,
        goal: Option<[f64; 3]>,
    ) -> bool {
        if let Some(m) = map {
            config.map = m.to_path_buf();
        }
        if let Some(g) = goal {
            config.goal = Some(g);
        }
        true
    }
    fn unchecked_note(config: &NavigateConfig) -> Option<&'static str> {
        config.map.as_os_str().is_empty().then_some(
            "navigate: no map set; the configuration is checked by `solve navigate --map FILE --goal X,Y,THETA`",
        )
    }
    /// Jacobi: the vectorised stencil sweep is several times faster than a Gauss–Seidel sweep
    /// and needs about as many sweeps.
    fn default_mode() -> SweepMode {
        SweepMode::Jacobi
    }
    fn state_count(config: &NavigateConfig) -> Result<u64, TaskError> {
        config.state_count()
    }
    fn solve_bytes(config: &NavigateConfig) -> Result<u64, TaskError> {
        config.solve_bytes_estimate()
    }
    fn config_hash_of(config: &NavigateConfig) -> Result<String, TaskError> {
        NavigateTask::config_hash_for(config)
    }
    fn for_decisions(config: NavigateConfig) -> Result<Self, TaskError> {
        // the map task's stencils are small and built with it
        NavigateTask::new(config)
    }
    fn build(config: NavigateConfig) -> Result<Self, TaskError> {
        NavigateTask::new(config)
    }
    fn with_backup<R>(&self, f: impl FnOnce(&dyn Backup) -> R) -> Result<R, TaskError> {
        Ok(f(self.backup()?))
    }
    fn solve_facts(&self, policy: &[u8]) -> (serde_json::Value, Vec<String>) {
        let r = self.checked_policy(policy);
        (serde_json::json!({ "reachability": r }), r.warnings())
    }
    fn facts_warnings(facts: &serde_json::Value) -> Vec<String> {
        serde_json::from_value::<rtqmdp_tasks::navigate::Reachability>(
            facts["reachability"].clone(),
        )
        .map(|r| r.warnings())
        .unwrap_or_default()
    }
    fn figures(
        &self,
        dir: &std::path::Path,
        states: &dyn StateArrays,
    ) -> Result<Vec<std::path::PathBuf>, ServeError> {
        let path = dir.join("value_heatmap.png");
        crate::figures::navigate_heat_map(self, states, &path)?;
        Ok(vec![path])
    }
    fn recorded_config(&self, _config: NavigateConfig) -> NavigateConfig {
        NavigateTask::recorded_config(self)
    }
    fn recorded_files(&self) -> Vec<(&'static str, Vec<u8>)> {
        NavigateTask::recorded_files(self)
    }
    fn resolved_in(config: NavigateConfig, dir: &std::path::Path) -> NavigateConfig {
        config.resolved_in(dir)
    }
    fn observation(_ball: Option<RobotBall>) -> Result<(), ServeError> {
        Ok(())
    }
}

/// Builds a task's decision maker on a policy file from its configuration TOML (or the
/// defaults); the third argument names the configuration's source for messages, the last
/// is the solve folder when the configuration is the one it records (its paths are
/// resolved there).
pub(crate) type OpenFn = fn(
    PolicyFile,
    Option<&str>,
    &str,
    Option<&std::path::Path>,
) -> Result<Box<dyn Decider>, ServeError>;

/// One task of the catalog: its names, what it is, and the task's functions behind its name
/// (built by [`entry`] from its [`ServedTask`] implementation).
#[derive(Clone, Copy)]
pub struct TaskEntry {
    /// The task's name in policy files, manifests and on the command line.
    pub name: &'static str,
    /// Other names the command line accepts.
    pub aliases: &'static [&'static str],
    /// One line saying what the task is.
    pub about: &'static str,
    /// Whether its requests may carry a ball.
    pub has_ball: bool,
    pub(crate) open: OpenFn,
    pub(crate) solve: SolveFn,
    pub(crate) show: ShowFn,
    pub(crate) build: BuildFn,
    pub(crate) facts_warnings: fn(&serde_json::Value) -> Vec<String>,
}

/// Solves a task by name ([`crate::solve::solve_named`]).
pub(crate) type SolveFn = fn(
    &crate::solve::NamedSolve<'_>,
    &mut dyn crate::solve::SolveSink,
) -> Result<rtqmdp_mdp::Solution, ServeError>;

/// Shows a task's configuration ([`crate::solve::show_config`]) from its TOML and source file.
pub(crate) type ShowFn =
    fn(Option<&str>, Option<&std::path::Path>) -> Result<crate::solve::ShownConfig, ServeError>;

/// Builds a task from its TOML, source file and discount override
/// ([`crate::solve::build_named`]).
pub(crate) type BuildFn = fn(
    Option<&str>,
    Option<&std::path::Path>,
    Option<f64>,
) -> Result<Box<dyn crate::solve::BuiltTask>, ServeError>;

impl TaskEntry {
    /// Whether `name` names this task (its name or an alias).
    pub fn is_named(&self, name: &str) -> bool {
        self.name == name || self.aliases.contains(&name)
    }
}

impl std::fmt::Debug for TaskEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TaskEntry")
            .field("name", &self.name)
            .finish()
    }
}

/// The entry of a [`ServedTask`].
pub const fn entry<T: ServedTask>() -> TaskEntry {
    TaskEntry {
        name: T::NAME,
        aliases: T::ALIASES,
        about: T::ABOUT,
        has_ball: T::HAS_BALL,
        open: Served::<T>::open_boxed,
        solve: crate::solve::solve_named_task::<T>,
        show: crate::solve::show_task::<T>,
        build: crate::solve::build_task::<T>,
        facts_warnings: T::facts_warnings,
    }
}

/// The built-in tasks: **the one registration point of a task** (after implementing
/// [`ServedTask`]). The command line, the server, the Python package and `reproduce` know a
/// task from here.
pub const TASKS: &[TaskEntry] = &[
    entry::<KeeperTask>(),
    entry::<ReturnTask>(),
    entry::<NavigateTask>(),
];

/// A catalog of tasks: the built-in [`TASKS`], and more registered at run time (a task of
/// your own, with one line: `Catalog::builtin().register::<MyTask>()`).
#[derive(Debug, Clone)]
pub struct Catalog {
    entries: Vec<TaskEntry>,
}

impl Catalog {
    /// The built-in tasks.
    pub fn builtin() -> Self {
        Self {
            entries: TASKS.to_vec(),
        }
    }

    /// Adds task `T` (replacing a task of the same name).
    pub fn register<T: ServedTask>(mut self) -> Self {
        self.entries.retain(|e| e.name != T::NAME);
        self.entries.push(entry::<T>());
        self
    }

    /// The tasks, in registration order.
    pub fn entries(&self) -> &[TaskEntry] {
        &self.entries
    }

    /// The task named `name` (or an alias).
    pub fn find(&self, name: &str) -> Option<&TaskEntry> {
        self.entries.iter().find(|t| t.is_named(name))
    }

    /// The task named `name`, or an error listing the tasks.
    pub fn require(&self, name: &str) -> Result<&TaskEntry, ServeError> {
        self.find(name).ok_or_else(|| {
            crate::error::bad(
                "task",
                format!(
                    "{name:?} is not a task of the catalog (tasks: {})",
                    self.names()
                ),
            )
        })
    }

    /// The tasks' names, comma separated (for messages).
    pub fn names(&self) -> String {
        self.entries
            .iter()
            .map(|t| t.name)
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The built-in task named `name` (or an alias).
pub fn find(name: &str) -> Option<&'static TaskEntry> {
    TASKS.iter().find(|t| t.is_named(name))
}

/// The built-in task named `name`, or an error listing the tasks.
pub fn require(name: &str) -> Result<&'static TaskEntry, ServeError> {
    find(name).ok_or_else(|| {
        crate::error::bad(
            "task",
            format!("{name:?} is not a task of the catalog (tasks: {})", names()),
        )
    })
}

/// The built-in tasks' names, comma separated (for messages).
pub fn names() -> String {
    TASKS.iter().map(|t| t.name).collect::<Vec<_>>().join(", ")
}
