//! `rtqmdp bench decide | soak | model-error | match`: the benchmarks on the keeper's policy
//! (the protocols live in `rtqmdp_experiments`; this file opens the policy, shows progress and
//! prints).

use anyhow::Result;
use rtqmdp_experiments::sweep_bench::with_policy_warning as annotated;
use std::process::ExitCode;
use std::time::Instant;

/// `report` as pretty JSON, with the policy's warning when it did not converge.
fn with_policy_warning<T: serde::Serialize>(
    report: &T,
    reused: &rtqmdp_policy::Reused,
) -> Result<String> {
    Ok(annotated(report, reused.unconverged_warning())?)
}

/// `bench match`: every method's match of `minutes`, in parallel, timed.
pub(crate) fn match_bench(
    minutes: f64,
    seed: u64,
    policy: Option<std::path::PathBuf>,
    particles: usize,
    methods: &[rtqmdp_experiments::keeper_match::MatchMethod],
    threads: usize,
    reuse: crate::solve::ReuseFlags,
) -> Result<ExitCode> {
    use rtqmdp_experiments::keeper_match;
    let p = crate::matchcmd::prepare(
        minutes,
        Some(particles),
        Some(rtqmdp_filter::FilterKind::UNIFORM),
        policy,
        None,
        threads,
        "bench match",
        reuse,
    )?;
    let keeper = &p.task;
    let solved = rtqmdp_decide::Solved::from_file(keeper, &p.reused.file)?;
    let t0 = Instant::now();
    let results = p.pool.install(|| {
        keeper_match::run_all(solved, keeper.world(), methods, &[seed], &p.cfg, &|| {})
    })?;
    let wall_s = t0.elapsed().as_secs_f64();
    let per_method: Vec<serde_json::Value> = results
        .iter()
        .map(|r| {
            serde_json::json!({
                "method": r.method.as_str(),
                "simulated_minutes": r.minutes,
                "wall_s": r.wall_s,
                "goals": r.goals,
                "shots": r.shots,
            })
        })
        .collect();
    let report = serde_json::json!({
        "minutes_per_method": minutes,
        "methods": methods.len(),
        "particles": particles,
        "threads": p.pool.current_num_threads(),
        "wall_s": wall_s,
        "simulated_s_per_wall_s": methods.len() as f64 * minutes * 60.0 / wall_s,
        "per_method": per_method,
        "load": rtqmdp_mdp::limits::loadavg(),
    });
    println!("{}", with_policy_warning(&report, &p.reused)?);
    Ok(ExitCode::SUCCESS)
}

