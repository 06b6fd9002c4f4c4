//! `rtqmdp plot rollouts`: the paper's Fig. 4, π* trajectories with the state known.

use crate::solve::{Reuse, ReuseFlags, ensure_policy_reused};
use crate::tasks::{Task, TaskName};
use anyhow::{Context, Result};
use rtqmdp_plot::FieldPlot;
use rtqmdp_policy::write_atomically;
use rtqmdp_tasks::keeper::RolloutEnd;
use rtqmdp_world::{Pose, rng_from_seed};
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
    #[arg(long, default_value_t = 200)]
    pub max_steps: usize,
    /// What to do with a policy folder holding something else.
    #[command(flatten)]
    pub reuse: ReuseFlags,
}

/// A start pose (x mm, y mm, θ deg) and a static ball (field x, y mm; `None`: no ball in sight).
pub type Fig4Start = ((f64, f64, f64), Option<(f64, f64)>);

/// The six starts of Fig. 4.
pub const FIG4_STARTS: [Fig4Start; 6] = [
    ((1300.0, 0.0, 180.0), None),
    ((1200.0, 900.0, 0.0), Some((1700.0, -700.0))),
    ((1900.0, -900.0, 90.0), Some((1300.0, 400.0))),
    ((1500.0, -1000.0, 45.0), Some((1150.0, -250.0))),
    ((1900.0, 800.0, -90.0), Some((1250.0, 750.0))),
    ((1600.0, 300.0, -150.0), Some((2050.0, -600.0))),
];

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
        ensure_policy_reused(TaskName::Keeper, &dir, args.config.as_deref(), 0, &reuse)?;
    let Task::Keeper(keeper) = &task else {
        unreachable!("asked for the keeper")
    };
    let summary = draw_fig4(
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

/// Draws Fig. 4 into `out` (fig4.png, fig4.svg, rollouts.csv) and returns one line per rollout.
pub fn draw_fig4(
    keeper: &rtqmdp_tasks::KeeperTask,
    policy: &[u8],
    out: &std::path::Path,
    seed: u64,
    max_steps: usize,
) -> Result<Vec<String>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut plot = FieldPlot::new(
        keeper.world(),
        "Fig. 4: keeper trajectories of the optimal policy with the state known",
    );
    plot.zoom((850.0, 2550.0), (-1500.0, 1500.0))
        .width(900)
        .arrow_length(90.0);
    let mut csv = rtqmdp_experiments::table::CsvText::new(&[
        "rollout", "step", "x", "y", "theta", "action", "end",
    ]);
    let mut rng = rng_from_seed(seed, 0);
    let mut lines = Vec::new();
    for (i, &((x, y, t), ball)) in FIG4_STARTS.iter().enumerate() {
        let r = keeper.rollout(
            policy,
            Pose::from_degrees(x, y, t),
            ball,
            max_steps,
            &mut rng,
        );
        let end = match r.end {
            RolloutEnd::Final(case) => serde_json::to_value(case)?
                .as_str()
                .unwrap_or("final")
                .to_string(),
            RolloutEnd::OutOfDomain => "out_of_domain".into(),
            RolloutEnd::StepLimit => "step_limit".into(),
        };
        for (k, p) in r.poses.iter().enumerate() {
            let action = r
                .actions
                .get(k)
                .map(|&a| keeper.world().actions.get(a as usize).name.clone())
                .unwrap_or_default();
            csv.row([
                i.to_string(),
                k.to_string(),
                format!("{:.1}", p.x),
                format!("{:.1}", p.y),
                format!("{:.2}", p.theta_deg()),
                action,
                end.clone(),
            ]);
        }
        let label = match ball {
            Some(_) => format!("{}: {} steps, {end}", i + 1, r.actions.len()),
            None => format!("{} (no ball): {} steps, {end}", i + 1, r.actions.len()),
        };
        plot.add_trajectory_with_arrows(&r.poses, &label, 3);
        if let Some((bx, by)) = ball {
            plot.add_point(bx, by, "");
        }
        lines.push(format!("rollout {label}"));
    }
    plot.save_png(out.join("fig4.png"))?;
    plot.save_svg(out.join("fig4.svg"))?;
    let csv = csv.finish();
    write_atomically(&out.join("rollouts.csv"), |w| w.write_all(csv.as_bytes()))?;
    Ok(lines)
}
