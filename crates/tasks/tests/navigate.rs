//! The map-navigation task on small maps: occupied cells are out of the domain, the stencil
//! backup equals the explicit model, V* is 0 in the goal and decreases away from it along a
//! free corridor, real-time Q_MDP on particles in one cell returns π* of that cell, and bad
//! configurations are refused naming the field.

use rtqmdp_decide::{Belief, Choice, ParticleTask, RealTimeQmdp, RtConfig, Solved};
use rtqmdp_map::{Occupancy, OccupancyMap};
use rtqmdp_mdp::{Backup, CellKind, ExplicitBackup, Model, Solution, SweepMode, ValueIteration};
use rtqmdp_tasks::NavigateTask;
use rtqmdp_tasks::navigate::{Footprint, NavigateConfig, parse_goal};
use rtqmdp_world::Pose;

/// A 3 m x 1 m corridor at 5 cm with walls around and a pillar, goal at its east end.
fn corridor() -> OccupancyMap {
    OccupancyMap::from_fn(60, 20, 0.05, [0.0, 0.0], |ix, iy| {
        if ix == 0 || iy == 0 || ix == 59 || iy == 19 || (20..23).contains(&ix) && iy < 6 {
            Occupancy::Occupied
        } else {
            Occupancy::Free
        }
    })
}

fn config() -> NavigateConfig {
    let mut c = NavigateConfig {
        goal: Some([2.6, 0.5, 0.0]),
        heading_cells: 12,
        ..NavigateConfig::default()
    };
    c.transitions.pose_samples = 1000;
    c
}

fn solve(task: &NavigateTask) -> Solution {
    dense(task, ValueIteration::default().tolerance(1e-4))
}

/// A solve by the task's stencil backup, its compact vectors expanded over the whole grid.
fn dense(task: &NavigateTask, vi: ValueIteration) -> Solution {
    let b = task.backup().unwrap();
    let mut sol = vi.solve(b).unwrap();
    assert_eq!(sol.values.len(), b.n_states());
    assert!(b.n_states() < task.space().len());
    (sol.values, sol.policy) = b.to_dense(&sol.values, &sol.policy);
    sol
}

#[test]
fn occupied_cells_are_out_of_the_domain_and_the_goal_is_final() {
    let map = corridor();
    let task = NavigateTask::with_map(config(), map.clone()).unwrap();
    let [nx, ny, nt] = task.model().dims();
    assert_eq!((nx, ny, nt), (60, 20, 12));
    for ix in 0..nx {
        for iy in 0..ny {
            for it in 0..nt {
                let k = task.cell_kind((ix * ny + iy) * nt + it);
                if map.get(ix, iy) == Occupancy::Occupied {
                    assert_eq!(k, CellKind::OutOfDomain, "({ix}, {iy})");
                }
                // The 0.2 m disc does not fit within 0.2 m + half a cell of a wall.
                if iy <= 4 || iy >= 15 {
                    assert_eq!(k, CellKind::OutOfDomain, "({ix}, {iy})");
                }
            }
        }
    }
    let finals = (0..task.space().len())
        .filter(|&s| matches!(task.cell_kind(s), CellKind::Final(_)))
        .count();
    assert!(finals > 0);
}

