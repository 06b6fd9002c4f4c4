//! `rtqmdp bench serve --policy DIR`: the flags; the benchmark is
//! `rtqmdp_experiments::serve_bench`.

use anyhow::Result;
use rtqmdp_experiments::serve_bench::{ServeBench, bench_serve};
use std::path::PathBuf;
use std::process::ExitCode;

/// `rtqmdp bench serve`.
#[derive(Debug, clap::Args)]
pub struct ServeBenchArgs {
    /// A solve folder of any served task.
    #[arg(long)]
    pub policy: PathBuf,
    /// Particles per request.
    #[arg(long, default_value_t = 1000)]
    pub particles: usize,
    /// Distinct requests, each a belief about a random pose in the keeper's half with a
    /// random ball (not seen half of the time; the keeper only).
    #[arg(long, default_value_t = 200)]
    pub requests: usize,
    /// The beliefs (`rtqmdp_experiments::decide_bench::scenario_beliefs`): `concentrated`
    /// (σ = 50 mm and 5°: a localised robot), `random` (σ of 10–600 mm and 1–60°) or `uniform`
    /// (over the keeper's half).
    #[arg(long, default_value = "concentrated")]
    pub scenario: String,
    /// Rounds over the requests per operation (opening: times the folder is opened).
    #[arg(long, default_value_t = 5)]
    pub rounds: usize,
    /// Seed of the beliefs and of the decisions.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also write the requests as JSON lines (for `scripts/python-bench.py`).
    #[arg(long)]
    pub dump_requests: Option<PathBuf>,
    /// Also time building the task with its transition tables (what opening cost before
    /// decision-only construction; seconds for the keeper).
    #[arg(long)]
    pub full_build: bool,
}

/// Runs the benchmark and prints its JSON.
pub fn run(args: ServeBenchArgs) -> Result<ExitCode> {
    anyhow::ensure!(args.rounds >= 1, "--rounds: expected at least 1");
    anyhow::ensure!(args.requests >= 1, "--requests: expected at least 1");
    crate::limits::check_particles(args.particles)?;
    let report = bench_serve(
        &ServeBench {
            policy: args.policy,
            particles: args.particles,
            requests: args.requests,
            scenario: args.scenario,
            rounds: args.rounds,
            seed: args.seed,
            dump_requests: args.dump_requests,
            full_build: args.full_build,
            decide_program: std::env::current_exe()?,
        },
        &mut |l| eprintln!("{l}"),
    )?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(ExitCode::SUCCESS)
}
