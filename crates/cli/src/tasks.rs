//! The tasks the tools know, and everything the CLI does that depends on which task it is:
//! names, loading from defaults or TOML, checking and building, the discount override, the
//! model and backup the solver and the exporter use. **The one registration point of a task in
//! the CLI**: a new task is a variant of each enum here and an arm in each `match`.

use anyhow::{Context, Result};
use rtqmdp_mdp::{Backup, Model, StencilBackup};
use rtqmdp_tasks::{
    KeeperConfig, KeeperTask, NavigateConfig, NavigateTask, ReturnConfig, ReturnTask, parse_toml,
};
use std::path::Path;
use std::process::ExitCode;

/// The built-in tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TaskName {
    /// The goalkeeper of the paper's Table 1 (2,980,152 states).
    Keeper,
    /// Return to the goal from anywhere on the field (21,870 states).
    #[value(alias = "return-to-goal")]
    Return,
    /// Navigation to a goal pose on an occupancy-grid map (`--map FILE.yaml --goal X,Y,THETA`,
    /// metres and radians).
    Navigate,
}

impl TaskName {
    /// The name written into files.
    pub fn as_str(self) -> &'static str {
        match self {
            TaskName::Keeper => "keeper",
            TaskName::Return => "return",
            TaskName::Navigate => "navigate",
        }
    }
}

/// A task's configuration before checking.
pub enum TaskConfig {
    /// The keeper.
    Keeper(Box<KeeperConfig>),
    /// Return to the goal.
    Return(Box<ReturnConfig>),
    /// Map navigation.
    Navigate(Box<NavigateConfig>),
}

/// A checked task.
pub enum Task {
    /// The keeper.
    Keeper(Box<KeeperTask>),
    /// Return to the goal.
    Return(Box<ReturnTask>),
    /// Map navigation.
    Navigate(Box<NavigateTask>),
}

impl Task {
    /// Runs `f` on the task as an MDP.
    pub fn with_model<R>(&self, f: impl FnOnce(&dyn Model) -> R) -> R {
        match self {
            Task::Keeper(t) => f(t.as_ref()),
            Task::Return(t) => f(t.as_ref()),
            Task::Navigate(t) => f(t.as_ref()),
        }
    }

    /// Runs `f` on the Bellman operator the solver sweeps (the keeper's factorised backup; the
    /// compiled stencil backup of the return and navigation tasks, bit-identical to their
    /// explicit models) and the task as an MDP.
    pub fn with_backup<R>(
        &self,
        f: impl FnOnce(&dyn Backup, &dyn Model) -> Result<R>,
    ) -> Result<R> {
        match self {
            Task::Keeper(t) => f(t.as_ref(), t.as_ref()),
            Task::Return(t) => f(&StencilBackup::new(t.stencil_model()?)?, t.as_ref()),
            Task::Navigate(t) => f(t.backup(), t.as_ref()),
        }
    }

    /// Statistics of the task's transition tables for `solve.json` (null when it has none).
    pub fn table_stats(&self) -> serde_json::Value {
        match self {
            Task::Keeper(t) => t.table_stats(),
            Task::Return(_) | Task::Navigate(_) => serde_json::Value::Null,
        }
    }

    /// The configuration as TOML, recorded in the policy header (under
    /// `rtqmdp_serve::CONFIG_KEY`) so that `rtqmdp decide` and the Python binding open the
    /// folder with the configuration it was solved for (the navigation task's map named as
    /// the copy the folder keeps).
    pub fn config_toml(&self) -> Result<String> {
        Ok(match self {
            Task::Keeper(t) => toml::to_string(t.config())?,
            Task::Return(t) => toml::to_string(t.config())?,
            Task::Navigate(t) => toml::to_string(&t.recorded_config())?,
        })
    }

    /// Facts about the task recorded in `solve.json` under `task_facts` (the navigation task's
    /// reachability of the goal), with a warning for the user when there is one.
    pub fn solve_facts(&self) -> (serde_json::Value, Option<String>) {
        match self {
            Task::Navigate(t) => {
                let r = t.reachability();
                (serde_json::json!({ "reachability": r }), r.warning())
            }
            Task::Keeper(_) | Task::Return(_) => (serde_json::Value::Null, None),
        }
    }

    /// Files the solve folder keeps with the task (the navigation task's map, so that the
    /// folder opens from anywhere).
    pub fn recorded_files(&self) -> Vec<(&'static str, Vec<u8>)> {
        match self {
            Task::Navigate(t) => t.recorded_files(),
            Task::Keeper(_) | Task::Return(_) => Vec::new(),
        }
    }

    /// Hash of the MDP-relevant configuration.
    pub fn config_hash(&self) -> &str {
        match self {
            Task::Keeper(t) => t.config_hash(),
            Task::Return(t) => t.config_hash(),
            Task::Navigate(t) => t.config_hash(),
        }
    }

    /// Figures a solve writes beside its files: for the navigation task, V\* as a heat map
    /// per heading layer (`value_heatmap.png`). Returns the files written.
    pub fn figures(&self, dir: &Path, values: &[f32]) -> Result<Vec<std::path::PathBuf>> {
        match self {
            Task::Keeper(_) | Task::Return(_) => Ok(Vec::new()),
            Task::Navigate(t) => {
                let path = dir.join("value_heatmap.png");
                navigate_heat_map(t, values, &path)?;
                Ok(vec![path])
            }
        }
    }
}

