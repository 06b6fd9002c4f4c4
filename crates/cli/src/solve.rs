//! `rtqmdp solve TASK --out DIR`.

use crate::progress::CliSink;
use anyhow::{Context, Result, bail};
use rtqmdp_mdp::{StopReason, SweepMode};
use rtqmdp_policy::Reused;
use rtqmdp_serve::{NamedSolve, ServedTask, SolveSettings, TaskEntry};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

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
    /// The library's form.
    pub fn library(&self) -> rtqmdp_serve::Reuse<'static> {
        rtqmdp_serve::Reuse {
            command: self.command,
            explicit: self.explicit,
            force: self.flags.force,
            allow_unconverged: self.flags.allow_unconverged,
        }
    }
}

/// How each sweep updates the values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModeArg {
    /// Double-buffered.
    Jacobi,
    /// In place within fixed blocks (deterministic for any thread count).
    GaussSeidel,
}

impl ModeArg {
    /// The library's sweep mode with `block` states per in-place block.
    pub fn sweep_mode(self, block: usize) -> SweepMode {
        match self {
            ModeArg::Jacobi => SweepMode::Jacobi,
            ModeArg::GaussSeidel => SweepMode::BlockGaussSeidel {
                block: block.max(1),
            },
        }
    }
}

/// Arguments of `rtqmdp solve`.
#[derive(Debug, clap::Args)]
pub struct SolveArgs {
    /// The task to solve (keeper, return, navigate).
    #[arg(value_parser = crate::tasks::parse_task)]
    pub task: &'static TaskEntry,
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
    /// Sweep mode (default: the task's: jacobi for navigate, gauss-seidel for the others).
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// States per in-place block (Gauss–Seidel mode).
    #[arg(long, default_value_t = rtqmdp_serve::solve::DEFAULT_BLOCK)]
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

/// `rtqmdp solve`.
pub fn run(args: SolveArgs) -> Result<ExitCode> {
    check_flags(&args)?;
    let text = crate::tasks::read_config(args.config.as_deref())?;
    let goal = args
        .goal
        .as_deref()
        .map(|g| rtqmdp_tasks::navigate::parse_goal(g).context("--goal"))
        .transpose()?;
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        // A second handler cannot be installed when solve runs twice in one process; that is fine.
        let _ = ctrlc::set_handler(move || {
            eprintln!("\ninterrupted: finishing the current sweep and saving a checkpoint ...");
            c.store(true, Ordering::Relaxed);
        });
    }
    let job = NamedSolve {
        task: args.task.name,
        config_toml: text.as_deref(),
        config_file: args.config.as_deref(),
        discount: args.discount,
        map: args.map.as_deref(),
        goal,
        out: &args.out,
        settings: SolveSettings {
            tolerance: args.tolerance,
            max_sweeps: args.max_sweeps,
            time_limit: args
                .time_limit
                .map(|t| crate::limits::check_seconds("--time-limit", t))
                .transpose()?,
            threads: args.threads,
            mode: args.mode.map(|m| m.sweep_mode(args.block)),
            explicit: args.explicit,
            checkpoint_every: args.checkpoint_every,
            resume: args.resume,
            force: args.force,
            written_by: "solve".into(),
            cancel: Some(cancel),
        },
    };
    let solution = rtqmdp_serve::solve_named(&job, &mut CliSink)?;
    Ok(if solution.stop_reason == StopReason::Cancelled {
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

/// The task of the configuration in `config` (the defaults when `None`) and its policy in
/// `dir`: reused when `dir` holds a verified solve of it, solved into `dir` (with `threads`
/// workers, 0 = all) when the folder is empty or `reuse` allows it, refused otherwise — the
/// library's one reuse rule, [`rtqmdp_serve::ensure_policy`].
pub fn ensure_policy<T: ServedTask>(
    dir: &Path,
    config: Option<&Path>,
    threads: usize,
    reuse: &Reuse,
) -> Result<(T, Reused)> {
    crate::limits::check_threads("--threads", threads)?;
    let text = crate::tasks::read_config(config)?;
    let place = rtqmdp_serve::solve::place_of(config, text.as_deref());
    let cfg = rtqmdp_serve::solve::parse_config::<T>(text.as_deref(), &place)?;
    Ok(rtqmdp_serve::ensure_policy::<T>(
        dir,
        cfg,
        &place,
        threads,
        &reuse.library(),
        &mut CliSink,
    )?)
}

/// The keeper policy of `match` and the keeper benchmarks: `--policy DIR` (explicit) or
/// `results/keeper`, checked and reused or solved ([`ensure_policy`]), with a configuration
/// file and the solver's threads.
pub(crate) fn keeper_policy(
    policy: Option<std::path::PathBuf>,
    config: Option<&std::path::Path>,
    threads: usize,
    command: &'static str,
    flags: ReuseFlags,
) -> Result<(rtqmdp_tasks::KeeperTask, rtqmdp_policy::Reused)> {
    let explicit = policy.is_some();
    let dir = policy.unwrap_or_else(|| "results/keeper".into());
    let reuse = Reuse {
        command,
        explicit,
        flags,
    };
    ensure_policy::<rtqmdp_tasks::KeeperTask>(&dir, config, threads, &reuse)
}
