//! `rtqmdp reproduce --out DIR`: the paper's experiments with one command. The reproduction
//! itself lives in `rtqmdp_experiments::reproduce`; this file parses the flags and supplies
//! what only the program decides: which policy folders may be reused or solved (the reuse
//! rules of `crate::solve`) and the progress bars.

use crate::solve::{Reuse, ReuseFlags, ensure_policy};
use crate::tasks::{Task, TaskConfig, TaskName, load_config};
use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use rtqmdp_experiments::ExperimentError;
use rtqmdp_experiments::reproduce::{self, Host, Options, Progress};
use rtqmdp_policy::PolicyFile;
use rtqmdp_tasks::{KeeperConfig, KeeperTask, ReturnConfig, ReturnTask};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `rtqmdp reproduce`.
#[derive(Debug, clap::Args)]
pub struct ReproduceArgs {
    /// Output folder (policies are reused from it when their configuration matches).
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// A smoke test in a minute or less: a coarse keeper grid, 2 start poses, 1 seed, short runs.
    #[arg(long)]
    pub quick: bool,
    /// Seed of every trial.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Seeds per start pose for §3.4 (default 20; quick 1).
    #[arg(long)]
    pub repetitions: Option<usize>,
    /// The keeper configuration (defaults if absent; ignored with --quick).
    #[arg(long)]
    pub keeper_config: Option<PathBuf>,
    /// The return-to-goal configuration, whose world (filter, camera, noise) the §3.4 trials
    /// also use (defaults if absent; ignored with --quick).
    #[arg(long)]
    pub return_config: Option<PathBuf>,
    /// Run the sensitivity study even with --quick (on the quick configurations: a smoke test).
    #[arg(long)]
    pub sensitivity: bool,
    /// Worker threads for the solves and the trials (0: one per core). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// What to do with policy folders holding a solve reproduce did not write.
    #[command(flatten)]
    pub reuse: ReuseFlags,
}

/// The CLI as the reproduction's host: policies by the reuse rules of `reproduce`, config
/// files read with the CLI's input checks, indicatif progress bars.
struct CliHost {
    reuse: Reuse,
}

/// An error of the CLI, handed to the library (the whole chain of causes in one message).
fn host_error(e: anyhow::Error) -> ExperimentError {
    ExperimentError::Host(format!("{e:#}"))
}

impl CliHost {
    fn policy(
        &self,
        task: TaskName,
        dir: &Path,
        config: Option<&Path>,
        threads: usize,
    ) -> reproduce::Result<(Task, PolicyFile)> {
        ensure_policy(task, dir, config, threads, &self.reuse).map_err(host_error)
    }
}

impl Host for CliHost {
    fn keeper_config(&self, file: Option<&Path>) -> reproduce::Result<KeeperConfig> {
        match load_config(TaskName::Keeper, file).map_err(host_error)? {
            TaskConfig::Keeper(c) => Ok(*c),
            _ => unreachable!("asked for the keeper"),
        }
    }
    fn return_config(&self, file: Option<&Path>) -> reproduce::Result<ReturnConfig> {
        match load_config(TaskName::Return, file).map_err(host_error)? {
            TaskConfig::Return(c) => Ok(*c),
            _ => unreachable!("asked for the return task"),
        }
    }
    fn keeper_policy(
        &self,
        dir: &Path,
        config: Option<&Path>,
        threads: usize,
    ) -> reproduce::Result<(KeeperTask, PolicyFile)> {
        match self.policy(TaskName::Keeper, dir, config, threads)? {
            (Task::Keeper(t), f) => Ok((*t, f)),
            _ => unreachable!("asked for the keeper"),
        }
    }
    fn return_policy(
        &self,
        dir: &Path,
        config: Option<&Path>,
        threads: usize,
    ) -> reproduce::Result<(ReturnTask, PolicyFile)> {
        match self.policy(TaskName::Return, dir, config, threads)? {
            (Task::Return(t), f) => Ok((*t, f)),
            _ => unreachable!("asked for the return task"),
        }
    }
    fn progress(&self, len: u64, what: &str) -> Box<dyn Progress + '_> {
        Box::new(Bar::new(len, what))
    }
}

/// A progress bar; when standard error is not a terminal (the bar hides itself), a plain
/// line every tenth of the work instead.
pub(crate) struct Bar {
    bar: ProgressBar,
    what: String,
}

impl Bar {
    pub(crate) fn new(len: u64, what: &str) -> Self {
        use std::io::IsTerminal;
        let bar = ProgressBar::new(len);
        if !std::io::stderr().is_terminal() {
            bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
        }
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix:>12} [{bar:40}] {pos}/{len} ({elapsed_precise}, eta {eta})",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        bar.set_prefix(what.to_string());
        Self {
            bar,
            what: what.to_string(),
        }
    }
}

impl Progress for Bar {
    fn inc(&self) {
        self.bar.inc(1);
        let (k, n) = (self.bar.position(), self.bar.length().unwrap_or(0).max(1));
        if self.bar.is_hidden() && (k * 10 / n) != ((k - 1) * 10 / n) {
            eprintln!(
                "  {} {k}/{n} ({:.0} s)",
                self.what,
                self.bar.elapsed().as_secs_f64()
            );
        }
    }
    fn finish(&self) {
        self.bar.finish();
    }
}

/// `rtqmdp reproduce`.
pub fn run(args: ReproduceArgs) -> Result<ExitCode> {
    crate::limits::check_threads("--threads", args.threads)?;
    // every protocol counts its seeds up from --seed; none runs 2^32 of them
    crate::limits::seed_range("--seed", args.seed, 1 << 32)?;
    let host = CliHost {
        reuse: Reuse::own("reproduce", args.reuse),
    };
    let options = Options {
        out: args.out,
        quick: args.quick,
        seed: args.seed,
        repetitions: args.repetitions,
        keeper_config: args.keeper_config,
        return_config: args.return_config,
        sensitivity: args.sensitivity,
        threads: args.threads,
        methods: Vec::new(),
    };
    reproduce::run(&options, &host)?;
    Ok(ExitCode::SUCCESS)
}