#[test]
fn the_stencil_backup_equals_the_explicit_model_and_v_decreases_away_from_the_goal() {
    let task = NavigateTask::with_map(config(), corridor()).unwrap();
    let fast = solve(&task);
    let slow = ValueIteration::default()
        .tolerance(1e-4)
        .solve(&ExplicitBackup::new(&task).unwrap())
        .unwrap();
    assert_eq!(fast.values, slow.values);
    assert_eq!(fast.policy, slow.policy);
    let jacobi = dense(
        &task,
        ValueIteration::default()
            .tolerance(1e-4)
            .mode(SweepMode::Jacobi)
            .threads(2),
    );
    let worst = fast
        .values
        .iter()
        .zip(&jacobi.values)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 0.01, "Gauss–Seidel and Jacobi differ by {worst}");
    // The vectorised Jacobi kernel: the explicit model's Jacobi solution bit for bit.
    let slow_jacobi = ValueIteration::default()
        .tolerance(1e-4)
        .mode(SweepMode::Jacobi)
        .threads(2)
        .solve(&ExplicitBackup::new(&task).unwrap())
        .unwrap();
    assert_eq!(jacobi.sweeps, slow_jacobi.sweeps);
    assert!(
        jacobi
            .values
            .iter()
            .zip(&slow_jacobi.values)
            .all(|(a, b)| a.to_bits() == b.to_bits()),
        "Jacobi: the stencil and explicit values differ"
    );
    assert_eq!(jacobi.policy, slow_jacobi.policy);

    let [_, ny, nt] = task.model().dims();
    // Heading cell of θ = 0 (east, towards the goal): cells centred on -180 + 30 (k + 0.5).
    let east = (0..nt)
        .find(|&it| task.grid().axes()[2].centre(it).abs() < 16.0)
        .unwrap();
    let v = |ix: usize| fast.values[(ix * ny + 10) * nt + east];
    for ix in [50, 51, 52, 53] {
        assert_eq!(
            task.cell_kind((ix * ny + 10) * nt + east),
            CellKind::Final(0.0)
        );
        assert_eq!(v(ix), 0.0);
    }
    // Along the free middle of the corridor, west of the goal: the further, the lower.
    let mut last = 0.0f32;
    for ix in (26..48).rev().step_by(3) {
        assert!(v(ix) < last, "V({ix}) = {} not below {last}", v(ix));
        last = v(ix);
    }
    assert!(last < -5.0 && last > -30.0, "{last}");
}

#[test]
fn a_decision_on_particles_in_one_cell_is_that_cells_policy() {
    let task = NavigateTask::with_map(config(), corridor()).unwrap();
    let sol = solve(&task);
    let solved = Solved::new(&task, &sol.values, &sol.policy).unwrap();
    let mut rt = RealTimeQmdp::new(solved, RtConfig::default()).unwrap();
    let grid = task.grid();
    let mut checked = 0;
    for s in (0..task.space().len()).step_by(37) {
        if task.cell_kind(s) != CellKind::Regular {
            continue;
        }
        let mut c = [0.0; 3];
        grid.centre(s, &mut c);
        // Particles spread within 1 mm / 0.01 rad of the cell centre.
        let poses: Vec<Pose> = (0..50)
            .map(|k| {
                let d = (k as f64 / 50.0 - 0.5) * 2.0;
                Pose::new(c[0] + d, c[1] - d, c[2].to_radians() + d * 0.01)
            })
            .collect();
        let weights = vec![1.0; poses.len()];
        assert!(
            poses
                .iter()
                .all(|p| task.classify_particle(p, &()).cell() == Some(s))
        );
        let d = rt.decide(&Belief::new(&poses, &weights, ())).unwrap();
        if let Choice::Walk(a) = d.choice {
            assert_eq!(a, sol.policy[s] as usize, "state {s}");
        } else {
            panic!("state {s}: stood still");
        }
        checked += 1;
    }
    assert!(checked > 50, "{checked}");
}

