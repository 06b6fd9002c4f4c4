//! `rtqmdp navigate`: seeded navigation trials on an occupancy-grid map with a simulated lidar
//! and a lidar localiser, per decision maker (`rtqmdp_experiments::navigate_trials`).

use crate::solve::ReuseFlags;
use anyhow::{Context, Result, bail};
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
    #[arg(long, allow_hyphen_values = true)]
    pub goal: Option<String>,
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
    /// A `solve navigate` folder of this configuration, verified and reused; without it the
    /// policy is solved into OUT/policy (or reused from there).
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Particles N of the localiser.
    #[arg(long, default_value_t = 1000)]
    pub particles: usize,
    /// Localisers, comma-separated (lidar, lidar-uniform).
    #[arg(long, value_delimiter = ',', value_parser = crate::localize::filter_kind, default_value = "lidar,lidar-uniform")]
    pub filters: Vec<FilterKind>,
    /// Decision makers, comma-separated: methods of the registry (rtqmdp, exact, impl1,
    /// impl2) and the oracle.
    #[arg(long, value_delimiter = ',', value_parser = method, default_value = "rtqmdp,impl1,impl2,oracle")]
    pub methods: Vec<NavMethod>,
    /// Start knowledge, comma-separated (unknown, known).
    #[arg(long, value_delimiter = ',', value_parser = start, default_value = "unknown,known")]
    pub start: Vec<StartKnowledge>,
    /// Simulated seconds before a trial is given up.
    #[arg(long, default_value_t = 300.0)]
    pub max_time: f64,
    /// Worker threads (0: one per core). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// What to do with a policy folder holding something else.
    #[command(flatten)]
    pub reuse: ReuseFlags,
}

/// Parses a navigation decision maker's name: a method of the registry or the oracle (clap
/// names the flag in its error).
pub fn method(name: &str) -> Result<NavMethod, String> {
    NavMethod::named(name).ok_or_else(|| {
        format!(
            "unknown method {:?}: expected one of {}",
            name.chars().take(40).collect::<String>(),
            NavMethod::names()
        )
    })
}

/// Parses `unknown` or `known`.
pub fn start(name: &str) -> Result<StartKnowledge, String> {
    match name {
        "unknown" => Ok(StartKnowledge::Unknown),
        "known" => Ok(StartKnowledge::Known),
        _ => Err(format!("expected unknown or known, got {name:?}")),
    }
}

/// `rtqmdp navigate`.
pub fn run(args: NavigateArgs) -> Result<ExitCode> {
    if !(1..=100_000).contains(&args.trials) {
        bail!("--trials: expected 1 to 100000, got {}", args.trials);
    }
    crate::limits::check_particles(args.particles)?;
    crate::limits::check_threads("--threads", args.threads)?;
    if !(args.max_time.is_finite() && args.max_time > 0.0 && args.max_time <= 86_400.0) {
        bail!(
            "--max-time: expected seconds in (0, 86400], got {}",
            args.max_time
        );
    }
    if args.methods.is_empty() || args.filters.is_empty() || args.start.is_empty() {
        bail!("--methods, --filters and --start each need at least one value");
    }
    crate::limits::seed_range("--seed", args.seed, args.trials)?;
    crate::limits::no_duplicates("--methods", &args.methods, |m| m.as_str())?;
    crate::limits::no_duplicates("--filters", &args.filters, |k| k.name())?;
    crate::limits::no_duplicates("--start", &args.start, |s| s.as_str())?;
    if let Some(k) = args.filters.iter().find(|k| !k.on_map()) {
        let on_map: Vec<&str> = FilterKind::for_world(true).map(|k| k.name()).collect();
        bail!(
            "--filters: {:?} localises on the keeper field's landmarks; on a map use one of {}",
            k.name(),
            on_map.join(", ")
        );
    }
    let mut config = crate::tasks::load_config::<NavigateTask>(args.config.as_deref())?;
    let goal = args
        .goal
        .as_deref()
        .map(|g| rtqmdp_tasks::navigate::parse_goal(g).context("--goal"))
        .transpose()?;
    <NavigateTask as rtqmdp_serve::ServedTask>::set_map_goal(
        &mut config,
        args.map.as_deref(),
        goal,
    );
    eprintln!("building the navigate task (map, stencils) ...");
    let policy_dir = args
        .policy
        .clone()
        .unwrap_or_else(|| args.out.join("policy"));
    let reuse = crate::solve::Reuse {
        command: "navigate",
        explicit: args.policy.is_some(),
        flags: args.reuse,
    };
    let (built, reused) = rtqmdp_serve::ensure_policy::<NavigateTask>(
        &policy_dir,
        config,
        &rtqmdp_serve::solve::place_of(args.config.as_deref(), None),
        args.threads,
        &reuse.library(),
        &mut crate::progress::CliSink,
    )?;
    let task = &built;
    let solved = rtqmdp_decide::Solved::from_file(task, &reused.file)?;
    let cfg = NavigateConfig {
        trials: args.trials,
        first_seed: args.seed,
        particles: args.particles,
        methods: args.methods.clone(),
        filters: args.filters.clone(),
        starts: args.start.clone(),
        max_time_s: args.max_time,
        ..NavigateConfig::default()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()
        .context("starting the thread pool")?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating output folder {}", args.out.display()))?;
    let n = navigate_trials::trial_count(&cfg);
    eprintln!(
        "navigate: {n} trials ({} methods, {} filters, {} starts, {} seeds), {} particles",
        cfg.methods.len(),
        cfg.filters.len(),
        cfg.starts.len(),
        cfg.trials,
        cfg.particles
    );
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
    eprintln!(
        "wrote {} in {wall_s:.1} s",
        out.join("navigate.csv").display()
    );
    Ok(ExitCode::SUCCESS)
}
