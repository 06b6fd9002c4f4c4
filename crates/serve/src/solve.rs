//! Solving a served task into a solve folder from a library call (the Python binding's
//! `rtqmdp.solve`; the CLI's `rtqmdp solve` adds progress, checkpoints and resuming), and the
//! policy header both write.

use crate::error::ServeError;
use crate::policy::CONFIG_KEY;
use crate::registry::{self, ServedTask};
use rtqmdp_mdp::{Model, Solution};
use rtqmdp_policy::{Manifest, PolicyHeader, Request, SolveFolder, SolveRecord};
use std::path::Path;

/// What to solve ([`solve`]).
#[derive(Debug, Clone, Copy)]
pub struct SolveRequest<'a> {
    /// The task's name (`keeper`, `return`).
    pub task: &'a str,
    /// Its configuration as TOML (missing fields take the defaults); `None`: the defaults.
    pub config_toml: Option<&'a str>,
    /// The output folder (created; refused when it holds another task's or configuration's
    /// solve, unless `force`).
    pub out: &'a Path,
    /// Stop when no value changes by more than this between sweeps (the CLI's default 0.01).
    pub tolerance: f32,
    /// Worker threads (0: one per core; results do not depend on it).
    pub threads: usize,
    /// Write over whatever the folder holds.
    pub force: bool,
    /// The command recorded in the manifest.
    pub written_by: &'a str,
}

/// Solves `req.task` by value iteration and writes a complete, verified solve folder
/// (`policy.rtqp`, the NumPy export, `grid.json`, `solve.json`, `manifest.json`), recording the
/// configuration so that [`DecisionPolicy::open`](crate::DecisionPolicy::open) opens it with
/// the configuration it was solved for.
pub fn solve(req: &SolveRequest<'_>) -> Result<Manifest, ServeError> {
    let entry = registry::find(req.task).ok_or_else(|| {
        crate::error::bad(
            "task",
            format!(
                "{:?} is not a served task (served: {})",
                req.task,
                registry::names()
            ),
        )
    })?;
    (entry.solve)(req)
}

/// [`solve`] for task type `T`.
pub(crate) fn solve_task<T: ServedTask>(req: &SolveRequest<'_>) -> Result<Manifest, ServeError> {
    let config = match req.config_toml {
        Some(t) => rtqmdp_tasks::parse_toml::<T::Config>(t, "config_toml")?,
        None => T::Config::default(),
    };

    // the limits every entry point applies, before anything is allocated or spawned
    let limit = |e: rtqmdp_mdp::MdpError| crate::error::bad_limit(e);
    rtqmdp_mdp::limits::check_threads("threads", req.threads).map_err(limit)?;
    let states = T::state_count(&config)?;
    rtqmdp_mdp::limits::check_solve_memory(
        "config_toml",
        states,
        rtqmdp_tasks::config::BYTES_PER_STATE,
    )
    .map_err(limit)?;
    let task = T::build(config.clone())?;
    let toml = toml::to_string(&task.recorded_config(config))
        .map_err(|e| crate::error::bad("config_toml", e.to_string()))?;
    let files = task.recorded_files();
    let folder = SolveFolder::new(req.out);
    folder.check_writable(&Request {
        task: T::NAME,
        config_hash: task.config_hash(),
        command: req.written_by,
        explicit: true,
        force: req.force,
        allow_unconverged: false,
    })?;
    let vi = rtqmdp_mdp::ValueIteration::default()
        .tolerance(req.tolerance)
        .threads(req.threads);
    let solution = task
        .run_value_iteration(&vi)
        .map_err(rtqmdp_tasks::TaskError::from)?;
    let mut extra = serde_json::json!({
        "transition_tables": task.table_stats(),
        CONFIG_KEY: toml,
    });
    let facts = task.solve_facts();
    if !facts.is_null() {
        extra["task_facts"] = facts;
    }
    let header = policy_header(
        T::NAME,
        &task,
        task.config_hash(),
        &solution,
        req.tolerance,
        extra,
    );
    Ok(folder.write(&SolveRecord {
        header: &header,
        values: &solution.values,
        policy: &solution.policy,
        stop_reason: &solution.stop_reason.to_string(),
        sweeps: solution.sweeps as u64,
        written_by: req.written_by,
        task_files: &files
            .iter()
            .map(|(n, b)| (*n, b.as_slice()))
            .collect::<Vec<_>>(),
    })?)
}

/// The policy header of a solve: the task, the state space, the actions, the configuration
/// hash, and the solve's facts (`solve.json`: states, actions, sweeps, max change, tolerance,
/// stop reason, seconds, threads, mode, discount) with the entries of `extra` (an object)
/// added.
pub fn policy_header<M: Model + ?Sized>(
    task: &str,
    model: &M,
    config_hash: &str,
    s: &Solution,
    tolerance: f32,
    extra: serde_json::Value,
) -> PolicyHeader {
    let mut info = serde_json::json!({
        "task": task,
        "config_hash": config_hash,
        "states": s.values.len(),
        "actions": model.n_actions(),
        "sweeps": s.sweeps,
        "max_change": s.max_change,
        "tolerance": tolerance,
        "stop_reason": s.stop_reason.to_string(),
        "seconds": s.seconds,
        "threads": s.threads,
        "mode": s.mode,
        "discount": model.discount(),
    });
    if let (Some(o), serde_json::Value::Object(e)) = (info.as_object_mut(), extra) {
        o.extend(e);
    }
    PolicyHeader {
        task: task.to_string(),
        space: model.space().clone(),
        actions: (0..model.n_actions())
            .map(|a| model.action_info(a))
            .collect(),
        config_hash: config_hash.to_string(),
        solve: info,
    }
}

/// Solves `task` with its defaults into `out` (one thread, tolerance 0.01): for doc tests and
/// examples.
#[doc(hidden)]
pub fn solve_for_test(task: &str, out: &Path) -> Result<Manifest, ServeError> {
    solve(&SolveRequest {
        task,
        config_toml: None,
        out,
        tolerance: 0.01,
        threads: 1,
        force: false,
        written_by: "test",
    })
}
