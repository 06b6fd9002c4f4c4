//! The closed loop on a map: the lidar localisers on the shipped office map (convergence from
//! an unknown pose, recovery from a kidnapping, bad scans), and navigation trials.
//!
//! The 50-seed versions are `#[ignore]`d (about a minute each):
//! `cargo test --release -p rtqmdp-experiments --test navigate -- --ignored`.

use rtqmdp_decide::Solved;
use rtqmdp_experiments::navigate_trials::{
    NavMethod, NavigateConfig as Trials, StartKnowledge, localisation_run, run_trial, to_csv,
};
use rtqmdp_filter::{FilterError, FilterKind};
use rtqmdp_mdp::{Solution, StopReason, ValueIteration};
use rtqmdp_tasks::{NavigateConfig, NavigateTask};
use rtqmdp_world::{Odometry, Scan, World, rng_from_seed};
use std::sync::OnceLock;

fn office() -> &'static (NavigateTask, Solution) {
    static SOLVED: OnceLock<(NavigateTask, Solution)> = OnceLock::new();
    SOLVED.get_or_init(|| {
        let map =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/maps/office.yaml");
        let task = NavigateTask::new(
            NavigateConfig {
                goal: Some([8.0, 3.75, 0.0]),
                ..NavigateConfig::default()
            }
            .with_map(&map),
        )
        .expect("the office task");
        let sol = task
            .solve_dense(&ValueIteration::default().tolerance(0.01))
            .expect("solve");
        assert_eq!(sol.stop_reason, StopReason::Converged);
        (task, sol)
    })
}

fn solved() -> Solved<'static, NavigateTask> {
    let (task, sol) = office();
    Solved::new(task, &sol.values, &sol.policy).unwrap()
}

/// Runs of `seeds` seeds that end within 0.3 m and 0.3 rad, held over the last 5 s.
fn converged(kind: FilterKind, seeds: u64, kidnap_s: Option<f64>) -> u64 {
    (1..=seeds)
        .filter(|&seed| {
            localisation_run(solved(), kind, 1000, seed, 60.0, kidnap_s)
                .unwrap()
                .converged(0.3, 0.3, 5.0)
        })
        .count() as u64
}

#[test]
fn both_lidar_filters_localise_from_an_unknown_pose() {
    for kind in [FilterKind::LIDAR, FilterKind::LIDAR_UNIFORM] {
        let k = converged(kind, 20, None);
        assert!(k >= 18, "{}: {k}/20 converged", kind.name());
    }
}

#[test]
fn both_lidar_filters_recover_from_a_kidnapping() {
    for kind in [FilterKind::LIDAR, FilterKind::LIDAR_UNIFORM] {
        let k = converged(kind, 20, Some(30.0));
        assert!(k >= 18, "{}: {k}/20 recovered", kind.name());
    }
}

#[test]
#[ignore = "about a minute: 50 seeds × 2 filters"]
fn the_filters_converge_from_an_unknown_pose_in_90_percent_of_50_seeds() {
    for kind in [FilterKind::LIDAR, FilterKind::LIDAR_UNIFORM] {
        let k = converged(kind, 50, None);
        println!("{}: {k}/50 converged", kind.name());
        assert!(k >= 45, "{}: {k}/50 converged", kind.name());
    }
}

#[test]
#[ignore = "about a minute: 50 seeds × 2 filters"]
fn the_filters_recover_from_a_kidnapping_in_90_percent_of_50_seeds() {
    for kind in [FilterKind::LIDAR, FilterKind::LIDAR_UNIFORM] {
        let k = converged(kind, 50, Some(30.0));
        println!("{}: {k}/50 recovered", kind.name());
        assert!(k >= 45, "{}: {k}/50 recovered", kind.name());
    }
}

#[test]
fn bad_scans_are_refused_and_counted() {
    let (task, _) = office();
    let world = task.world();
    let beams = world.map.as_ref().unwrap().lidar.beams();
    for kind in [FilterKind::LIDAR, FilterKind::LIDAR_UNIFORM] {
        let mut rng = rng_from_seed(1, 0);
        let mut f = kind.build(world, 200, &mut rng).unwrap();
        let before: Vec<_> = f.particles().to_vec();
        let odo = Odometry {
            delta: rtqmdp_world::Motion::ZERO,
            fraction: 0.1,
        };
        let mut nan = Scan {
            ranges: vec![1.0; beams],
        };
        nan.ranges[3] = f64::NAN;
        let negative = Scan {
            ranges: vec![-0.5; beams],
        };
        let short = Scan {
            ranges: vec![1.0; beams - 1],
        };
        let too_far = Scan {
            ranges: vec![1e6; beams],
        };
        for s in [&nan, &negative, &short, &too_far] {
            f.update_frame(Some(&odo), &[], Some(s), &mut rng);
        }
        let st = f.stats();
        assert_eq!(st.rejected_observations.non_finite, 1, "{}", kind.name());
        assert_eq!(st.rejected_observations.out_of_range, 3, "{}", kind.name());
        assert_eq!(st.observations, 0);
        assert_eq!(f.particles(), &before[..], "a refused scan moved nothing");
    }
}

