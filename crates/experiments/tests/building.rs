//! Navigation on a building-scale map (issue #31): the map of `scripts/draw-building-map.py`
//! (150 m × 100 m of corridors and rooms, here at 0.2 m: 13.5 M states), solved with the
//! default configuration. No free state is cut off from the goal, no reachable state prefers a
//! collision, V\* rises along the 104 m north corridor towards the goal, and π\* of the true
//! pose (the oracle) drives from the far corner, about 190 m of corridor away, to the goal.
//!
//! About five minutes on 2 cores and 700 MB, so `#[ignore]`d:
//! `cargo test --release -p rtqmdp-experiments --test building -- --ignored --nocapture`
//! (needs `python3` for the map script).

use rtqmdp_decide::Solved;
use rtqmdp_experiments::navigate_trials::{
    NavMethod, NavigateConfig as Trials, StartKnowledge, run_trial,
};
use rtqmdp_filter::FilterKind;
use rtqmdp_mdp::{StopReason, SweepMode, ValueIteration};
use rtqmdp_tasks::{NavigateConfig, NavigateTask};
use std::path::Path;
use std::process::Command;

/// The script's start and goal (m, m, rad; the script writes the goal's heading as 3.14159).
const START: [f64; 3] = [6.0, 11.0, 0.0];
const GOAL: [f64; 3] = [128.0, 89.0, std::f64::consts::PI];

#[test]
#[ignore = "about five minutes: a 13.5 M-state building map"]
fn on_a_building_map_pi_star_follows_the_corridors_and_never_prefers_a_collision() {
    let tmp = tempfile::tempdir().unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/draw-building-map.py");
    let status = Command::new("python3")
        .arg(&script)
        .arg(tmp.path())
        .args(["--resolution", "0.2"])
        .status()
        .expect("python3 runs the map script");
    assert!(status.success());
    let task = NavigateTask::new(
        NavigateConfig {
            goal: Some(GOAL),
            ..NavigateConfig::default()
        }
        .with_map(&tmp.path().join("building.yaml")),
    )
    .unwrap();
    let reach = task.reachability();
    assert_eq!(reach.unreachable_states, 0, "{reach:?}");
    let t0 = std::time::Instant::now();
    let sol = task
        .solve_dense(
            &ValueIteration::default()
                .tolerance(0.01)
                .max_sweeps(5000)
                .mode(SweepMode::Jacobi),
        )
        .unwrap();
    println!(
        "{} states ({} free), {} sweeps in {:.1} s",
        task.model().dims().iter().product::<usize>(),
        reach.regular_states,
        sol.sweeps,
        t0.elapsed().as_secs_f64()
    );
    assert_eq!(sol.stop_reason, StopReason::Converged);
    let checked = task.checked_policy(&sol.policy);
    assert_eq!(checked.collision_preferring_states, Some(0), "{checked:?}");
    assert!(checked.warnings().is_empty(), "{:?}", checked.warnings());

    // Along the north corridor's centre line (y = 89 m), the best V* over headings rises
    // metre by metre towards the goal's end (x = 22 .. 126 m).
    let [_, ny, nt] = task.model().dims();
    let best = |x: f64, y: f64| {
        let (ix, iy) = task.map().cell_of(x, y).unwrap();
        (0..nt)
            .map(|it| sol.values[(ix * ny + iy) * nt + it])
            .fold(f32::NEG_INFINITY, f32::max)
    };
    for x in 22..126 {
        let (a, b) = (best(x as f64, 89.0), best(x as f64 + 1.0, 89.0));
        assert!(a < b, "V* at x = {x} m: {a} >= {b} at x + 1 m");
    }
    // The far corner is worse than a terminal collision ever was (−101): the old semantics
    // would have sent it into the wall.
    assert!(
        best(START[0], START[1]) < -300.0,
        "{}",
        best(START[0], START[1])
    );

    // The oracle from the far corner: along the corridors to the goal, without a collision.
    let solved = Solved::new(&task, &sol.values, &sol.policy).unwrap();
    let cfg = Trials {
        from: Some([START[0] * 1000.0, START[1] * 1000.0, START[2]]),
        max_time_s: 3000.0,
        ..Trials::default()
    };
    let r = run_trial(
        solved,
        NavMethod::Oracle,
        FilterKind::LIDAR,
        StartKnowledge::Known,
        1,
        &cfg,
    )
    .unwrap();
    println!(
        "oracle: reached {} in {:.1} s, {} collisions, {} steps",
        r.reached,
        r.time_s,
        r.collisions,
        r.path.len()
    );
    assert!(r.reached && !r.stalled);
    assert_eq!(r.collisions, 0);
    // It went the corridors' way: up the middle cross corridor (x ≈ 75 m) north of the spine.
    assert!(
        r.path
            .iter()
            .any(|&(x, y)| (74.0..76.0).contains(&x) && y > 60.0)
    );
}