/// V\* of the navigation task per heading layer; out-of-domain cells dark.
fn navigate_heat_map(t: &NavigateTask, values: &[f32], path: &Path) -> Result<()> {
    let [nx, ny, nt] = t.backup().model().dims();
    let theta = &t.grid().axes()[2];
    let g = t.config().goal.unwrap_or_default();
    let mut h = rtqmdp_plot::HeatMapGrid::new(
        &format!(
            "V* of navigate on {}, goal ({:.2} m, {:.2} m, {:.2} rad), per heading",
            t.config().map.display(),
            g[0],
            g[1],
            g[2]
        ),
        nx,
        ny,
    );
    for it in 0..nt {
        let layer = (0..nx * ny)
            .map(|xy| {
                let s = xy * nt + it;
                (t.cell_kind(s) != rtqmdp_mdp::CellKind::OutOfDomain).then_some(values[s])
            })
            .collect();
        h.panel(
            &format!("θ = {:.2} rad", theta.centre(it).to_radians()),
            layer,
        );
    }
    h.save_png(path)?;
    Ok(())
}

/// Reads the configuration of `task` from `file` (missing fields take the defaults), or the
/// defaults.
pub fn load_config(task: TaskName, file: Option<&Path>) -> Result<TaskConfig> {
    let text = match file {
        Some(f) => Some(crate::limits::read_input_file("config file", f)?),
        None => None,
    };
    let name = file.map(|f| f.display().to_string()).unwrap_or_default();
    Ok(match (task, text) {
        (TaskName::Keeper, None) => TaskConfig::Keeper(Box::default()),
        (TaskName::Return, None) => TaskConfig::Return(Box::default()),
        (TaskName::Navigate, None) => TaskConfig::Navigate(Box::default()),
        (TaskName::Keeper, Some(t)) => TaskConfig::Keeper(Box::new(parse_toml(&t, &name)?)),
        (TaskName::Return, Some(t)) => TaskConfig::Return(Box::new(parse_toml(&t, &name)?)),
        (TaskName::Navigate, Some(t)) => TaskConfig::Navigate(Box::new(parse_toml(&t, &name)?)),
    })
}

impl TaskConfig {
    /// Overrides the discount γ (`--discount`).
    pub fn set_discount(&mut self, discount: f64) {
        match self {
            TaskConfig::Keeper(c) => c.discount = discount,
            TaskConfig::Return(c) => c.discount = discount,
            TaskConfig::Navigate(c) => c.discount = discount,
        }
    }

    /// Sets the map file and the goal of the navigation task (`--map`, `--goal`); refused for
    /// the other tasks.
    pub fn set_map_goal(&mut self, map: Option<&Path>, goal: Option<&str>) -> Result<()> {
        if map.is_none() && goal.is_none() {
            return Ok(());
        }
        match self {
            TaskConfig::Navigate(c) => {
                if let Some(m) = map {
                    c.map = m.to_path_buf();
                }
                if let Some(g) = goal {
                    c.goal = Some(rtqmdp_tasks::navigate::parse_goal(g).context("--goal")?);
                }
                Ok(())
            }
            _ => anyhow::bail!("--map and --goal are options of the navigate task only"),
        }
    }

    /// The number of states of the configured grid (its axes checked).
    pub fn state_count(&self) -> Result<u64, rtqmdp_tasks::TaskError> {
        match self {
            TaskConfig::Keeper(c) => c.state_count(),
            TaskConfig::Return(c) => c.state_count(),
            TaskConfig::Navigate(c) => c.state_count(),
        }
    }
}

/// Checks a configuration and builds the task (samples its transition tables), after checking
/// that a solve of its grid fits in the available memory.
pub fn build(config: TaskConfig, source: Option<&Path>) -> Result<Task> {
    let place = || {
        source
            .map(|f| format!("config file {}", f.display()))
            .unwrap_or_else(|| "built-in configuration".into())
    };
    let states = config.state_count().with_context(place)?;
    crate::limits::check_memory(
        &format!(
            "a grid of {states} states ({} bytes per state)",
            rtqmdp_tasks::config::BYTES_PER_STATE
        ),
        states.saturating_mul(rtqmdp_tasks::config::BYTES_PER_STATE),
    )
    .with_context(place)?;
    Ok(match config {
        TaskConfig::Keeper(c) => Task::Keeper(Box::new(KeeperTask::new(*c).with_context(place)?)),
        TaskConfig::Return(c) => Task::Return(Box::new(ReturnTask::new(*c).with_context(place)?)),
        TaskConfig::Navigate(c) => {
            Task::Navigate(Box::new(NavigateTask::new(*c).with_context(place)?))
        }
    })
}

/// `rtqmdp config show`: the configuration, checked exactly as `solve` checks it (the task is
/// built, transition tables included, but not solved), printed as TOML.
pub fn show_config(task: TaskName, file: Option<&Path>) -> Result<ExitCode> {
    let config = load_config(task, file)?;
    let text = match &config {
        TaskConfig::Keeper(c) => toml::to_string_pretty(c.as_ref())?,
        TaskConfig::Return(c) => toml::to_string_pretty(c.as_ref())?,
        TaskConfig::Navigate(c) => toml::to_string_pretty(c.as_ref())?,
    };
    // The same checks as `solve`, so that what is printed is a configuration the tools accept;
    // a navigation configuration without its map is checked when it is solved.
    if matches!(&config, TaskConfig::Navigate(c) if c.map.as_os_str().is_empty()) {
        eprintln!(
            "navigate: no map set; the configuration is checked by `solve navigate --map FILE --goal X,Y,THETA`"
        );
    } else {
        build(config, file)?;
    }
    print!("{text}");
    Ok(ExitCode::SUCCESS)
}