/// The keeper policy of `bench decide` / `bench soak`: `--policy DIR` (explicit) or
/// `results/keeper`, checked and reused or solved (see `ensure_policy`).
fn keeper_policy(
    policy: Option<std::path::PathBuf>,
    command: &'static str,
    flags: crate::solve::ReuseFlags,
) -> Result<(rtqmdp_tasks::KeeperTask, rtqmdp_policy::Reused)> {
    crate::solve::keeper_policy(policy, None, 0, command, flags)
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn soak(
    steps: u64,
    seed: u64,
    policy: Option<std::path::PathBuf>,
    out: &std::path::Path,
    window: usize,
    particles: usize,
    flags: crate::solve::ReuseFlags,
) -> Result<ExitCode> {
    use anyhow::Context;
    use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
    use rtqmdp_experiments::soak::{self, SoakConfig, SoakEvent};
    use std::io::IsTerminal;
    anyhow::ensure!(steps > 0, "--steps: expected at least 1, got 0");
    anyhow::ensure!(window > 0, "--window: expected at least 1, got 0");
    crate::limits::check_particles(particles)?;
    let (task, reused) = keeper_policy(policy, "bench soak", flags)?;
    let keeper = &task;
    let solved = rtqmdp_decide::Solved::from_file(keeper, &reused.file)?;
    // fail before the run, not after it
    std::fs::create_dir_all(out)
        .with_context(|| format!("creating output folder {}", out.display()))?;
    let cfg = SoakConfig {
        steps,
        seed,
        particles,
        window,
        ..SoakConfig::default()
    };
    let terminal = std::io::stderr().is_terminal();
    let bar = ProgressBar::new(steps);
    if !terminal {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix:>6} [{bar:40}] {pos}/{len} ({elapsed_precise}, eta {eta}) {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix("soak");
    eprintln!(
        "soak: {steps} steps, {particles} particles, windows of {window} steps, seed {seed}; load {}",
        rtqmdp_mdp::limits::loadavg()
    );
    let report = soak::run(solved, &cfg, &mut |e| match e {
        SoakEvent::Step { step, .. } => {
            if (step + 1) % 1000 == 0 {
                bar.set_position(step + 1);
            }
        }
        SoakEvent::Window(w) => {
            let line = format!(
                "steps {:>8}..{:<8} filter p50 {:7.1} p99 {:7.1} us  decision p50 {:7.1} p99 {:7.1} us  rss {:6.1} MiB  resets {:4}  load {:.2}  waited {:6.0} ms, {} preemptions",
                w.first_step,
                w.end_step,
                w.filter.p50_us,
                w.filter.p99_us,
                w.decision.p50_us,
                w.decision.p99_us,
                w.rss_mib.unwrap_or(f64::NAN),
                w.filter_resets,
                w.load1.unwrap_or(f64::NAN),
                w.runqueue_wait_ms.unwrap_or(f64::NAN),
                w.preemptions
                    .map_or_else(|| "?".to_string(), |p| p.to_string())
            );
            if terminal {
                bar.println(line)
            } else {
                eprintln!("{line}")
            }
        }
    })?;
    bar.finish_and_clear();
    let [csv, json] = soak::write(out, &report, reused.unconverged_warning())?;
    eprintln!(
        "wrote {} and {}; load {}",
        csv.display(),
        json.display(),
        rtqmdp_mdp::limits::loadavg()
    );
    println!("{}", with_policy_warning(&report.summary, &reused)?);
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn decide(
    policy: Option<std::path::PathBuf>,
    particles: usize,
    seed: u64,
    flags: crate::solve::ReuseFlags,
) -> Result<ExitCode> {
    crate::limits::check_particles(particles)?;
    let (task, reused) = keeper_policy(policy, "bench decide", flags)?;
    let keeper = &task;
    let solved = rtqmdp_decide::Solved::from_file(keeper, &reused.file)?;
    eprintln!("timing decisions on one thread ...");
    let opts = rtqmdp_experiments::decide_bench::BenchOptions {
        particles,
        seed,
        ..Default::default()
    };
    let report = rtqmdp_experiments::decide_bench::bench_decide(solved, &opts)?;
    println!("{}", with_policy_warning(&report, &reused)?);
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn model_error(
    dir: &std::path::Path,
    config: Option<&std::path::Path>,
    cells: usize,
    samples: usize,
    seed: u64,
) -> Result<ExitCode> {
    use anyhow::Context;
    let cfg = crate::tasks::load_config::<rtqmdp_tasks::KeeperTask>(config)?;
    let task = rtqmdp_tasks::KeeperTask::new(cfg)?;
    let folder = rtqmdp_policy::SolveFolder::new(dir);
    let manifest = folder
        .verify()
        .with_context(|| format!("run `rtqmdp solve keeper --out {}` first", dir.display()))?;
    if !manifest.converged() {
        eprintln!(
            "warning: {} holds {}: not converged",
            dir.display(),
            manifest.describe()
        );
    }
    let file =
        rtqmdp_policy::PolicyFile::open_for(&folder.policy_path(), "keeper", task.config_hash())
            .with_context(|| format!("run `rtqmdp solve keeper --out {}` first", dir.display()))?;
    let report =
        rtqmdp_experiments::model_error::measure(&task, file.values(), cells, samples, seed);
    let out = serde_json::to_value(&report)?;
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(ExitCode::SUCCESS)
}
