//! `rtqmdp solve TASK --out DIR`.

use crate::progress::SolveProgress;
use crate::tasks::{Task, TaskName, build, load_config};
use anyhow::{Result, bail};
use rtqmdp_mdp::{
    Backup, Checkpoint, Checkpointer, LogObserver, Model, Observer, Solution, StopReason,
    SweepMode, ValueIteration,
};
use rtqmdp_policy::{Request, Reused, SolveFolder, SolveRecord};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Flags of the commands that reuse a solve folder.
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct ReuseFlags {
    /// Solve again over a folder that holds something else (another task's or
    /// configuration's solve, a damaged, interrupted or unconverged one, files without a
    /// manifest) instead of refusing.
    #[arg(long)]
    pub force: bool,
    /// Use a solve that stopped before converging; reported on standard error and in the
    /// outputs.
    #[arg(long)]
    pub allow_unconverged: bool,
}

/// Who asks for a policy folder: the command (recorded in the manifest of what it solves)
/// and whether the user named the folder.
#[derive(Debug, Clone, Copy)]
pub struct Reuse {
    /// The command, as recorded in manifests (`reproduce`, `bench decide`, …).
    pub command: &'static str,
    /// The folder was given explicitly (`--policy DIR`): never solved over without --force.
    pub explicit: bool,
    /// The user's flags.
    pub flags: ReuseFlags,
}

impl Reuse {
    /// A folder the command chose itself (its default or its own subfolder).
    pub fn own(command: &'static str, flags: ReuseFlags) -> Self {
        Self {
            command,
            explicit: false,
            flags,
        }
    }
}

/// Default states per in-place block: large enough for Gauss–Seidel to help, small enough to
/// keep two cores busy.
pub const DEFAULT_BLOCK: usize = 1 << 18;

/// How each sweep updates the values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModeArg {
    /// Double-buffered.
    Jacobi,
    /// In place within fixed blocks (deterministic for any thread count).
    GaussSeidel,
}

impl ModeArg {
    /// The mode a task is solved in unless `--mode` says otherwise: Jacobi for the navigation
    /// task (its vectorised stencil sweep is several times faster than a Gauss–Seidel sweep
    /// and needs about as many sweeps), Gauss–Seidel for the keeper and return tasks (their
    /// published results).
    pub fn default_for(task: TaskName) -> Self {
        match task {
            TaskName::Navigate => ModeArg::Jacobi,
            _ => ModeArg::GaussSeidel,
        }
    }
}

/// Arguments of `rtqmdp solve`.
#[derive(Debug, clap::Args)]
pub struct SolveArgs {
    /// The task to solve.
    pub task: TaskName,
    /// Output folder (created if needed).
    #[arg(long)]
    pub out: PathBuf,
    /// A TOML configuration (missing fields take the defaults; see `rtqmdp config show`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The map of the navigate task: a ROS map_server YAML file (its image beside it).
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// The goal pose of the navigate task: `X,Y,THETA` in metres, metres, radians.
    #[arg(long, allow_hyphen_values = true)]
    pub goal: Option<String>,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Stop when no value changes by this much in a sweep (reward units).
    #[arg(long, default_value_t = 0.01)]
    pub tolerance: f32,
    /// Discount γ in (0, 1], overriding the configuration's.
    #[arg(long)]
    pub discount: Option<f64>,
    /// Stop after this many sweeps.
    #[arg(long, default_value_t = 100_000)]
    pub max_sweeps: usize,
    /// Stop after this many seconds of value iteration.
    #[arg(long)]
    pub time_limit: Option<f64>,
    /// Sweep mode (default: the task's, [`ModeArg::default_for`]: jacobi for navigate,
    /// gauss-seidel for the others).
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// States per in-place block (Gauss–Seidel mode).
    #[arg(long, default_value_t = DEFAULT_BLOCK)]
    pub block: usize,
    /// Sweep the task through the generic `ExplicitBackup` (the reference path, for
    /// comparisons) instead of its compiled backup; the solution is the same.
    #[arg(long)]
    pub explicit: bool,
    /// Save a checkpoint every this many sweeps.
    #[arg(long, default_value_t = 10)]
    pub checkpoint_every: usize,
    /// Continue from the checkpoint in the output folder, if there is one for this configuration.
    #[arg(long)]
    pub resume: bool,
    /// Write into the output folder even when it holds another task's or configuration's
    /// solve (refused otherwise).
    #[arg(long)]
    pub force: bool,
}

