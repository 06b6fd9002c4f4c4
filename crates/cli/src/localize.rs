//! `rtqmdp localize`: a seeded localisation scenario written as CSV and particle snapshots.

use anyhow::Result;
use rtqmdp_experiments::localize::{LocalizeScenario, run, write_outputs};
use rtqmdp_filter::FilterKind;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `rtqmdp localize`.
#[derive(Debug, clap::Args)]
pub struct LocalizeArgs {
    /// Seed of every random stream of the run, overriding the scenario's `seed` (default: the
    /// scenario's, 0 without a scenario).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output folder: localize.csv and PNG/SVG snapshots of the particle cloud.
    #[arg(long, default_value = "results/localize")]
    pub out: PathBuf,
    /// A TOML scenario (start pose, script of actions, filter, particles, duration, head,
    /// ball, kidnap, snapshot times); the default is an unknown start, head panning, standing
    /// still for 10 s.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Filter kind, overriding the scenario's: a name registered in `rtqmdp_filter::FilterKind::ALL`
    /// (uniform, standard).
    #[arg(long, value_parser = filter_kind)]
    pub filter: Option<FilterKind>,
    /// Particle count, overriding the scenario's.
    #[arg(long)]
    pub particles: Option<usize>,
}

/// Parses `--filter NAME` against the filter registry.
pub fn filter_kind(name: &str) -> Result<FilterKind, String> {
    FilterKind::named(name).map_err(|e| e.to_string())
}

/// `rtqmdp localize`.
pub fn run_cmd(args: LocalizeArgs) -> Result<ExitCode> {
    let mut scenario: LocalizeScenario = match &args.scenario {
        Some(f) => {
            let text = crate::limits::read_input_file("scenario file", f)?;
            // The tasks' TOML parser: it quotes only an excerpt of the input in errors.
            rtqmdp_tasks::parse_toml(&text, &format!("scenario file {}", f.display()))?
        }
        None => LocalizeScenario::default(),
    };
    if let Some(seed) = args.seed {
        if args.scenario.is_some() && seed != scenario.seed {
            eprintln!(
                "--seed {seed} overrides the scenario's seed {}",
                scenario.seed
            );
        }
        scenario.seed = seed;
    }
    if let Some(k) = args.filter {
        scenario.filter = k;
    }
    if let Some(n) = args.particles {
        let max = rtqmdp_world::MAX_PARTICLES;
        anyhow::ensure!(
            (1..=max).contains(&n),
            "--particles: expected 1 to {max}, got {n}"
        );
        scenario.particles = Some(n);
    }
    let world = rtqmdp_world::World::default();
    let result = run(&scenario, &world)?;
    let files = write_outputs(&result, &world, &args.out)?;
    if let Some(last) = result.rows.last() {
        eprintln!(
            "after {:.1} s: position error {:.0} mm, {} collisions, {} filter resets, {} detections used, \
             {} refused (non-finite / out of range / unknown: {} / {} / {}), {} odometry readings refused",
            last.t_s,
            last.position_error(),
            last.collisions,
            result.resets,
            result.filter.observations,
            result.filter.rejected_observations.total(),
            result.filter.rejected_observations.non_finite,
            result.filter.rejected_observations.out_of_range,
            result.filter.rejected_observations.unknown_target,
            result.filter.rejected_controls.total(),
        );
    }
    eprintln!("wrote {} files to {}", files.len(), args.out.display());
    Ok(ExitCode::SUCCESS)
}
