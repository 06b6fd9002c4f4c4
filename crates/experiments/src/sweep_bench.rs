//! The value-iteration benchmarks (`rtqmdp bench vi`, `rtqmdp bench navigate`): sweep
//! throughput of the real backups (state-action backups per second, the median of timed
//! sweeps) and time to tolerance, as JSON reports.

use crate::ExperimentError;
use rtqmdp_mdp::synthetic::StencilGrid;
use rtqmdp_mdp::{Backup, ExplicitBackup, StopReason, SweepMode, ValueIteration};
use std::time::Instant;

type Result<T> = std::result::Result<T, ExperimentError>;

/// The median time of `sweeps` sweeps of `b` in `mode` on `pool` \[s\], and the state-action
/// backups per second it gives.
pub fn time_sweeps<B: Backup + ?Sized>(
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
    let med = crate::stats::median(&mut times);
    // per grid state, out-of-domain states included (a compact backup skips them), so that
    // the rate compares with a dense backup's
    (med, (b.dense_states() * b.n_actions()) as f64 / med)
}

fn pool(threads: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| ExperimentError::Invalid {
            field: "threads",
            expected: "a thread pool the system can start",
            got: e.to_string(),
        })
}

/// What `bench vi` measures (with the `clap` feature, the flags of `rtqmdp bench vi`).
#[derive(Debug, Clone, Copy)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct ViBench {
    /// Cells per axis of the synthetic 3-D grid for throughput (144 → 2.99 M states).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 144))]
    pub size: usize,
    /// Actions.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 40))]
    pub actions: usize,
    /// Sweeps timed per mode.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 5))]
    pub sweeps: usize,
    /// Cells per axis of the grid solved to tolerance in each mode (0 skips it).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 48))]
    pub solve_size: usize,
    /// Worker threads (0: one per core).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0))]
    pub threads: usize,
    /// Also time the keeper's factorised sweep (builds the keeper task first).
    #[cfg_attr(feature = "clap", arg(long))]
    pub keeper: bool,
}

impl ViBench {
    /// Checks the threads and that the grids fit in memory (`--size`, `--solve-size`).
    pub fn check(&self) -> Result<()> {
        rtqmdp_mdp::limits::check_threads("--threads", self.threads)?;
        for (flag, cells, depth) in [
            ("--size", self.size, self.size),
            ("--solve-size", self.solve_size, self.solve_size.min(36)),
        ] {
            let states = (cells as u64)
                .checked_mul(cells as u64)
                .and_then(|n| n.checked_mul(depth as u64))
                .unwrap_or(u64::MAX);
            rtqmdp_mdp::limits::check_memory(
                flag,
                &format!(
                    "{cells} cells per axis: {states} states of {} actions",
                    self.actions
                ),
                states.saturating_mul(16 + 8 * self.actions as u64),
            )?;
        }
        Ok(())
    }
}

/// `bench vi`: explicit-backup sweeps of a synthetic grid in Jacobi and block Gauss–Seidel
/// mode, a smaller grid solved to tolerance in each, and optionally the keeper's sweep;
/// `note` receives progress lines.
pub fn bench_vi(o: &ViBench, note: &mut dyn FnMut(&str)) -> Result<serde_json::Value> {
    o.check()?;
    let pool = pool(o.threads)?;
    let modes = [
        ("jacobi", SweepMode::Jacobi),
        (
            "block_gauss_seidel",
            SweepMode::BlockGaussSeidel { block: 8192 },
        ),
    ];
    let (size, actions, sweeps) = (o.size, o.actions, o.sweeps);
    note(&format!(
        "building a synthetic {size}^3 grid with {actions} actions ..."
    ));
    let model = StencilGrid::new(size, size, size, actions);
    let backup = ExplicitBackup::new(&model)?;
    let mut throughput = serde_json::Map::new();
    for (name, mode) in modes {
        note(&format!("timing {sweeps} {name} sweeps ..."));
        let (med, rate) = time_sweeps(&backup, mode, sweeps, &pool);
        throughput.insert(
            name.into(),
            serde_json::json!({"median_sweep_s": med, "backups_per_s": rate}),
        );
    }
    let mut to_tolerance = serde_json::Map::new();
    if o.solve_size > 0 {
        let s = o.solve_size;
        let small = StencilGrid::new(s, s, s.min(36), actions);
        let b = ExplicitBackup::new(&small)?;
        for (name, mode) in modes {
            note(&format!(
                "solving the {s}-cell grid to tolerance 0.01 with {name} ..."
            ));
            let sol = ValueIteration::default()
                .threads(o.threads)
                .mode(mode)
                .solve(&b)?;
            to_tolerance.insert(
                name.into(),
                serde_json::json!({"states": b.n_states(), "sweeps": sol.sweeps, "seconds": sol.seconds, "converged": sol.stop_reason == StopReason::Converged}),
            );
        }
    }
    let mut out = serde_json::json!({
        "benchmark": "vi",
        "threads": pool.current_num_threads(),
        "synthetic": {"states": backup.n_states(), "actions": actions, "successors_per_backup": 5, "throughput": throughput},
        "time_to_tolerance": to_tolerance,
    });
    if o.keeper {
        note("building the keeper task ...");
        let t = Instant::now();
        let task = rtqmdp_tasks::KeeperTask::new(Default::default())?;
        let build_s = t.elapsed().as_secs_f64();
        let mut k = serde_json::Map::new();
        k.insert("build_seconds".into(), build_s.into());
        k.insert("states".into(), task.n_states().into());
        for (name, mode) in modes {
            note(&format!("timing {sweeps} keeper {name} sweeps ..."));
            let (med, rate) = time_sweeps(&task, mode, sweeps, &pool);
            k.insert(
                name.into(),
                serde_json::json!({"median_sweep_s": med, "backups_per_s": rate}),
            );
        }
        out["keeper"] = k.into();
    }
    Ok(out)
}

