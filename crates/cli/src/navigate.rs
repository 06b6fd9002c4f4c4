//! `rtqmdp navigate`: seeded navigation trials on an occupancy-grid map with a simulated lidar
//! and a lidar localiser, per decision maker (`rtqmdp_experiments::navigate_trials`).

use crate::solve::PolicyArgs;
use anyhow::{Context, Result};
use rtqmdp_experiments::navigate_trials::{self, NavMethod, NavigateConfig, StartKnowledge};
use rtqmdp_experiments::reproduce::Progress;
use rtqmdp_filter::FilterKind;
use rtqmdp_tasks::NavigateTask;
use std::path::PathBuf;
use std::process::ExitCode;

/// Flags of `rtqmdp navigate`.
#[derive(Debug, clap::Args)]
pub struct NavigateArgs {
    /// The map: a ROS map_server YAML file (its image beside it).
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// The goal pose `X,Y,THETA` (metres, metres, radians).
    #[arg(long, allow_hyphen_values = true, value_parser = rtqmdp_tasks::navigate::parse_goal)]
    pub goal: Option<[f64; 3]>,
    /// Trials per method, filter and start knowledge (seeds `--seed` ..).
    #[arg(long, default_value_t = 50)]
    pub trials: u64,
    /// First seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder for navigate.csv, navigate.json, report.md and the trajectory pictures.
    #[arg(long, default_value = "results/navigate")]
    pub out: PathBuf,
    /// A navigation configuration (TOML; `[lidar]` and `[localisation]` set the sensor and the
    /// localisers).
    #[arg(long)]
    pub config: Option<PathBuf>,
    #[command(flatten)]
    pub policy: PolicyArgs,
    /// Particles N of the localiser.
    #[arg(long, default_value_t = 1000)]
    pub particles: usize,
    /// Localisers, comma-separated (lidar, lidar-uniform).
    #[arg(long, value_delimiter = ',', value_parser = FilterKind::named, default_value = "lidar,lidar-uniform")]
    pub filters: Vec<FilterKind>,
    /// Decision makers, comma-separated: methods of the registry (rtqmdp, exact, impl1,
    /// impl2) and the oracle.
    #[arg(long, value_delimiter = ',', value_parser = NavMethod::parse, default_value = "rtqmdp,impl1,impl2,oracle")]
    pub methods: Vec<NavMethod>,
    /// Start knowledge, comma-separated (unknown, known).
    #[arg(long, value_delimiter = ',', value_parser = StartKnowledge::named, default_value = "unknown,known")]
    pub start: Vec<StartKnowledge>,
    /// Simulated seconds before a trial is given up.
    #[arg(long, default_value_t = 300.0)]
    pub max_time: f64,
    /// Start every trial from this pose `X,Y,THETA` (metres, metres, radians) instead of a
    /// seeded random free pose per seed (with `--methods oracle`: a rollout of π\*).
    #[arg(long, allow_hyphen_values = true, value_parser = rtqmdp_tasks::navigate::parse_pose)]
    pub from: Option<[f64; 3]>,
    /// Also write `replays/navigate-<method>-<filter>-<start>-seed<S>.html`: each row's first
    /// seed replayed over the map step by step (particles, lidar returns, estimate, truth,
    /// the decision's options).
    #[arg(long)]
    pub replays: bool,
    /// Worker threads (0: one per core). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// `rtqmdp navigate`.
pub fn run(args: NavigateArgs) -> Result<ExitCode> {
    let cfg = NavigateConfig {
        trials: args.trials,
        first_seed: args.seed,
        particles: args.particles,
        methods: args.methods.clone(),
        filters: args.filters.clone(),
        starts: args.start.clone(),
        max_time_s: args.max_time,
        from: args.from.map(|[x, y, t]| [x * 1000.0, y * 1000.0, t]),
        ..NavigateConfig::default()
    };
    cfg.check()?;
    rtqmdp_mdp::limits::check_threads("--threads", args.threads)?;
    let mut config = crate::tasks::load_config::<NavigateTask>(args.config.as_deref())?;
    <NavigateTask as rtqmdp_serve::ServedTask>::set_map_goal(
        &mut config,
        args.map.as_deref(),
        args.goal,
    );
    eprintln!("building the navigate task (map, stencils) ...");
    let place = rtqmdp_serve::solve::place_of(args.config.as_deref(), None);
    let (task, reused) = args.policy.open_config::<NavigateTask>(
        &args.out.join("policy"),
        config,
        &place,
        args.threads,
        "navigate",
    )?;
    let task = &task;
    let solved = rtqmdp_decide::Solved::from_file(task, &reused.file)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()
        .context("starting the thread pool")?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating output folder {}", args.out.display()))?;
    let n = navigate_trials::trial_count(&cfg);
    eprintln!("navigate: {n} trials: {cfg}");
    let t0 = std::time::Instant::now();
    let bar = crate::progress::Bar::new(n, "trials");
    let tick = || bar.inc();
    let rows = pool.install(|| navigate_trials::run_all(solved, &cfg, &tick))?;
    bar.finish();
    let wall_s = t0.elapsed().as_secs_f64();
    let out = &args.out;
    let table = navigate_trials::write_report(
        out,
        &navigate_trials::RunFacts {
            task,
            config: &cfg,
            rows: &rows,
            policy: &reused.manifest.describe(),
            wall_s,
            threads: pool.current_num_threads(),
        },
    )?;
    print!("{table}");
    if args.replays {
        for f in pool.install(|| navigate_trials::write_replays(solved, &cfg, out))? {
            eprintln!("wrote {}", f.display());
        }
    }
    eprintln!(
        "wrote {} in {wall_s:.1} s",
        out.join("navigate.csv").display()
    );
    Ok(ExitCode::SUCCESS)
}
