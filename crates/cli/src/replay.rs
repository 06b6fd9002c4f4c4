//! `rtqmdp replay`: an HTML page replaying a run — from an episode log, or by running one
//! §3.4 trial and recording it.

use crate::solve::{Reuse, ReuseFlags, ensure_policy};
use anyhow::{Context, Result, bail};
use rtqmdp_decide::Solved;
use rtqmdp_experiments::episode::{EpisodeLog, EpisodeRecorder};
use rtqmdp_experiments::return_trials::{
    Method, PAPER_STARTS, TrialConfig, TrialSpec, run_trial_with,
};
use rtqmdp_filter::FilterKind;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `rtqmdp replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// An episode log (JSON, `docs/replay.md`) to replay. Without it, `--trial` runs one §3.4
    /// trial and replays that.
    pub log: Option<PathBuf>,
    /// The page to write (one self-contained HTML file).
    #[arg(long, default_value = "results/replay.html")]
    pub out: PathBuf,
    /// Run the §3.4 trial from the paper's start pose number START (0–9) instead of reading a log.
    #[arg(long, value_name = "START")]
    pub trial: Option<usize>,
    /// The trial's seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The trial's decision maker: a method of the registry (rtqmdp, exact, impl1, impl2).
    #[arg(long, default_value = "rtqmdp", value_parser = method)]
    pub method: Method,
    /// The trial's filter (a registered name: uniform, standard); default: the configuration's
    /// `world.filter.kind` (uniform).
    #[arg(long, value_parser = crate::localize::filter_kind)]
    pub filter: Option<FilterKind>,
    /// Particles of the trial's filter; default: the configuration's `world.filter.particles`
    /// (1000).
    #[arg(long)]
    pub particles: Option<usize>,
    /// The trial's cap in actions.
    #[arg(long, default_value_t = 360)]
    pub max_steps: usize,
    /// Particles kept per step in the page (every k-th of the belief).
    #[arg(long, default_value_t = 300)]
    pub keep_particles: usize,
    /// The return-to-goal solve folder the trial uses (solved there first when empty).
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// The return-to-goal configuration (defaults if absent).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Also write the trial's episode log here.
    #[arg(long)]
    pub log_out: Option<PathBuf>,
    /// What to do with a policy folder holding something else.
    #[command(flatten)]
    pub reuse: ReuseFlags,
}

/// Parses a decision method's name through the registry (clap names the flag in its error).
pub fn method(name: &str) -> Result<Method, String> {
    Method::named(name).map_err(|e| e.to_string())
}

/// `rtqmdp replay`.
pub fn run(args: ReplayArgs) -> Result<ExitCode> {
    let log = match (&args.log, args.trial) {
        (Some(_), Some(_)) => bail!("give either an episode log or --trial, not both"),
        (None, None) => bail!("give an episode log to replay, or --trial START to run one"),
        (Some(path), None) => {
            let text = crate::limits::read_input_file_sized(
                "episode log",
                path,
                rtqmdp_experiments::episode::MAX_LOG_BYTES as u64,
            )?;
            EpisodeLog::parse(&text, &path.display().to_string())
                .with_context(|| format!("episode log {}", path.display()))?
        }
        (None, Some(start)) => record_trial(&args, start)?,
    };
    let page = rtqmdp_experiments::replay::html(&log)?;
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    rtqmdp_policy::write_bytes_atomically(&args.out, page.as_bytes())?;
    eprintln!(
        "wrote {} ({} steps, {:.2} MB)",
        args.out.display(),
        log.steps.len(),
        page.len() as f64 / 1e6
    );
    Ok(ExitCode::SUCCESS)
}

fn record_trial(args: &ReplayArgs, start: usize) -> Result<EpisodeLog> {
    let Some(&pose) = PAPER_STARTS.get(start) else {
        bail!(
            "--trial: expected a start pose number 0 to {}, got {start}",
            PAPER_STARTS.len() - 1
        );
    };
    let max = rtqmdp_world::MAX_PARTICLES;
    if let Some(n) = args.particles {
        anyhow::ensure!(
            (1..=max).contains(&n),
            "--particles: expected 1 to {max}, got {n}"
        );
    }
    let reuse = Reuse {
        command: "replay",
        explicit: args.policy.is_some(),
        flags: args.reuse,
    };
    let dir = args
        .policy
        .clone()
        .unwrap_or_else(|| "results/return".into());
    let (task, reused) =
        ensure_policy::<rtqmdp_tasks::ReturnTask>(&dir, args.config.as_deref(), 0, &reuse)?;
    let ret = &task;
    let solved = Solved::from_file(ret, &reused.file)?;
    let settings = rtqmdp_filter::FilterParams::of(ret.world())?;
    let filter = match args.filter {
        Some(k) => k,
        None => FilterKind::named(settings.kind)?,
    };
    let particles = args.particles.unwrap_or(settings.particles);
    let spec = TrialSpec {
        method: args.method,
        filter,
        start_index: start,
        start: pose,
        seed: args.seed,
    };
    anyhow::ensure!(
        (1..=1_000_000).contains(&args.max_steps),
        "--max-steps: expected 1 to 1000000, got {}",
        args.max_steps
    );
    let cfg = TrialConfig {
        particles,
        max_steps: args.max_steps,
        ..TrialConfig::default()
    };
    let title = format!(
        "§3.4 trial: {} with {} MCL ({} particles), start {} ({}, {}, {}°), seed {}",
        args.method.as_str(),
        filter.name(),
        particles,
        start,
        pose.0,
        pose.1,
        pose.2,
        args.seed
    );
    let mut rec = EpisodeRecorder::new(ret.world(), title, args.keep_particles);
    let result = run_trial_with(solved, ret.world(), &spec, &cfg, &mut [&mut rec])?;
    eprintln!(
        "trial: {} after {:.1} s, {} collisions",
        if result.reached {
            "in the goal"
        } else {
            "not in the goal"
        },
        result.time_s,
        result.collisions
    );
    let log = rec.finish();
    if let Some(p) = &args.log_out {
        rtqmdp_policy::write_bytes_atomically(p, serde_json::to_string(&log)?.as_bytes())?;
    }
    Ok(log)
}