/// What `bench navigate` measures (with the `clap` feature, the flags of `rtqmdp bench
/// navigate`).
#[derive(Debug, Clone, Copy)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct NavigateBench {
    /// Cells per side of the square map (170 → 1.04 M states with 36 headings; 500 → 9 M).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 170))]
    pub cells: usize,
    /// Heading cells.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 36))]
    pub headings: usize,
    /// Cell size \[m\].
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.05))]
    pub resolution: f64,
    /// Sweeps timed (the median is reported).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 5))]
    pub sweeps: usize,
    /// Sweeps of the explicit backup timed as the baseline (0 skips it).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 2))]
    pub baseline_sweeps: usize,
    /// Also solve to the tolerance, in `--mode`.
    #[cfg_attr(feature = "clap", arg(long))]
    pub solve: bool,
    /// Sweep mode of the solve: jacobi (that of `solve navigate`, the default) or gauss-seidel
    /// (with the default block of `solve`).
    #[cfg_attr(feature = "clap", arg(long, default_value = "jacobi", value_parser = rtqmdp_serve::solve::parse_sweep_mode))]
    pub mode: SweepMode,
    /// Tolerance of the solve (max change of a sweep).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.01))]
    pub tolerance: f32,
    /// Worker threads (0: one per core).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0))]
    pub threads: usize,
}

/// `bench navigate`: the compiled stencil backup of the navigation task on the synthetic floor
/// ([`rtqmdp_map::OccupancyMap::synthetic_floor`]) timed in block Gauss–Seidel and Jacobi
/// mode, the explicit backup on the same task as the same-run baseline, and optionally a full
/// solve with its time.
pub fn bench_navigate(o: &NavigateBench) -> Result<serde_json::Value> {
    rtqmdp_mdp::limits::check_threads("--threads", o.threads)?;
    if !(16..=4096).contains(&o.cells) {
        return Err(ExperimentError::Invalid {
            field: "cells",
            expected: "16..=4096",
            got: o.cells.to_string(),
        });
    }
    let t0 = Instant::now();
    let (map, goal) = rtqmdp_map::OccupancyMap::synthetic_floor(o.cells, o.resolution);
    let config = rtqmdp_tasks::NavigateConfig {
        goal: Some(goal),
        heading_cells: o.headings,
        ..Default::default()
    };
    let task = rtqmdp_tasks::NavigateTask::with_map(config, map)?;
    let build_s = t0.elapsed().as_secs_f64();
    let pool = pool(o.threads)?;
    let block = rtqmdp_serve::solve::DEFAULT_BLOCK;
    let mode = SweepMode::BlockGaussSeidel { block };
    let b = task.backup()?;
    let n = b.dense_states();
    let (sweep_s, rate) = time_sweeps(b, mode, o.sweeps, &pool);
    let (jacobi_s, jacobi_rate) = time_sweeps(b, SweepMode::Jacobi, o.sweeps, &pool);
    let baseline = if o.baseline_sweeps > 0 {
        let e = ExplicitBackup::new(&task)?;
        let (s, r) = time_sweeps(&e, mode, o.baseline_sweeps, &pool);
        serde_json::json!({"backup": "explicit", "sweep_s": s, "backups_per_s": r, "sweeps": o.baseline_sweeps})
    } else {
        serde_json::Value::Null
    };
    let solved = match o.solve.then_some((o.tolerance, o.mode)) {
        Some((tol, solve_mode)) => {
            let sol = ValueIteration::default()
                .tolerance(tol)
                .threads(o.threads)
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
    Ok(serde_json::json!({
        "map_cells": [o.cells, o.cells],
        "resolution_m": o.resolution,
        "headings": o.headings,
        "states": n,
        "swept_states": b.n_states(),
        "jacobi_layout_mib": b.jacobi_layout().1 as f64 / (1 << 20) as f64,
        "actions": b.n_actions(),
        "threads": pool.current_num_threads(),
        "build_s": build_s,
        "stencil": {
            "gauss_seidel_block": block,
            "mean_stencil_entries": b.mean_stencil_len(),
            "sweep_s": sweep_s,
            "backups_per_s": rate,
            "jacobi_sweep_s": jacobi_s,
            "jacobi_backups_per_s": jacobi_rate,
            "sweeps": o.sweeps,
        },
        "baseline": baseline,
        "solve": solved,
        "peak_rss_mib": rtqmdp_mdp::limits::peak_rss_mib(),
        "load": rtqmdp_mdp::limits::loadavg(),
    }))
}

/// `report` as pretty JSON; with a `policy_warning` field when the policy did not converge
/// (`warning`; otherwise exactly the report's own serialisation).
pub fn with_policy_warning<T: serde::Serialize>(
    report: &T,
    warning: Option<String>,
) -> Result<String> {
    let Some(w) = warning else {
        return Ok(serde_json::to_string_pretty(report)?);
    };
    let mut v = serde_json::to_value(report)?;
    if let Some(map) = v.as_object_mut() {
        map.insert("policy_warning".into(), w.into());
    }
    Ok(serde_json::to_string_pretty(&v)?)
}
