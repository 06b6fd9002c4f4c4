//! **The one registration point of a task for decisions**: a task is served (by `rtqmdp
//! decide`, the Python binding, [`DecisionPolicy::open`](crate::DecisionPolicy::open)) once it
//! implements [`ServedTask`] and has one entry in [`TASKS`].

use crate::error::ServeError;
use crate::policy::{Decider, Served};
use crate::request::RobotBall;
use rtqmdp_decide::ParticleTask;
use rtqmdp_mdp::{ExplicitBackup, MdpError, Solution, ValueIteration};
use rtqmdp_policy::{Manifest, PolicyFile};
use rtqmdp_tasks::{
    BallEstimate, KeeperConfig, KeeperTask, NavigateConfig, NavigateTask, ReturnConfig, ReturnTask,
    TaskError,
};

/// A particle task that can be opened for decisions from a solve folder.
pub trait ServedTask: ParticleTask + Send + Sync + Sized + 'static {
    /// Its configuration (TOML; missing fields take the defaults).
    type Config: serde::de::DeserializeOwned + serde::Serialize + Default + Clone;

    /// Whether a request may carry a ball estimate.
    const HAS_BALL: bool;

    /// The configuration hash of the task `config` gives, computed without building it (a
    /// map task reads its map): compared with a policy's before anything large is built.
    fn config_hash_of(config: &Self::Config) -> Result<String, TaskError>;

    /// The number of states a solve of `config` has, computed from its axes (a map task
    /// reads its map) without building anything.
    fn state_count(config: &Self::Config) -> Result<u64, TaskError>;

    /// The task for decisions: the grid, the cell kinds and the rewards, never the sampled
    /// transition tables (they are sampled on first use only, which decisions never make).
    fn for_decisions(config: Self::Config) -> Result<Self, TaskError>;

    /// The task's observation for a request's ball (`None`: not seen).
    fn observation(ball: Option<RobotBall>) -> Result<Self::Observation, ServeError>;

    /// The complete task for solving (transition tables sampled).
    fn build(config: Self::Config) -> Result<Self, TaskError>;

    /// Value iteration on the task with `vi` (the keeper's factorised backup, the return
    /// task's explicit successor lists), no observers.
    fn run_value_iteration(&self, vi: &ValueIteration) -> Result<Solution, MdpError>;

    /// Statistics of the task's transition tables for `solve.json` (null when it has none).
    fn table_stats(&self) -> serde_json::Value {
        serde_json::Value::Null
    }

    /// Facts about the task a solve records in `solve.json` under `task_facts` (null: none): the
    /// map task's reachability of the goal.
    fn solve_facts(&self) -> serde_json::Value {
        serde_json::Value::Null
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
}

impl ServedTask for KeeperTask {
    type Config = KeeperConfig;
    const HAS_BALL: bool = true;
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
    fn run_value_iteration(&self, vi: &ValueIteration) -> Result<Solution, MdpError> {
        vi.run(self, None, &mut [])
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
    fn run_value_iteration(&self, vi: &ValueIteration) -> Result<Solution, MdpError> {
        vi.run(&ExplicitBackup::new(self)?, None, &mut [])
    }
    fn observation(_ball: Option<RobotBall>) -> Result<(), ServeError> {
        // (a ball is refused before: `HAS_BALL` is false)
        Ok(())
    }
}

impl ServedTask for NavigateTask {
    type Config = NavigateConfig;
    const HAS_BALL: bool = false;
    fn state_count(config: &NavigateConfig) -> Result<u64, TaskError> {
        config.state_count()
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
    fn run_value_iteration(&self, vi: &ValueIteration) -> Result<Solution, MdpError> {
        vi.run(self.backup(), None, &mut [])
    }
    fn solve_facts(&self) -> serde_json::Value {
        serde_json::json!({ "reachability": self.reachability() })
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

/// How to open one task's policy: its name in policy files and a constructor.
#[derive(Clone, Copy)]
pub struct TaskEntry {
    /// The task's name in policy files and manifests.
    pub name: &'static str,
    /// Whether its requests may carry a ball.
    pub has_ball: bool,
    pub(crate) open: OpenFn,
    pub(crate) solve: fn(&crate::solve::SolveRequest<'_>) -> Result<Manifest, ServeError>,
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
        has_ball: T::HAS_BALL,
        open: Served::<T>::open_boxed,
        solve: crate::solve::solve_task::<T>,
    }
}

/// Every task that can be served. **Add a task here** (after implementing [`ServedTask`]).
pub const TASKS: &[TaskEntry] = &[
    entry::<KeeperTask>(),
    entry::<ReturnTask>(),
    entry::<NavigateTask>(),
];

/// The entry of the task named `name`.
pub fn find(name: &str) -> Option<&'static TaskEntry> {
    TASKS.iter().find(|t| t.name == name)
}

/// The served tasks' names, comma separated (for messages).
pub fn names() -> String {
    TASKS.iter().map(|t| t.name).collect::<Vec<_>>().join(", ")
}
