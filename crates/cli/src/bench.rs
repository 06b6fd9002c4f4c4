//! `rtqmdp bench ...`: benchmarks of the real code paths that print JSON.

use anyhow::Result;
use rtqmdp_experiments::sweep_bench::{self, NavigateBench, ViBench};
use std::process::ExitCode;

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
        #[arg(long, value_enum, default_value_t = crate::solve::ModeArg::Jacobi)]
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
        /// Keepers, comma-separated: decision methods of the registry (rtqmdp, exact,
        /// impl1, impl2) and the match's extras (oracle, no_keeper).
        #[arg(long, value_delimiter = ',', value_parser = crate::matchcmd::method, default_value = "rtqmdp,impl1,impl2,oracle,no_keeper")]
        methods: Vec<rtqmdp_experiments::keeper_match::MatchMethod>,
        /// Worker threads (0: one per core).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// What to do with a policy folder holding something else.
        #[command(flatten)]
        reuse: crate::solve::ReuseFlags,
    },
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
        } => vi(&ViBench {
            size,
            actions,
            sweeps,
            solve_size,
            threads,
            keeper,
        }),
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
        } => navigate(&NavigateBench {
            cells,
            headings,
            resolution,
            sweeps,
            baseline_sweeps,
            solve: solve.then_some((
                tolerance,
                mode.sweep_mode(rtqmdp_serve::solve::DEFAULT_BLOCK),
            )),
            threads,
        }),
        BenchCommand::ModelError {
            policy,
            config,
            cells,
            samples,
            seed,
        } => crate::bench_keeper::model_error(&policy, config.as_deref(), cells, samples, seed),
        BenchCommand::Decide {
            json: _,
            policy,
            particles,
            seed,
            reuse,
        } => crate::bench_keeper::decide(policy, particles, seed, reuse),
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
        } => crate::bench_keeper::soak(steps, seed, policy, &out, window, particles, reuse),
        BenchCommand::Match {
            minutes,
            seed,
            policy,
            particles,
            methods,
            threads,
            reuse,
        } => crate::bench_keeper::match_bench(
            minutes, seed, policy, particles, &methods, threads, reuse,
        ),
    }
}

/// `bench navigate`.
fn navigate(o: &NavigateBench) -> Result<ExitCode> {
    crate::limits::check_threads("--threads", o.threads)?;
    if !(16..=4096).contains(&o.cells) {
        anyhow::bail!("--cells: expected 16..=4096, got {}", o.cells);
    }
    let report = sweep_bench::bench_navigate(o)?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(ExitCode::SUCCESS)
}

/// `bench vi`.
fn vi(o: &ViBench) -> Result<ExitCode> {
    crate::limits::check_threads("--threads", o.threads)?;
    for (flag, cells, depth) in [
        ("--size", o.size, o.size),
        ("--solve-size", o.solve_size, o.solve_size.min(36)),
    ] {
        let states = (cells as u64)
            .checked_mul(cells as u64)
            .and_then(|n| n.checked_mul(depth as u64))
            .unwrap_or(u64::MAX);
        crate::limits::check_memory(
            &format!("{flag} {cells}: {states} states of {} actions", o.actions),
            states.saturating_mul(16 + 8 * o.actions as u64),
        )?;
    }
    let report = sweep_bench::bench_vi(o, &mut |l| eprintln!("{l}"))?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(ExitCode::SUCCESS)
}
