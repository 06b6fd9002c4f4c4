//! `rtqmdp bench lidar`: the cost of one lidar filter update (predict with one frame's
//! odometry, reweight by one scan, resample when due) on a map, as JSON.
//!
//! The scans are the simulator's: a robot walks a fixed loop of actions on the map and every
//! frame with a scan is recorded with its odometry; the filters then replay the same frames.
//! Each operation is timed per call over several rounds; its cost is the fastest round's
//! median, with the wall-clock percentiles over every round beside it (the machines stall a
//! spinning thread for 20–50 µs several hundred times a second).

use crate::ExperimentError;
use crate::stats::nearest_rank;
use rtqmdp_filter::FilterKind;
use rtqmdp_sim::Simulator;
use rtqmdp_tasks::{NavigateConfig, NavigateTask};
use rtqmdp_world::{Odometry, Pose, Scan, rng_from_seed};
use std::path::PathBuf;
use std::time::Instant;

/// What `bench lidar` measures (with the `clap` feature, the flags of `rtqmdp bench lidar`).
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct LidarBench {
    /// The map (ROS map_server YAML).
    #[cfg_attr(feature = "clap", arg(long, default_value = "assets/maps/office.yaml"))]
    pub map: PathBuf,
    /// A free start pose `X,Y,THETA` (m, m, rad) of the recorded walk.
    #[cfg_attr(feature = "clap", arg(long, default_value = "2.0,4.0,0", allow_hyphen_values = true, value_parser = rtqmdp_tasks::navigate::parse_goal))]
    pub start: [f64; 3],
    /// Particles N.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1000))]
    pub particles: usize,
    /// Beams used per scan (`localisation.max_beams`).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 60))]
    pub beams: usize,
    /// Updates timed per round.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 200))]
    pub updates: usize,
    /// Rounds.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 7))]
    pub rounds: usize,
}

/// A tracked belief: `n` poses within 30 mm and 0.01 rad of `t` (a fixed spiral).
fn tracked_cloud(t: Pose, n: usize) -> Vec<Pose> {
    (0..n)
        .map(|i| {
            let a = i as f64 * 2.399_963;
            let r = 30.0 * ((i % 17) as f64 / 17.0);
            Pose::new(
                t.x + r * a.cos(),
                t.y + r * a.sin(),
                t.theta + 0.01 * a.sin(),
            )
        })
        .collect()
}

