//! `rtqmdp plot rollouts`: the paper's Fig. 4, π* trajectories with the state known.

use crate::solve::{Reuse, ReuseFlags, ensure_policy};
use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;

/// Plots.
#[derive(Debug, clap::Subcommand)]
pub enum PlotCommand {
    /// Fig. 4: π* trajectories with the state known, from several start poses and balls.
    Rollouts(RolloutArgs),
}

/// Arguments of `rtqmdp plot rollouts`.
#[derive(Debug, clap::Args)]
pub struct RolloutArgs {
    /// A `solve keeper` output folder (default results/keeper); solved there first when empty.
    /// A folder given here is never solved over without --force.
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// The keeper configuration (defaults if absent).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder for fig4.png, fig4.svg and rollouts.csv.
    #[arg(long, default_value = "results/fig4")]
    pub out: PathBuf,
    /// Seed of the motion noise.
    #[arg(long, default_value_t = 4)]
    pub seed: u64,
    /// Step limit per rollout.
    #[arg(long, default_value_t = rtqmdp_experiments::fig4::MAX_STEPS)]
    pub max_steps: usize,
    /// What to do with a policy folder holding something else.
    #[command(flatten)]
    pub reuse: ReuseFlags,
}

/// `rtqmdp plot rollouts`.
pub fn run(cmd: PlotCommand) -> Result<ExitCode> {
    let PlotCommand::Rollouts(args) = cmd;
    let reuse = Reuse {
        command: "plot rollouts",
        explicit: args.policy.is_some(),
        flags: args.reuse,
    };
    let dir = args.policy.unwrap_or_else(|| "results/keeper".into());
    let (task, reused) =
        ensure_policy::<rtqmdp_tasks::KeeperTask>(&dir, args.config.as_deref(), 0, &reuse)?;
    let keeper = &task;
    let summary = rtqmdp_experiments::fig4::draw(
        keeper,
        reused.file.policy(),
        &args.out,
        args.seed,
        args.max_steps,
    )?;
    if let Some(w) = reused.unconverged_warning() {
        // In the outputs too: beside the figure, not inside the CSV, whose columns are fixed.
        rtqmdp_policy::write_bytes_atomically(
            &args.out.join("WARNING-unconverged-policy.txt"),
            format!("{w}\n").as_bytes(),
        )?;
    }
    for line in &summary {
        eprintln!("{line}");
    }
    eprintln!(
        "wrote fig4.png, fig4.svg and rollouts.csv to {}",
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
