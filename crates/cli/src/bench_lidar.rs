//! `rtqmdp bench lidar`: the flags; the benchmark is `rtqmdp_experiments::lidar_bench`.

use anyhow::{Context, Result};
use rtqmdp_experiments::lidar_bench::{LidarBench, bench_lidar};
use std::path::PathBuf;

/// Flags of `rtqmdp bench lidar`.
#[derive(Debug, clap::Args)]
pub struct LidarBenchArgs {
    /// The map (ROS map_server YAML).
    #[arg(long, default_value = "assets/maps/office.yaml")]
    pub map: PathBuf,
    /// A free start pose `X,Y,THETA` (m, m, rad) of the recorded walk.
    #[arg(long, default_value = "2.0,4.0,0", allow_hyphen_values = true)]
    pub start: String,
    /// Particles N.
    #[arg(long, default_value_t = 1000)]
    pub particles: usize,
    /// Beams used per scan (`localisation.max_beams`).
    #[arg(long, default_value_t = 60)]
    pub beams: usize,
    /// Updates timed per round.
    #[arg(long, default_value_t = 200)]
    pub updates: usize,
    /// Rounds.
    #[arg(long, default_value_t = 7)]
    pub rounds: usize,
}

/// `rtqmdp bench lidar`.
pub fn run(args: LidarBenchArgs) -> Result<std::process::ExitCode> {
    crate::limits::check_particles(args.particles)?;
    anyhow::ensure!(
        (1..=4096).contains(&args.beams),
        "--beams: expected 1 to 4096"
    );
    anyhow::ensure!(
        (1..=100_000).contains(&args.updates) && (1..=1000).contains(&args.rounds),
        "--updates: 1 to 100000, --rounds: 1 to 1000"
    );
    let start = rtqmdp_tasks::navigate::parse_goal(&args.start).context("--start")?;
    let out = bench_lidar(&LidarBench {
        map: args.map,
        start,
        particles: args.particles,
        beams: args.beams,
        updates: args.updates,
        rounds: args.rounds,
    })
    .context("bench lidar")?;
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(std::process::ExitCode::SUCCESS)
}
