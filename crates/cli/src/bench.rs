//! `rtqmdp bench ...`: benchmarks of the real code paths that print JSON.

use anyhow::Result;
use rtqmdp_mdp::synthetic::StencilGrid;
use rtqmdp_mdp::{Backup, ExplicitBackup, StopReason, SweepMode, ValueIteration};
use std::process::ExitCode;
use std::time::Instant;

/// Benchmarks.
#[derive(Debug, clap::Subcommand)]
pub enum BenchCommand {
    /// Value-iteration sweep throughput (state-action backups per second) and time to tolerance.
    Vi {
        /// Cells per axis of the synthetic 3-D grid for throughput (144 → 2.99 M states).
        #[arg(long, default_value_t = 144)]
        size: usize,
        /// Actions.
        #[arg(long, default_value_t = 40)]
        actions: usize,
        /// Sweeps timed per mode.
        #[arg(long, default_value_t = 5)]
        sweeps: usize,
        /// Cells per axis of the grid solved to tolerance in each mode (0 skips it).
        #[arg(long, default_value_t = 48)]
        solve_size: usize,
        /// Worker threads (0: one per core).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Also time the keeper's factorised sweep (builds the keeper task first).
        #[arg(long)]
        keeper: bool,
    },
    /// Map navigation (issue #15): sweep throughput (state-action backups per second) of the
    /// compiled stencil backup on a synthetic floor map of `--cells` × `--cells` cells and
    /// `--headings` headings, with the explicit backup on the same task as the same-run
    /// baseline; with `--solve`, a full solve to `--tolerance` with its time and peak memory.
    Navigate {
        /// Cells per side of the square map (170 → 1.04 M states with 36 headings; 500 → 9 M).
        #[arg(long, default_value_t = 170)]
        cells: usize,
        /// Heading cells.
        #[arg(long, default_value_t = 36)]
        headings: usize,
        /// Cell size \[m\].
        #[arg(long, default_value_t = 0.05)]
        resolution: f64,
        /// Sweeps timed (the median is reported).
        #[arg(long, default_value_t = 5)]
        sweeps: usize,
        /// Sweeps of the explicit backup timed as the baseline (0 skips it).
        #[arg(long, default_value_t = 2)]
        baseline_sweeps: usize,
        /// Also solve to the tolerance (in `--mode`; Gauss–Seidel with the default block of
        /// `solve`).
        #[arg(long)]
        solve: bool,
        /// Sweep mode of the solve (default: that of `solve navigate`, jacobi).
        #[arg(long, value_enum, default_value_t = crate::solve::ModeArg::default_for(crate::tasks::TaskName::Navigate))]
        mode: crate::solve::ModeArg,
        /// Tolerance of the solve (max change of a sweep).
        #[arg(long, default_value_t = 0.01)]
        tolerance: f32,
        /// Worker threads (0: one per core).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Decision time of real-time and exact Q_MDP on the keeper policy (one thread), and their
    /// agreement, as JSON.
    Decide {
        /// Print JSON (the only output format; accepted for compatibility).
        #[arg(long)]
        json: bool,
        /// A `solve keeper` output folder, verified and reused (never solved over without
        /// --force); without it the policy in results/keeper is used, solved there first when
        /// the folder is empty.
        #[arg(long)]
        policy: Option<std::path::PathBuf>,
        /// Particles N.
        #[arg(long, default_value_t = 1000)]
        particles: usize,
        /// Seed of the beliefs and decisions.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// What to do with a policy folder holding something else.
        #[command(flatten)]
        reuse: crate::solve::ReuseFlags,
    },
    /// The serving paths on any policy folder: opening for decisions, the Rust call, the
    /// server's work per request line and a round trip through `rtqmdp decide`, as JSON.
    Serve(crate::bench_serve::ServeBenchArgs),
    /// One lidar filter update (N particles, the used beams of one scan) on a map, both lidar
    /// kinds, replaying a recorded walk: the fastest round's median and the percentiles, as JSON.
    Lidar(crate::bench_lidar::LidarBenchArgs),
    /// Soak: consecutive filter + decision steps of the keeper's closed loop (simulator,
    /// uniform MCL, real-time Q_MDP), per window of steps the latency percentiles and the
    /// resident memory; prints the summary as JSON, writes soak.csv and soak.json.
    Soak {
        /// Steps (one decision and the filter updates of its 0.5 s action each).
        #[arg(long, default_value_t = 1_000_000)]
        steps: u64,
        /// Seed of the simulator, the filter, the episode starts and the decisions.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// A `solve keeper` output folder, verified and reused (never solved over without
        /// --force); without it the policy in results/keeper is used, solved there first when
        /// the folder is empty.
        #[arg(long)]
        policy: Option<std::path::PathBuf>,
        /// Output folder for soak.csv and soak.json (created if needed).
        #[arg(long, default_value = "results/soak")]
        out: std::path::PathBuf,
        /// Steps per window.
        #[arg(long, default_value_t = 10_000)]
        window: usize,
        /// Particles N.
        #[arg(long, default_value_t = 1000)]
        particles: usize,
        /// What to do with a policy folder holding something else.
        #[command(flatten)]
        reuse: crate::solve::ReuseFlags,
    },
    /// Error of the keeper's factorised P against a brute-force per-cell Monte Carlo estimate
    /// with joint noise, on a random sample of regular ball-visible cells.
    ModelError {
        /// A `solve keeper` output folder (its V* values the successors).
        #[arg(long, default_value = "results/keeper")]
        policy: std::path::PathBuf,
        /// The configuration the policy was solved with.
        #[arg(long)]
        config: Option<std::path::PathBuf>,
        /// Cells sampled.
        #[arg(long, default_value_t = 200)]
        cells: usize,
        /// Monte Carlo samples per (cell, action) for the brute-force estimate.
        #[arg(long, default_value_t = 4000)]
        samples: usize,
        /// Seed of the cell choice and the sampling.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Match throughput: `--minutes` simulated minutes of every match method (one seed each)
    /// on `--threads` threads, the real `rtqmdp match` code path; prints the wall time per
    /// method and in all as JSON.
    Match {
        /// Simulated minutes per method.
        #[arg(long, default_value_t = 20.0)]
        minutes: f64,
        /// The match seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// A `solve keeper` output folder (as for `bench decide`).
        #[arg(long)]
        policy: Option<std::path::PathBuf>,
        /// Particles N of the pose filter.
        #[arg(long, default_value_t = 1000)]
        particles: usize,
        /// Worker threads (0: one per core).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// What to do with a policy folder holding something else.
        #[command(flatten)]
        reuse: crate::solve::ReuseFlags,
    },
}

fn time_sweeps<B: Backup + ?Sized>(
    b: &B,
    mode: SweepMode,
    sweeps: usize,
    pool: &rayon::ThreadPool,
) -> (f64, f64) {
    let n = b.n_states();
    let mut v: Vec<f32> = (0..n)
        .map(|s| b.initial_value(s) - (s % 97) as f32 * 0.1)
        .collect();
    let mut v_next = v.clone();
    let mut policy = vec![0u8; n];
    let mut times = Vec::with_capacity(sweeps);
    for _ in 0..sweeps.max(1) {
        let t = Instant::now();
        pool.install(|| b.sweep(mode, &v, &mut v_next, &mut policy));
        times.push(t.elapsed().as_secs_f64());
        std::mem::swap(&mut v, &mut v_next);
    }
    let med = rtqmdp_experiments::stats::median(&mut times);
    (med, (n * b.n_actions()) as f64 / med)
}

/// Runs a benchmark and prints its JSON on standard output.
pub fn run(cmd: BenchCommand) -> Result<ExitCode> {
    match cmd {
        BenchCommand::Vi {
            size,
            actions,
            sweeps,
            solve_size,
            threads,
            keeper,
        } => vi(size, actions, sweeps, solve_size, threads, keeper),
        BenchCommand::Navigate {
            cells,
            headings,
            resolution,
            sweeps,
            baseline_sweeps,
            solve,
            mode,
            tolerance,
            threads,
        } => navigate(
            cells,
            headings,
            resolution,
            sweeps,
            baseline_sweeps,
            solve.then_some((tolerance, mode)),
            threads,
        ),
        BenchCommand::ModelError {
            policy,
            config,
            cells,
            samples,
            seed,
        } => model_error(&policy, config.as_deref(), cells, samples, seed),
        BenchCommand::Decide {
            json: _,
            policy,
            particles,
            seed,
            reuse,
        } => decide(policy, particles, seed, reuse),
        BenchCommand::Serve(args) => crate::bench_serve::run(args),
        BenchCommand::Lidar(args) => crate::bench_lidar::run(args),
        BenchCommand::Soak {
            steps,
            seed,
            policy,
            out,
            window,
            particles,
            reuse,
        } => soak(steps, seed, policy, &out, window, particles, reuse),
        BenchCommand::Match {
            minutes,
            seed,
            policy,
            particles,
            threads,
            reuse,
        } => match_bench(minutes, seed, policy, particles, threads, reuse),
    }
}

/// A synthetic floor of `cells × cells`: outer walls, walls every 2.5 m with 1 m doorways,
/// and a pillar in every room; the goal at the room centre nearest the map's centre \[m\].
fn synthetic_floor(cells: usize, res: f64) -> (rtqmdp_map::OccupancyMap, [f64; 3]) {
    use rtqmdp_map::Occupancy;
    let room = ((2.5 / res).round() as usize).max(8);
    let door = (room * 2 / 5).max(2);
    let map = rtqmdp_map::OccupancyMap::from_fn(cells, cells, res, [0.0, 0.0], |ix, iy| {
        let wall = |i: usize, j: usize| {
            i.is_multiple_of(room) && {
                let k = j % room;
                !(k >= (room - door) / 2 && k < (room + door) / 2)
            }
        };
        let (px, py) = (ix % room, iy % room);
        let pillar =
            (room / 5..room / 5 + 3).contains(&px) && (room / 5..room / 5 + 3).contains(&py);
        if ix == 0
            || iy == 0
            || ix == cells - 1
            || iy == cells - 1
            || wall(ix, iy)
            || wall(iy, ix)
            || pillar
        {
            Occupancy::Occupied
        } else {
            Occupancy::Free
        }
    });
    let centre =
        |c: usize| ((c / 2) / room * room + room / 2).min(cells - 2) as f64 * res + res / 2.0;
    (map, [centre(cells), centre(cells), 0.0])
}

/// `bench navigate`.
fn navigate(
    cells: usize,
    headings: usize,
    resolution: f64,
    sweeps: usize,
    baseline_sweeps: usize,
    solve: Option<(f32, crate::solve::ModeArg)>,
    threads: usize,
) -> Result<ExitCode> {
    use anyhow::Context;
    crate::limits::check_threads("--threads", threads)?;
    if !(16..=4096).contains(&cells) {
        anyhow::bail!("--cells: expected 16..=4096, got {cells}");
    }
    let t0 = Instant::now();
    let (map, goal) = synthetic_floor(cells, resolution);
    let config = rtqmdp_tasks::NavigateConfig {
        goal: Some(goal),
        heading_cells: headings,
        ..Default::default()
    };
    let task = rtqmdp_tasks::NavigateTask::with_map(config, map).context("the synthetic map")?;
    let build_s = t0.elapsed().as_secs_f64();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let mode = SweepMode::BlockGaussSeidel {
        block: crate::solve::DEFAULT_BLOCK,
    };
    let b = task.backup();
    let n = b.n_states();
    let (sweep_s, rate) = time_sweeps(b, mode, sweeps, &pool);
    let (jacobi_s, jacobi_rate) = time_sweeps(b, SweepMode::Jacobi, sweeps, &pool);
    let baseline = if baseline_sweeps > 0 {
        let e = ExplicitBackup::new(&task)?;
        let (s, r) = time_sweeps(&e, mode, baseline_sweeps, &pool);
        serde_json::json!({"backup": "explicit", "sweep_s": s, "backups_per_s": r, "sweeps": baseline_sweeps})
    } else {
        serde_json::Value::Null
    };
    let solved = match solve {
        Some((tol, solve_mode)) => {
            let solve_mode = match solve_mode {
                crate::solve::ModeArg::Jacobi => SweepMode::Jacobi,
                crate::solve::ModeArg::GaussSeidel => mode,
            };
            let sol = ValueIteration::default()
                .tolerance(tol)
                .threads(threads)
                .mode(solve_mode)
                .solve(b)?;
            serde_json::json!({
                "mode": sol.mode,
                "tolerance": tol,
                "sweeps": sol.sweeps,
                "stop_reason": sol.stop_reason.to_string(),
                "seconds": sol.seconds,
                "build_plus_solve_s": build_s + sol.seconds,
                "converged": sol.stop_reason == StopReason::Converged,
            })
        }
        None => serde_json::Value::Null,
    };
    let report = serde_json::json!({
        "map_cells": [cells, cells],
        "resolution_m": resolution,
        "headings": headings,
        "states": n,
        "actions": b.n_actions(),
        "threads": pool.current_num_threads(),
        "build_s": build_s,
        "stencil": {
            "gauss_seidel_block": crate::solve::DEFAULT_BLOCK,
            "mean_stencil_entries": b.mean_stencil_len(),
            "sweep_s": sweep_s,
            "backups_per_s": rate,
            "jacobi_sweep_s": jacobi_s,
            "jacobi_backups_per_s": jacobi_rate,
            "sweeps": sweeps,
        },
        "baseline": baseline,
        "solve": solved,
        "peak_rss_mib": rtqmdp_experiments::soak::proc_status_mib("VmHWM"),
        "load": loadavg(),
    });
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(ExitCode::SUCCESS)
}

/// `bench match`: every method's match of `minutes`, in parallel, timed.
fn match_bench(
    minutes: f64,
    seed: u64,
    policy: Option<std::path::PathBuf>,
    particles: usize,
    threads: usize,
    reuse: crate::solve::ReuseFlags,
) -> Result<ExitCode> {
    use rtqmdp_experiments::keeper_match::{self, MatchMethod};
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
    let crate::tasks::Task::Keeper(keeper) = &p.task else {
        unreachable!("asked for the keeper")
    };
    let solved = rtqmdp_decide::Solved::from_file(keeper.as_ref(), &p.reused.file)?;
    let t0 = Instant::now();
    let results = p.pool.install(|| {
        keeper_match::run_all(
            solved,
            keeper.world(),
            &MatchMethod::ALL,
            &[seed],
            &p.cfg,
            &|| {},
        )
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
        "methods": MatchMethod::ALL.len(),
        "particles": particles,
        "threads": p.pool.current_num_threads(),
        "wall_s": wall_s,
        "simulated_s_per_wall_s": MatchMethod::ALL.len() as f64 * minutes * 60.0 / wall_s,
        "per_method": per_method,
        "load": loadavg(),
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
) -> Result<(crate::tasks::Task, rtqmdp_policy::Reused)> {
    keeper_policy_with(policy, None, 0, command, flags)
}

/// [`keeper_policy`] with a configuration file and the solver's threads (for `match`).
pub(crate) fn keeper_policy_with(
    policy: Option<std::path::PathBuf>,
    config: Option<&std::path::Path>,
    threads: usize,
    command: &'static str,
    flags: crate::solve::ReuseFlags,
) -> Result<(crate::tasks::Task, rtqmdp_policy::Reused)> {
    let explicit = policy.is_some();
    let dir = policy.unwrap_or_else(|| "results/keeper".into());
    let reuse = crate::solve::Reuse {
        command,
        explicit,
        flags,
    };
    crate::solve::ensure_policy_reused(
        crate::tasks::TaskName::Keeper,
        &dir,
        config,
        threads,
        &reuse,
    )
}

/// `particles`, checked: at least 1, at most the filter's cap.
pub(crate) fn check_particles(particles: usize) -> Result<()> {
    let max = rtqmdp_world::MAX_PARTICLES;
    anyhow::ensure!(
        (1..=max).contains(&particles),
        "--particles: expected 1 to {max}, got {particles}"
    );
    Ok(())
}

/// `report` as pretty JSON; with a `policy_warning` field when the policy did not converge
/// (otherwise exactly the report's own serialisation).
fn with_policy_warning<T: serde::Serialize>(
    report: &T,
    reused: &rtqmdp_policy::Reused,
) -> Result<String> {
    let Some(w) = reused.unconverged_warning() else {
        return Ok(serde_json::to_string_pretty(report)?);
    };
    let mut v = serde_json::to_value(report)?;
    if let Some(map) = v.as_object_mut() {
        map.insert("policy_warning".into(), w.into());
    }
    Ok(serde_json::to_string_pretty(&v)?)
}

#[allow(clippy::too_many_arguments)]
fn soak(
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
    check_particles(particles)?;
    let (task, reused) = keeper_policy(policy, "bench soak", flags)?;
    let crate::tasks::Task::Keeper(keeper) = &task else {
        unreachable!("asked for the keeper")
    };
    let solved = rtqmdp_decide::Solved::from_file(keeper.as_ref(), &reused.file)?;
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
        loadavg()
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
    let csv = soak::to_csv(&report);
    rtqmdp_policy::write_atomically(&out.join("soak.csv"), |w| w.write_all(csv.as_bytes()))?;
    let json = with_policy_warning(&report, &reused)?;
    rtqmdp_policy::write_atomically(&out.join("soak.json"), |w| w.write_all(json.as_bytes()))?;
    eprintln!(
        "wrote {} and {}; load {}",
        out.join("soak.csv").display(),
        out.join("soak.json").display(),
        loadavg()
    );
    println!("{}", with_policy_warning(&report.summary, &reused)?);
    Ok(ExitCode::SUCCESS)
}

/// `/proc/loadavg` without the process counts, or "unknown".
pub(crate) fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

fn decide(
    policy: Option<std::path::PathBuf>,
    particles: usize,
    seed: u64,
    flags: crate::solve::ReuseFlags,
) -> Result<ExitCode> {
    check_particles(particles)?;
    let (task, reused) = keeper_policy(policy, "bench decide", flags)?;
    let crate::tasks::Task::Keeper(keeper) = &task else {
        unreachable!("asked for the keeper")
    };
    let solved = rtqmdp_decide::Solved::from_file(keeper.as_ref(), &reused.file)?;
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

fn model_error(
    dir: &std::path::Path,
    config: Option<&std::path::Path>,
    cells: usize,
    samples: usize,
    seed: u64,
) -> Result<ExitCode> {
    use anyhow::Context;
    let cfg = match crate::tasks::load_config(crate::tasks::TaskName::Keeper, config)? {
        crate::tasks::TaskConfig::Keeper(c) => c,
        _ => unreachable!("asked for the keeper"),
    };
    let task = rtqmdp_tasks::KeeperTask::new(*cfg)?;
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

fn vi(
    size: usize,
    actions: usize,
    sweeps: usize,
    solve_size: usize,
    threads: usize,
    keeper: bool,
) -> Result<ExitCode> {
    crate::limits::check_threads("--threads", threads)?;
    for (flag, cells, depth) in [
        ("--size", size, size),
        ("--solve-size", solve_size, solve_size.min(36)),
    ] {
        let states = (cells as u64)
            .checked_mul(cells as u64)
            .and_then(|n| n.checked_mul(depth as u64))
            .unwrap_or(u64::MAX);
        crate::limits::check_memory(
            &format!("{flag} {cells}: {states} states of {actions} actions"),
            states.saturating_mul(16 + 8 * actions as u64),
        )?;
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let modes = [
        ("jacobi", SweepMode::Jacobi),
        (
            "block_gauss_seidel",
            SweepMode::BlockGaussSeidel { block: 8192 },
        ),
    ];
    eprintln!("building a synthetic {size}^3 grid with {actions} actions ...");
    let model = StencilGrid::new(size, size, size, actions);
    let backup = ExplicitBackup::new(&model)?;
    let mut throughput = serde_json::Map::new();
    for (name, mode) in modes {
        eprintln!("timing {sweeps} {name} sweeps ...");
        let (med, rate) = time_sweeps(&backup, mode, sweeps, &pool);
        throughput.insert(
            name.into(),
            serde_json::json!({"median_sweep_s": med, "backups_per_s": rate}),
        );
    }
    let mut to_tolerance = serde_json::Map::new();
    if solve_size > 0 {
        let small = StencilGrid::new(solve_size, solve_size, solve_size.min(36), actions);
        let b = ExplicitBackup::new(&small)?;
        for (name, mode) in modes {
            eprintln!("solving the {solve_size}-cell grid to tolerance 0.01 with {name} ...");
            let s = ValueIteration::default()
                .threads(threads)
                .mode(mode)
                .solve(&b)?;
            to_tolerance.insert(
                name.into(),
                serde_json::json!({"states": b.n_states(), "sweeps": s.sweeps, "seconds": s.seconds, "converged": s.stop_reason == StopReason::Converged}),
            );
        }
    }
    let mut out = serde_json::json!({
        "benchmark": "vi",
        "threads": pool.current_num_threads(),
        "synthetic": {"states": backup.n_states(), "actions": actions, "successors_per_backup": 5, "throughput": throughput},
        "time_to_tolerance": to_tolerance,
    });
    if keeper {
        eprintln!("building the keeper task ...");
        let t = Instant::now();
        let task = rtqmdp_tasks::KeeperTask::new(Default::default())?;
        let build_s = t.elapsed().as_secs_f64();
        let mut k = serde_json::Map::new();
        k.insert("build_seconds".into(), build_s.into());
        k.insert("states".into(), task.n_states().into());
        for (name, mode) in modes {
            eprintln!("timing {sweeps} keeper {name} sweeps ...");
            let (med, rate) = time_sweeps(&task, mode, sweeps, &pool);
            k.insert(
                name.into(),
                serde_json::json!({"median_sweep_s": med, "backups_per_s": rate}),
            );
        }
        out["keeper"] = k.into();
    }
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(ExitCode::SUCCESS)
}
