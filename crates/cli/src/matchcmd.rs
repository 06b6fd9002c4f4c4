//! `rtqmdp match`: simulated matches of the keeper against the scripted attacker (paper
//! §3.3), goals conceded per decision maker; and `rtqmdp bench match`.

use anyhow::{Context, Result};
use rtqmdp_experiments::keeper_match::{self, MatchConfig, MatchMethod};
use rtqmdp_experiments::match_report;
use rtqmdp_experiments::reproduce::Progress;
use rtqmdp_filter::FilterKind;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Flags of `rtqmdp match`.
#[derive(Debug, clap::Args)]
pub struct MatchArgs {
    /// Length of each match in simulated minutes.
    #[arg(long, default_value_t = 5.0)]
    pub minutes: f64,
    /// Matches per method (seeds `--seed`, `--seed`+1, …); every method plays the same
    /// seeded attacks.
    #[arg(long, default_value_t = 4)]
    pub seeds: u64,
    /// First seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder for match.csv, match_shots.csv, match.json and the shot maps.
    #[arg(long, default_value = "results/match")]
    pub out: PathBuf,
    /// A `solve keeper` output folder, verified and reused (never solved over without
    /// --force); without it the policy in results/keeper is used, solved there first when
    /// the folder is empty.
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// A keeper configuration (TOML) whose `[world.play]` section sets the ball physics, the
    /// attacker and the ball tracker; its MDP part must match the policy's.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Keepers, comma-separated: decision methods of the registry (rtqmdp, exact, impl1,
    /// impl2) and the match's extras (oracle, no_keeper).
    #[arg(long, value_delimiter = ',', value_parser = method, default_value = "rtqmdp,impl1,impl2,oracle,no_keeper")]
    pub methods: Vec<MatchMethod>,
    /// Particles N of the pose filter; default: the configuration's `world.filter.particles`
    /// (1000).
    #[arg(long)]
    pub particles: Option<usize>,
    /// The pose filter; default: the configuration's `world.filter.kind` (uniform).
    #[arg(long, value_parser = crate::localize::filter_kind)]
    pub filter: Option<FilterKind>,
    /// Worker threads (0: one per core). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Also write `replays/match-<method>-seed<S>.html`: the first two minutes of each
    /// method's first match as a page that replays it step by step (the same seeded run).
    #[arg(long)]
    pub replays: bool,
    /// What to do with a policy folder holding something else.
    #[command(flatten)]
    pub reuse: crate::solve::ReuseFlags,
}

/// Parses a keeper's name: a method of the registry or one of the match's extras (clap
/// names the flag in its error).
pub fn method(name: &str) -> Result<MatchMethod, String> {
    MatchMethod::named(name).ok_or_else(|| {
        format!(
            "unknown method {:?}: expected one of {}",
            name.chars().take(40).collect::<String>(),
            MatchMethod::names()
        )
    })
}

/// The checked inputs of a match run.
pub struct Prepared {
    /// The keeper task.
    pub task: rtqmdp_tasks::KeeperTask,
    /// The policy folder's contents.
    pub reused: rtqmdp_policy::Reused,
    /// The match parameters.
    pub cfg: MatchConfig,
    /// The thread pool.
    pub pool: rayon::ThreadPool,
}

/// Checks the flags and opens the policy; the particle count and the filter not given are the
/// keeper configuration's (`world.filter.particles`, `world.filter.kind`).
#[allow(clippy::too_many_arguments)]
pub fn prepare(
    minutes: f64,
    particles: Option<usize>,
    filter: Option<FilterKind>,
    policy: Option<PathBuf>,
    config: Option<&Path>,
    threads: usize,
    command: &'static str,
    flags: crate::solve::ReuseFlags,
) -> Result<Prepared> {
    anyhow::ensure!(
        (rtqmdp_experiments::keeper_match::MIN_MATCH_MINUTES..=1440.0).contains(&minutes),
        "--minutes: expected a length in [1, 1440] minutes, got {}",
        crate::limits::short_number(minutes)
    );
    if let Some(n) = particles {
        crate::limits::check_particles(n)?;
    }
    crate::limits::check_threads("--threads", threads)?;
    let (task, reused) = crate::solve::keeper_policy(policy, config, threads, command, flags)?;
    let settings = rtqmdp_filter::FilterParams::of(task.world())?;
    let particles = particles.unwrap_or(settings.particles);
    let filter = match filter {
        Some(k) => k,
        None => FilterKind::named(settings.kind)?,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("starting the thread pool")?;
    Ok(Prepared {
        task,
        reused,
        cfg: MatchConfig {
            minutes,
            particles,
            filter,
            ..MatchConfig::default()
        },
        pool,
    })
}

/// `rtqmdp match`.
pub fn run(args: MatchArgs) -> Result<ExitCode> {
    anyhow::ensure!(
        (1..=10_000).contains(&args.seeds),
        "--seeds: expected 1 to 10000, got {}",
        args.seeds
    );
    anyhow::ensure!(
        !args.methods.is_empty(),
        "--methods: expected at least one method"
    );
    crate::limits::no_duplicates("--methods", &args.methods, |m| m.as_str())?;
    let seeds: Vec<u64> = crate::limits::seed_range("--seed", args.seed, args.seeds)?.collect();
    let p = prepare(
        args.minutes,
        args.particles,
        args.filter,
        args.policy,
        args.config.as_deref(),
        args.threads,
        "match",
        args.reuse,
    )?;
    let keeper = &p.task;
    let solved = rtqmdp_decide::Solved::from_file(keeper, &p.reused.file)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating output folder {}", args.out.display()))?;
    eprintln!(
        "match: {} methods × {} seeds × {} min, {} particles, {} filter",
        args.methods.len(),
        seeds.len(),
        args.minutes,
        p.cfg.particles,
        p.cfg.filter.name()
    );
    let t0 = std::time::Instant::now();
    let bar = crate::progress::Bar::new((args.methods.len() * seeds.len()) as u64, "matches");
    let tick = || bar.inc();
    let results = p.pool.install(|| {
        keeper_match::run_all(solved, keeper.world(), &args.methods, &seeds, &p.cfg, &tick)
    })?;
    bar.finish();
    let wall_s = t0.elapsed().as_secs_f64();
    let out = &args.out;
    let summary = match_report::write_outputs(
        out,
        &results,
        keeper.world(),
        &match_report::RunFacts {
            config: &p.cfg,
            seeds: &seeds,
            wall_s,
            threads: p.pool.current_num_threads(),
            policy: &p.reused.manifest.describe(),
            policy_warning: p.reused.unconverged_warning(),
        },
    )?;
    print!("{}", match_report::summary_table(&summary));
    if args.replays {
        for f in match_report::write_replays(
            solved,
            keeper.world(),
            &args.methods,
            seeds[0],
            &p.cfg,
            out,
        )? {
            eprintln!("wrote {}", f.display());
        }
    }
    eprintln!("wrote {} in {wall_s:.1} s", out.join("match.csv").display());
    Ok(ExitCode::SUCCESS)
}