/// What `solve` produced.
pub struct SolveOutcome {
    /// The solution.
    pub solution: Solution,
}

/// `rtqmdp solve`.
pub fn run(args: SolveArgs) -> Result<ExitCode> {
    let outcome = solve_to_dir(&args, "solve")?;
    Ok(if outcome.solution.stop_reason == StopReason::Cancelled {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

/// Checks the flags of `args` that do not need the task: tolerance, threads, time limit.
fn check_flags(args: &SolveArgs) -> Result<()> {
    if !(args.tolerance.is_finite() && args.tolerance > 0.0) {
        bail!(
            "--tolerance: expected a finite positive number, got {}",
            args.tolerance
        );
    }
    crate::limits::check_threads("--threads", args.threads)?;
    if let Some(t) = args.time_limit {
        crate::limits::check_seconds("--time-limit", t)?;
    }
    Ok(())
}

/// Solves as `args` say and writes the output folder (refusing one that holds another task's
/// or configuration's solve unless `--force`); `written_by` is recorded in its manifest.
pub fn solve_to_dir(args: &SolveArgs, written_by: &str) -> Result<SolveOutcome> {
    check_flags(args)?;
    let mut config = load_config(args.task, args.config.as_deref())?;
    if let Some(g) = args.discount {
        config.set_discount(g);
    }
    config.set_map_goal(args.map.as_deref(), args.goal.as_deref())?;
    let setup = Instant::now();
    eprintln!(
        "building the {} task (sampling transition tables) ...",
        args.task.as_str()
    );
    let task = build(config, args.config.as_deref())?;
    eprintln!(
        "built in {:.1} s; configuration hash {}",
        setup.elapsed().as_secs_f64(),
        task.config_hash()
    );
    solve_task(args, &task, written_by)
}

/// Solves the built `task` into `args.out` (see [`solve_to_dir`]).
pub(crate) fn solve_task(args: &SolveArgs, task: &Task, written_by: &str) -> Result<SolveOutcome> {
    check_flags(args)?;
    let folder = SolveFolder::new(&args.out);
    folder.check_writable(&Request {
        task: args.task.as_str(),
        config_hash: task.config_hash(),
        command: written_by,
        explicit: true,
        force: args.force,
        allow_unconverged: false,
    })?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| anyhow::anyhow!("creating output folder {}: {e}", args.out.display()))?;

    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        // A second handler cannot be installed when solve runs twice in one process; that is fine.
        let _ = ctrlc::set_handler(move || {
            eprintln!("\ninterrupted: finishing the current sweep and saving a checkpoint ...");
            c.store(true, Ordering::Relaxed);
        });
    }
    let mode = match args.mode.unwrap_or(ModeArg::default_for(args.task)) {
        ModeArg::Jacobi => SweepMode::Jacobi,
        ModeArg::GaussSeidel => SweepMode::BlockGaussSeidel {
            block: args.block.max(1),
        },
    };
    let mut vi = ValueIteration::default()
        .tolerance(args.tolerance)
        .max_sweeps(args.max_sweeps)
        .threads(args.threads)
        .mode(mode)
        .cancel(cancel);
    if let Some(t) = args.time_limit {
        vi = vi.time_limit(crate::limits::check_seconds("--time-limit", t)?);
    }
    let solution = if args.explicit {
        task.with_model(|model| {
            let backup = rtqmdp_mdp::ExplicitBackup::new(model)?;
            solve_with(&backup, model, task, &folder, args, &vi, written_by)
        })?
    } else {
        task.with_backup(|backup, model| {
            solve_with(backup, model, task, &folder, args, &vi, written_by)
        })?
    };
    Ok(SolveOutcome { solution })
}

fn solve_with<B: Backup + ?Sized, M: Model + ?Sized>(
    backup: &B,
    model: &M,
    task: &Task,
    folder: &SolveFolder,
    args: &SolveArgs,
    vi: &ValueIteration,
    written_by: &str,
) -> Result<Solution> {
    let hash = u64::from_str_radix(task.config_hash(), 16).expect("hash is hex");
    for p in folder.remove_stale_temporaries() {
        eprintln!(
            "removed {}, left by a run that was killed while writing it",
            p.display()
        );
    }
    let ckpt = folder.checkpoint_path();
    let resume = if args.resume && ckpt.exists() {
        let c = Checkpoint::load(&ckpt, hash, backup.n_states())?;
        eprintln!("resuming from {} (sweep {})", ckpt.display(), c.sweeps);
        Some(c)
    } else {
        if args.resume {
            eprintln!(
                "no checkpoint in {}: starting from scratch",
                args.out.display()
            );
        }
        None
    };
    let mut progress = SolveProgress::new(args.task.as_str());
    let mut checkpointer = Checkpointer::new(&ckpt, args.checkpoint_every, hash);
    let mut log = LogObserver::new(std::io::stderr(), 10);
    let mut observers: Vec<&mut dyn Observer> = vec![&mut progress, &mut checkpointer];
    if !std::io::stderr().is_terminal() {
        observers.push(&mut log);
    }
    let solution = vi.run(backup, resume, &mut observers)?;
    if solution.stop_reason == StopReason::Cancelled {
        Checkpoint {
            model_hash: hash,
            sweeps: solution.sweeps,
            values: solution.values.clone(),
        }
        .save(&ckpt)?;
        eprintln!(
            "checkpoint saved at sweep {}; run again with --resume to continue",
            solution.sweeps
        );
        return Ok(solution);
    }
    let tables = task.table_stats();
    let (facts, warning) = task.solve_facts();
    write_outputs(
        folder,
        args.task,
        model,
        task.config_hash(),
        &solution,
        vi,
        (tables, facts, task.config_toml()?),
        &task.recorded_files(),
        written_by,
    )?;
    for f in task.figures(folder.dir(), &solution.values)? {
        eprintln!("wrote {}", f.display());
    }
    if let Some(w) = warning {
        eprintln!("warning: {w}");
    }
    if solution.stop_reason == StopReason::Converged {
        let _ = std::fs::remove_file(&ckpt);
    } else {
        Checkpoint {
            model_hash: hash,
            sweeps: solution.sweeps,
            values: solution.values.clone(),
        }
        .save(&ckpt)?;
    }
    Ok(solution)
}

#[allow(clippy::too_many_arguments)]
fn write_outputs<M: Model + ?Sized>(
    folder: &SolveFolder,
    task: TaskName,
    model: &M,
    hash: &str,
    s: &Solution,
    vi: &ValueIteration,
    (tables, facts, config_toml): (serde_json::Value, serde_json::Value, String),
    task_files: &[(&'static str, Vec<u8>)],
    written_by: &str,
) -> Result<()> {
    let mut extra = serde_json::json!({
        "peak_rss_mib": rtqmdp_experiments::soak::proc_status_mib("VmHWM"),
        "transition_tables": tables,
        (rtqmdp_serve::CONFIG_KEY): config_toml,
    });
    if !facts.is_null() {
        extra["task_facts"] = facts;
    }
    let header =
        rtqmdp_serve::solve::policy_header(task.as_str(), model, hash, s, vi.tolerance, extra);

    folder.write(&SolveRecord {
        header: &header,
        values: &s.values,
        policy: &s.policy,
        stop_reason: &s.stop_reason.to_string(),
        sweeps: s.sweeps as u64,
        written_by,
        task_files: &task_files
            .iter()
            .map(|(n, b)| (*n, b.as_slice()))
            .collect::<Vec<_>>(),
    })?;
    eprintln!(
        "{}: {} after {} sweeps (max change {:.4}) in {:.1} s; wrote {}",
        task.as_str(),
        s.stop_reason,
        s.sweeps,
        s.max_change,
        s.seconds,
        folder.dir().display()
    );
    Ok(())
}

/// The task and its policy file in `dir`: reused when `dir` holds a verified solve of this
/// configuration, solved into `dir` (with `threads` workers, 0 = all) when the folder is empty
/// or `reuse` allows it, refused otherwise (see [`SolveFolder::plan_use`]). Reuse of an
/// unconverged solve is reported on standard error.
pub fn ensure_policy(
    task: TaskName,
    dir: &Path,
    config: Option<&Path>,
    threads: usize,
    reuse: &Reuse,
) -> Result<(Task, rtqmdp_policy::PolicyFile)> {
    let (built, reused) = ensure_policy_reused(task, dir, config, threads, reuse)?;
    Ok((built, reused.file))
}

/// Like [`ensure_policy`], returning the folder's manifest with the file.
pub fn ensure_policy_reused(
    task: TaskName,
    dir: &Path,
    config: Option<&Path>,
    threads: usize,
    reuse: &Reuse,
) -> Result<(Task, Reused)> {
    crate::limits::check_threads("--threads", threads)?;
    let built = build(load_config(task, config)?, config)?;
    let folder = SolveFolder::new(dir);
    let req = Request {
        task: task.as_str(),
        config_hash: built.config_hash(),
        command: reuse.command,
        explicit: reuse.explicit,
        force: reuse.flags.force,
        allow_unconverged: reuse.flags.allow_unconverged,
    };
    let reused = folder.use_or_solve::<anyhow::Error>(&req, &mut |l| eprintln!("{l}"), || {
        let args = SolveArgs {
            task,
            out: dir.to_path_buf(),
            config: config.map(Path::to_path_buf),
            map: None,
            goal: None,
            threads,
            tolerance: 0.01,
            discount: None,
            max_sweeps: 100_000,
            time_limit: None,
            mode: None,
            block: DEFAULT_BLOCK,
            explicit: false,
            checkpoint_every: 10,
            resume: false,
            // plan_use has decided that solving into the folder loses nothing.
            force: true,
        };
        let outcome = solve_task(&args, &built, reuse.command)?;
        if outcome.solution.stop_reason == StopReason::Cancelled {
            bail!("solve interrupted; nothing to use");
        }
        Ok(())
    })?;
    if let Some(w) = reused.unconverged_warning() {
        eprintln!("warning: {w}");
    }
    Ok((built, reused))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rtqmdp_grid::{Axis, GridSpace, StateSpace};
    use rtqmdp_policy::PolicyHeader;

    fn write(dir: &Path, stop: &str) {
        let space = StateSpace::single(
            GridSpace::new("pose", vec![Axis::new("x", 0.0, 2.0, 1.0, false).unwrap()]).unwrap(),
        );
        let header = PolicyHeader {
            task: "return".into(),
            space,
            actions: vec![rtqmdp_mdp::ActionInfo::named("a")],
            config_hash: "0123456789abcdef".into(),
            solve: serde_json::json!({}),
        };
        SolveFolder::new(dir)
            .write(&SolveRecord {
                header: &header,
                values: &[0.0, 1.0],
                policy: &[0, 0],
                stop_reason: stop,
                sweeps: 1,
                written_by: "solve",
                task_files: &[],
            })
            .unwrap();
    }

    #[test]
    fn the_report_says_when_a_reused_policy_did_not_converge() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "sweep_limit");
        let note = SolveFolder::new(dir.path()).unconverged_note();
        assert!(
            note.contains("NOT converged") && note.contains("sweep_limit"),
            "{note}"
        );
        write(dir.path(), "converged");
        assert_eq!(SolveFolder::new(dir.path()).unconverged_note(), "");
        assert_eq!(
            SolveFolder::new(dir.path().join("none")).unconverged_note(),
            ""
        );
    }
}