#[test]
fn the_shipped_office_map_builds_and_bad_configurations_are_refused() {
    let office = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/maps/office.yaml");
    let mut c = config().with_map(std::path::Path::new(office));
    c.goal = Some([8.0, 3.75, 0.0]);
    let task = NavigateTask::new(c.clone()).unwrap();
    assert_eq!(task.space().len(), 200 * 150 * 12);

    let refused = |c: NavigateConfig, field: &str| {
        let e = match NavigateTask::new(c) {
            Ok(_) => panic!("{field}: accepted"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains(field), "{field}: {e}");
    };
    refused(
        NavigateConfig {
            goal: None,
            ..c.clone()
        },
        "goal",
    );
    // Inside a desk.
    refused(
        NavigateConfig {
            goal: Some([1.4, 0.9, 0.0]),
            ..c.clone()
        },
        "goal",
    );
    refused(
        NavigateConfig {
            heading_cells: 1,
            ..c.clone()
        },
        "heading_cells",
    );
    refused(
        NavigateConfig {
            time_per_step: 0.0,
            ..c.clone()
        },
        "time_per_step",
    );
    refused(
        NavigateConfig {
            collision_cost: -1.0,
            ..c.clone()
        },
        "collision_cost",
    );
    refused(
        NavigateConfig {
            near_obstacle: f64::NAN,
            ..c.clone()
        },
        "near_obstacle",
    );
    refused(
        NavigateConfig {
            footprint: Footprint::Disc { radius: 0.0 },
            ..c.clone()
        },
        "footprint.radius",
    );
    refused(
        NavigateConfig {
            footprint: Footprint::Rectangle {
                length: 0.5,
                width: -1.0,
            },
            ..c.clone()
        },
        "footprint.width",
    );
    refused(
        NavigateConfig {
            map: "no/such/map.yaml".into(),
            ..c.clone()
        },
        "no/such/map.yaml",
    );
    refused(
        NavigateConfig {
            map: "".into(),
            ..c.clone()
        },
        "map",
    );
    let mut one_sided = c.clone();
    one_sided.actions.retain(|a| a.name != "TR");
    refused(one_sided, "mirror");
    assert!(parse_goal("1, 2,0.5").unwrap() == [1.0, 2.0, 0.5]);
    assert!(parse_goal("1,2").unwrap_err().to_string().contains("goal"));
    assert!(parse_goal("1,nan,2").is_err());

    // A rectangle footprint blocks by heading: a 1.3 m x 0.2 m robot fits along the 1.4 m
    // corridor (east) but not across it (north) in its middle. (Its goal lies along the
    // corridor: from the office's goal it could not be reached, and the reachability pass
    // would block the corridor too.)
    let mut r = c;
    r.goal = Some([4.5, 3.75, 0.0]);
    r.footprint = Footprint::Rectangle {
        length: 1.3,
        width: 0.2,
    };
    let t = NavigateTask::new(r).unwrap();
    let [_, ny, nt] = t.model().dims();
    let axis = &t.grid().axes()[2];
    let cell = |x: f64, y: f64, deg: f64| {
        let it = axis.locate(deg).unwrap();
        ((x / 0.05) as usize * ny + (y / 0.05) as usize) * nt + it
    };
    assert_ne!(t.cell_kind(cell(4.0, 3.75, 0.0)), CellKind::OutOfDomain);
    assert_eq!(t.cell_kind(cell(4.0, 3.75, 90.0)), CellKind::OutOfDomain);
}

/// A corridor `length_m` long and 1.2 m wide at 0.1 m, walls around, goal at its east end
/// (x = length − 0.6 m); with `split`, a wall across it at x = 3 m.
fn long_corridor(length_m: f64, split: bool) -> (OccupancyMap, NavigateConfig) {
    let nx = (length_m / 0.1).round() as usize;
    let map = OccupancyMap::from_fn(nx, 12, 0.1, [0.0, 0.0], |ix, iy| {
        if ix == 0 || iy == 0 || ix == nx - 1 || iy == 11 || (split && ix == 30) {
            Occupancy::Occupied
        } else {
            Occupancy::Free
        }
    });
    let mut c = NavigateConfig {
        goal: Some([length_m - 0.6, 0.6, 0.0]),
        heading_cells: 12,
        ..NavigateConfig::default()
    };
    c.transitions.pose_samples = 1000;
    (map, c)
}

#[test]
fn on_a_corridor_longer_than_the_collision_cost_no_state_prefers_a_collision() {
    // 60 m: about 240 steps of 0.25 m from the far end, more than `collision_cost` = 100.
    // With terminal collisions (before issue #31) every cell more than ~100 steps from the
    // goal drove into the nearest wall; now a collision keeps the robot where it was.
    let (map, config) = long_corridor(60.0, false);
    let task = NavigateTask::with_map(config, map).unwrap();
    let sol = task
        .solve_dense(
            &ValueIteration::default()
                .tolerance(1e-3)
                .max_sweeps(5000)
                .mode(SweepMode::Jacobi),
        )
        .unwrap();
    assert_eq!(sol.stop_reason, rtqmdp_mdp::StopReason::Converged);
    let r = task.checked_policy(&sol.policy);
    assert_eq!(r.unreachable_states, 0);
    assert_eq!(r.collision_preferring_states, Some(0), "{r:?}");
    assert!(r.warnings().is_empty(), "{:?}", r.warnings());
    // V* along the corridor's centre line, heading east: decreasing away from the goal, and
    // at the far end lower than an immediate collision was worth (−101).
    let [_, ny, nt] = task.model().dims();
    let v = |ix: usize| sol.values[(ix * ny + 6) * nt + nt / 2];
    for ix in 6..560 {
        assert!(
            v(ix) < v(ix + 1),
            "V* at x cell {ix} {} >= {}",
            v(ix),
            v(ix + 1)
        );
    }
    assert!(v(5) < -200.0, "V* at the far end {}", v(5));
}

#[test]
fn states_cut_off_from_the_goal_are_blocked_and_reported() {
    let (map, config) = long_corridor(12.0, true);
    let task = NavigateTask::with_map(config, map).unwrap();
    let r = task.reachability();
    // x cells 1..30 (of 1..119 free) lie behind the wall: about a quarter of the free states.
    let share = r.unreachable_share();
    assert!((0.2..0.3).contains(&share), "{r:?}");
    assert_eq!(r.warnings().len(), 1, "{:?}", r.warnings());
    let [_, ny, nt] = task.model().dims();
    for it in 0..nt {
        assert_eq!(
            task.cell_kind((10 * ny + 6) * nt + it),
            CellKind::OutOfDomain,
            "behind the wall"
        );
        assert_eq!(task.cell_kind((60 * ny + 6) * nt + it), CellKind::Regular);
    }
    // With those blocked, discount 1 and stay collisions converge.
    let sol = task
        .solve_dense(
            &ValueIteration::default()
                .tolerance(1e-3)
                .max_sweeps(2000)
                .mode(SweepMode::Jacobi),
        )
        .unwrap();
    assert_eq!(sol.stop_reason, rtqmdp_mdp::StopReason::Converged);
}

/// The memory a solve is checked against before the task is built follows the free cells: a
/// map that is nine-tenths unknown costs about a tenth of the dense estimate, and the estimate
/// bounds the measured peak (64 B per free state and heading, 1 B per grid state).
#[test]
fn the_solve_memory_estimate_follows_the_free_cells() {
    use rtqmdp_tasks::navigate::{SOLVE_BYTES_PER_FREE_STATE, SOLVE_BYTES_PER_GRID_STATE};
    let tmp = tempfile::tempdir().unwrap();
    // 200 x 100 cells: a 10-cell-wide free band, the rest unknown
    let map = OccupancyMap::from_fn(200, 100, 0.1, [0.0, 0.0], |_, iy| {
        if (40..50).contains(&iy) {
            Occupancy::Free
        } else {
            Occupancy::Unknown
        }
    });
    let yaml = tmp.path().join("band.yaml");
    map.save(&yaml).unwrap();
    let config = NavigateConfig {
        goal: Some([10.0, 5.0, 0.0]),
        heading_cells: 12,
        ..NavigateConfig::default()
    }
    .with_map(&yaml);
    let grid = config.state_count().unwrap();
    assert_eq!(grid, 200 * 100 * 12);
    let estimate = config.solve_bytes_estimate().unwrap();
    assert_eq!(
        estimate,
        200 * 10 * 12 * SOLVE_BYTES_PER_FREE_STATE + grid * SOLVE_BYTES_PER_GRID_STATE
    );
    assert!(estimate * 4 < grid * rtqmdp_tasks::config::BYTES_PER_STATE);
    // unknown cells count as free when they are not obstacles
    let open = NavigateConfig {
        unknown_is_obstacle: false,
        ..config
    };
    assert_eq!(
        open.solve_bytes_estimate().unwrap(),
        grid * (SOLVE_BYTES_PER_FREE_STATE + SOLVE_BYTES_PER_GRID_STATE)
    );
}
