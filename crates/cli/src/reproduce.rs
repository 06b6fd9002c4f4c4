//! `rtqmdp reproduce --out DIR`: the paper's experiments with one command. The reproduction
//! itself lives in `rtqmdp_experiments::reproduce`; this file parses the flags, reads the
//! configuration files and supplies the progress bars.

use crate::progress::Bar;
use crate::solve::ReuseFlags;
use anyhow::Result;
use rtqmdp_experiments::reproduce::{self, Options, Progress, ProgressSink};
use rtqmdp_tasks::{KeeperTask, ReturnTask};
use std::path::PathBuf;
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

/// The CLI's progress displays for the reproduction: indicatif bars, and solves shown as
/// `rtqmdp solve` shows them.
struct CliProgress;

impl ProgressSink for CliProgress {
    fn progress(&self, len: u64, what: &str) -> Box<dyn Progress + '_> {
        Box::new(Bar::new(len, what))
    }
    fn solves(&self) -> Box<dyn rtqmdp_serve::SolveSink + '_> {
        Box::new(crate::progress::CliSink)
    }
}

/// `rtqmdp reproduce`.
pub fn run(args: ReproduceArgs) -> Result<ExitCode> {
    crate::limits::check_threads("--threads", args.threads)?;
    // every protocol counts its seeds up from --seed; none runs 2^32 of them
    crate::limits::seed_range("--seed", args.seed, 1 << 32)?;
    let (keeper, ret) = if args.quick {
        // --quick uses its own configurations
        Default::default()
    } else {
        (
            crate::tasks::load_config::<KeeperTask>(args.keeper_config.as_deref())?,
            crate::tasks::load_config::<ReturnTask>(args.return_config.as_deref())?,
        )
    };
    let options = Options {
        out: args.out,
        quick: args.quick,
        seed: args.seed,
        repetitions: args.repetitions,
        keeper,
        keeper_file: args.keeper_config,
        ret,
        return_file: args.return_config,
        sensitivity: args.sensitivity,
        threads: args.threads,
        force: args.reuse.force,
        allow_unconverged: args.reuse.allow_unconverged,
        methods: Vec::new(),
    };
    reproduce::run(&options, &CliProgress)?;
    Ok(ExitCode::SUCCESS)
}