/// Runs the benchmark and returns its JSON report.
pub fn bench_lidar(args: &LidarBench) -> Result<serde_json::Value, ExperimentError> {
    use rtqmdp_serve::edge::{check_count, check_particles};
    check_particles("--particles", args.particles)?;
    check_count("--beams", args.beams, 1..=4096)?;
    check_count("--updates", args.updates, 1..=100_000)?;
    check_count("--rounds", args.rounds, 1..=1000)?;
    let start = args.start;
    let mut cfg = NavigateConfig {
        goal: Some(start),
        transitions: rtqmdp_tasks::config::TransitionConfig {
            pose_samples: 100,
            ..NavigateConfig::default().transitions
        },
        ..NavigateConfig::default()
    }
    .with_map(&args.map);
    cfg.localisation.max_beams = args.beams;
    let task = NavigateTask::new(cfg)?;
    let world = task.world();
    // Record a walk: forward, left turns, forward …; every frame with a scan, with the
    // odometry accumulated since the previous one.
    let start_pose = Pose::new(start[0] * 1000.0, start[1] * 1000.0, start[2]);
    let mut sim = Simulator::new(world, start_pose, 1)?;
    let mut frames: Vec<(Odometry, Option<Scan>, Pose)> = Vec::new();
    let plan = [0usize, 0, 0, 3, 0, 0, 4, 4, 0, 0, 3];
    let needed = args.updates + 5;
    let mut k = 0;
    let mut scans = 0;
    while scans < needed && k < 100_000 {
        let a = plan[k % plan.len()];
        k += 1;
        sim.step(Some(a), |f| {
            scans += usize::from(f.scan.is_some());
            frames.push((f.odometry, f.scan.cloned(), f.true_pose));
        });
    }
    if scans < needed {
        return Err(ExperimentError::Invalid {
            field: "start",
            expected: "a start from which the recorded walk sees enough scans",
            got: format!("{scans} scans of {needed}"),
        });
    }
    let mut report = serde_json::Map::new();
    let map_world = world.map.clone().ok_or(ExperimentError::Invalid {
        field: "map",
        expected: "a map world",
        got: "the keeper field".into(),
    })?;
    let mut parts = serde_json::Map::new();
    for kind in [FilterKind::LIDAR, FilterKind::LIDAR_UNIFORM] {
        let mut rng = rng_from_seed(7, 0);
        let mut filter = kind.build(world, args.particles, &mut rng)?;
        let (mut all, mut round_medians) = (Vec::new(), Vec::new());
        let (mut predict_all, mut predict_medians) = (Vec::new(), Vec::new());
        let mut last_frame = 0;
        for _ in 0..args.rounds {
            // a tracked belief: every particle about the true pose of the first frame
            let cloud = tracked_cloud(frames[0].2, args.particles);
            filter.set_particles(&cloud, &mut rng);
            let mut times = Vec::with_capacity(args.updates);
            let mut ptimes = Vec::with_capacity(frames.len());
            let mut last = 0;
            for (i, (odo, scan, _)) in frames.iter().enumerate().skip(1) {
                if times.len() == args.updates {
                    break;
                }
                let t = Instant::now();
                filter.update_frame(Some(odo), &[], scan.as_ref(), &mut rng);
                let us = t.elapsed().as_nanos() as f64 / 1000.0;
                if scan.is_some() {
                    times.push(us);
                } else {
                    ptimes.push(us);
                }
                last = i;
            }
            let mut sorted = times.clone();
            sorted.sort_by(f64::total_cmp);
            round_medians.push(nearest_rank(&sorted, 0.5));
            all.extend(times);
            let mut sp = ptimes.clone();
            sp.sort_by(f64::total_cmp);
            predict_medians.push(nearest_rank(&sp, 0.5));
            predict_all.extend(ptimes);
            last_frame = last;
        }
        all.sort_by(f64::total_cmp);
        predict_all.sort_by(f64::total_cmp);
        let fastest = round_medians.iter().copied().fold(f64::INFINITY, f64::min);
        let e = filter.estimate();
        let truth = frames[last_frame].2;
        report.insert(
            kind.name().into(),
            serde_json::json!({
                "update_us_fastest_round_median": fastest,
                "update_us_round_medians": round_medians,
                "update_us_p50": nearest_rank(&all, 0.5),
                "update_us_p90": nearest_rank(&all, 0.9),
                "update_us_p99": nearest_rank(&all, 0.99),
                "empty_frame_us_fastest_round_median": predict_medians.iter().copied().fold(f64::INFINITY, f64::min),
                "empty_frame_us_p50": nearest_rank(&predict_all, 0.5),
                "final_error_mm": (e.mean.x - truth.x).hypot(e.mean.y - truth.y),
                "rejected_observations": filter.stats().rejected_observations.total(),
            }),
        );
    }
    // The parts of one update of the likelihood-field filter, each timed alone on the same
    // frames: predict (the frame's odometry), reweight (one scan), resample (forced).
    let params = rtqmdp_filter::FilterParams::of(world)?;
    for uniform in [false, true] {
        let mut rng = rng_from_seed(7, 0);
        let build = if uniform {
            rtqmdp_filter::LidarFilter::uniform_gate
        } else {
            rtqmdp_filter::LidarFilter::likelihood_field
        };
        let mut lf = build(world, &map_world, &params, args.particles, &mut rng);
        let (mut pm, mut wm, mut rm) = (Vec::new(), Vec::new(), Vec::new());
        let mut factors = Vec::new();
        for _ in 0..args.rounds {
            let cloud = tracked_cloud(frames[0].2, args.particles);
            rtqmdp_filter::Localiser::set_particles(&mut lf, &cloud, &mut rng);
            let (mut p, mut w, mut r) = (Vec::new(), Vec::new(), Vec::new());
            for (odo, scan, _) in frames.iter().skip(1) {
                if w.len() == args.updates {
                    break;
                }
                let t = Instant::now();
                lf.filter.predict(odo, &mut rng);
                p.push(t.elapsed().as_nanos() as f64 / 1000.0);
                if let Some(scan) = scan {
                    let t = Instant::now();
                    lf.filter.observe_parallel(scan, &mut factors, &mut rng);
                    w.push(t.elapsed().as_nanos() as f64 / 1000.0);
                    let t = Instant::now();
                    lf.filter.resample_now(&mut rng);
                    r.push(t.elapsed().as_nanos() as f64 / 1000.0);
                }
            }
            for (v, m) in [(&mut p, &mut pm), (&mut w, &mut wm), (&mut r, &mut rm)] {
                v.sort_by(f64::total_cmp);
                m.push(nearest_rank(v, 0.5));
            }
        }
        let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
        parts.insert(
            if uniform { "lidar-uniform" } else { "lidar" }.into(),
            serde_json::json!({
                "predict_us": min(&pm),
                "reweight_us": min(&wm),
                "resample_us": min(&rm),
            }),
        );
    }
    let out = serde_json::json!({
        "parts_fastest_round_median": parts,
        "what": "one lidar filter update on a frame with a scan: predict (the frame's odometry) + reweight (the scan) + resample when due; an empty frame (no scan: predict + resample check) beside it",
        "map": args.map.display().to_string(),
        "particles": args.particles,
        "beams_used": args.beams,
        "beams_per_scan": world.map.as_ref().map(|m| m.lidar.beams()),
        "updates_per_round": args.updates,
        "rounds": args.rounds,
        "threads": rayon::current_num_threads(),
        "filters": report,
    });
    Ok(out)
}
