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
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

fn time_sweeps<B: Backup + ?Sized>(b: &B, mode: SweepMode, sweeps: usize, pool: &rayon::ThreadPool) -> (f64, f64) {
    let n = b.n_states();
    let mut v: Vec<f32> = (0..n).map(|s| b.initial_value(s) - (s % 97) as f32 * 0.1).collect();
    let mut v_next = v.clone();
    let mut policy = vec![0u8; n];
    let mut times = Vec::with_capacity(sweeps);
    for _ in 0..sweeps.max(1) {
        let t = Instant::now();
        pool.install(|| b.sweep(mode, &v, &mut v_next, &mut policy));
        times.push(t.elapsed().as_secs_f64());
        std::mem::swap(&mut v, &mut v_next);
    }
    let med = median(times);
    (med, (n * b.n_actions()) as f64 / med)
}

/// Runs a benchmark and prints its JSON on standard output.
pub fn run(cmd: BenchCommand) -> Result<ExitCode> {
    let BenchCommand::Vi { size, actions, sweeps, solve_size, threads, keeper } = cmd;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let modes = [("jacobi", SweepMode::Jacobi), ("block_gauss_seidel", SweepMode::BlockGaussSeidel { block: 8192 })];
    eprintln!("building a synthetic {size}^3 grid with {actions} actions ...");
    let model = StencilGrid::new(size, size, size, actions);
    let backup = ExplicitBackup::new(&model)?;
    let mut throughput = serde_json::Map::new();
    for (name, mode) in modes {
        eprintln!("timing {sweeps} {name} sweeps ...");
        let (med, rate) = time_sweeps(&backup, mode, sweeps, &pool);
        throughput.insert(name.into(), serde_json::json!({"median_sweep_s": med, "backups_per_s": rate}));
    }
    let mut to_tolerance = serde_json::Map::new();
    if solve_size > 0 {
        let small = StencilGrid::new(solve_size, solve_size, solve_size.min(36), actions);
        let b = ExplicitBackup::new(&small)?;
        for (name, mode) in modes {
            eprintln!("solving the {solve_size}-cell grid to tolerance 0.01 with {name} ...");
            let s = ValueIteration::default().threads(threads).mode(mode).solve(&b)?;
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
            k.insert(name.into(), serde_json::json!({"median_sweep_s": med, "backups_per_s": rate}));
        }
        out["keeper"] = k.into();
    }
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(ExitCode::SUCCESS)
}