#[test]
fn filter_kinds_refuse_the_wrong_world_by_name() {
    let mut rng = rng_from_seed(1, 0);
    let keeper = World::default();
    let e = FilterKind::LIDAR
        .build(&keeper, 10, &mut rng)
        .err()
        .unwrap();
    assert!(
        matches!(e, FilterError::WrongWorld { kind: "lidar", .. }),
        "{e}"
    );
    assert!(e.to_string().contains("uniform"), "{e}");
    let (task, _) = office();
    let e = FilterKind::UNIFORM
        .build(task.world(), 10, &mut rng)
        .err()
        .unwrap();
    assert!(e.to_string().contains("lidar"), "{e}");
}

#[test]
fn trials_reach_the_goal_and_write_the_columns() {
    let cfg = Trials {
        trials: 3,
        ..Trials::default()
    };
    let mut rows = Vec::new();
    for seed in 1..=3 {
        for (m, s) in [
            (NavMethod::Oracle, StartKnowledge::Known),
            (NavMethod::RTQMDP, StartKnowledge::Known),
            (NavMethod::RTQMDP, StartKnowledge::Unknown),
        ] {
            let r = run_trial(solved(), m, FilterKind::LIDAR_UNIFORM, s, seed, &cfg).unwrap();
            if s == StartKnowledge::Known {
                assert!(r.reached, "{} known seed {seed}: not reached", m.as_str());
                assert!(r.time_s > 0.0 && r.time_s < cfg.max_time_s);
            } else {
                // Seed 1 starts where the corridor's 180° twin of the robot lies in the goal:
                // the belief rightly holds both places, and real-time Q_MDP stands still
                // between them (it does not gather information, issue #28). A trial that
                // does not reach must say that it stalled.
                assert!(
                    r.reached || r.stalled,
                    "unknown seed {seed}: neither reached nor stalled"
                );
            }
            rows.push(r);
        }
    }
    // every method meets the same starts
    assert_eq!(rows[0].start_pose, rows[1].start_pose);
    let csv = to_csv(&rows);
    assert!(csv.starts_with(
        "method,filter,seed,start_x,start_y,start_theta,time_s,reached,collisions,start,stalled,end_x,end_y,end_theta,goal_distance,belief_in_goal\n"
    ));
    let unknown_reached = rows
        .iter()
        .filter(|r| r.start == StartKnowledge::Unknown && r.reached)
        .count();
    assert!(
        unknown_reached >= 2,
        "{unknown_reached} of 3 unknown starts reached"
    );
    for r in rows.iter().filter(|r| r.reached) {
        // a reached trial ends in the goal
        assert!(r.goal_distance < 400.0, "{}", r.goal_distance);
        assert!((0.0..=1.0).contains(&r.belief_in_goal));
    }
    assert_eq!(csv.lines().count(), 10);
    // the same seed gives the same trial
    let again = run_trial(
        solved(),
        NavMethod::RTQMDP,
        FilterKind::LIDAR_UNIFORM,
        StartKnowledge::Unknown,
        2,
        &cfg,
    )
    .unwrap();
    assert_eq!(again.time_s, rows[5].time_s);
    assert_eq!(again.path, rows[5].path);
}

/// A navigation replay: the log carries the map (run-length cells covering the grid) and the
/// lidar's returns, and renders to a page.
#[test]
fn a_navigation_replay_carries_the_map_and_the_scans() {
    use rtqmdp_experiments::episode::EpisodeRecorder;
    let s = solved();
    let cfg = Trials {
        max_time_s: 10.0,
        ..Trials::default()
    };
    let mut rec = EpisodeRecorder::new(s.task().world(), "replay", 100);
    rtqmdp_experiments::navigate_trials::run_trial_with(
        s,
        NavMethod::RTQMDP,
        FilterKind::LIDAR_UNIFORM,
        StartKnowledge::Known,
        3,
        &cfg,
        &mut [&mut rec],
    )
    .unwrap();
    let log = rec.finish();
    let map = log.map.as_ref().expect("a map world's log has its map");
    let cells: u64 = map.runs.chunks(2).map(|r| r[1] as u64).sum();
    assert_eq!(cells, (map.width * map.height) as u64);
    assert!(map.runs.chunks(2).any(|r| r[0] == 1), "no occupied cell");
    assert!(log.field.landmarks.is_empty());
    let scans: Vec<&Vec<i32>> = log.steps.iter().filter_map(|st| st.scan.as_ref()).collect();
    assert!(
        scans.len() + 1 >= log.steps.len(),
        "a scan every step but the first"
    );
    assert!(scans.iter().all(|sc| sc.len() % 2 == 0 && !sc.is_empty()));
    let page = rtqmdp_experiments::replay::html(&log).unwrap();
    let back = rtqmdp_experiments::episode::EpisodeLog::parse(
        &serde_json::to_string(&log).unwrap(),
        "log",
    )
    .unwrap();
    assert_eq!(back, log);
    assert!(page.len() < rtqmdp_experiments::replay::SIZE_TARGET_BYTES);
}
