//! Issue-4 behaviour of the simulator and the localisation runner.

use rtqmdp_experiments::localize::{self, InitialBelief, Kidnap, LocalizeScenario, PoseDeg};
use rtqmdp_filter::{FilterKind, FilterSettings, Localiser};
use rtqmdp_sim::{HeadMode, Simulator};
use rtqmdp_world::{CollisionModel, Motion, Pose, World, WorldConfig, rng_from_seed};
use rtqmdp_world::{Detection, Odometry, Target};

fn errors(world: &World, kind: FilterKind, trials: u64) -> Vec<(f64, f64, u64)> {
    (0..trials)
        .map(|seed| {
            let s = LocalizeScenario {
                seed,
                filter: kind,
                snapshot_times_s: vec![],
                ..Default::default()
            };
            let run = localize::run(&s, world).unwrap();
            let last = run.last();
            assert!((last.t_s - 10.0).abs() < 1e-9);
            (
                last.position_error(),
                last.heading_error().to_degrees(),
                run.resets,
            )
        })
        .collect()
}

fn report(name: &str, e: &[(f64, f64, u64)]) -> f64 {
    let mut pos: Vec<f64> = e.iter().map(|x| x.0).collect();
    let mut th: Vec<f64> = e.iter().map(|x| x.1).collect();
    pos.sort_by(f64::total_cmp);
    th.sort_by(f64::total_cmp);
    let q = |v: &[f64], p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    let ok = e.iter().filter(|x| x.0 <= 150.0 && x.1 <= 10.0).count();
    let resets: u64 = e.iter().map(|x| x.2).sum();
    println!(
        "{name}: {ok}/{} within 150 mm and 10°; position error mm p10/p50/p90/max = {:.0}/{:.0}/{:.0}/{:.0}; heading error deg p10/p50/p90/max = {:.1}/{:.1}/{:.1}/{:.1}; resets {resets}",
        e.len(),
        q(&pos, 0.1),
        q(&pos, 0.5),
        q(&pos, 0.9),
        pos[pos.len() - 1],
        q(&th, 0.1),
        q(&th, 0.5),
        q(&th, 0.9),
        th[th.len() - 1]
    );
    ok as f64 / e.len() as f64
}

/// The world with uniform MCL's duplicates jittered by 80 mm / 8° after resampling (the first
/// default, tuned for localising while standing still; `docs/world.md` argues the default of
/// no jitter).
fn world_with_refill_jitter() -> World {
    let mut c = WorldConfig::default();
    let mut s = FilterSettings::default();
    s.uniform_jitter.xy = 80.0;
    s.uniform_jitter.theta = 8.0;
    s.uniform_jitter.duplicates_only = true;
    s.store(&mut c);
    c.check().unwrap()
}

/// Issue 4: from an unknown pose, head panning, standing still, 50 seeded trials, ≥ 90 % within
/// 150 mm and 10° after 10 s — with the refill jitter: a robot that stands still has no motion
/// noise to keep resampled duplicates apart.
#[test]
fn uniform_mcl_with_refill_jitter_converges_from_an_unknown_pose() {
    let e = errors(&world_with_refill_jitter(), FilterKind::UNIFORM, 50);
    let frac = report("uniform MCL, 80 mm / 8° jitter", &e);
    assert!(frac >= 0.9, "only {:.0} % converged", frac * 100.0);
}

/// The default uniform MCL (no jitter, expansion resetting; `docs/world.md`) standing still:
/// its duplicates never separate, so the cloud thins out and recovers by expansions and
/// resets. Measured 39 of 50 (78 %) without expansion resetting, 41 of 50 (82 %) with it; this
/// guards against it getting worse (below 80 %).
#[test]
fn default_uniform_mcl_standing_still_mostly_converges() {
    let e = errors(&World::default(), FilterKind::UNIFORM, 50);
    let frac = report("uniform MCL, no jitter, expansion resetting", &e);
    assert!(frac >= 0.8, "only {:.0} % converged", frac * 100.0);
}

#[test]
fn standard_mcl_converges_from_an_unknown_pose() {
    let e = errors(&World::default(), FilterKind::STANDARD, 50);
    let frac = report("standard MCL", &e);
    assert!(frac >= 0.9, "only {:.0} % converged", frac * 100.0);
}

/// Recovery by resets, standing still after the kidnapping; uniform MCL with the refill jitter
/// (without it, a robot standing still recovers more slowly: seed 1 was 314 mm off after 20 s).
#[test]
fn kidnapped_robot_recovers() {
    for (kind, world) in [
        (FilterKind::UNIFORM, world_with_refill_jitter()),
        (FilterKind::STANDARD, World::default()),
    ] {
        for seed in 0..5 {
            let s = LocalizeScenario {
                seed,
                filter: kind,
                start: Some(PoseDeg {
                    x: 1500.0,
                    y: 600.0,
                    theta: 150.0,
                }),
                belief: InitialBelief::Known,
                kidnap: Some(Kidnap {
                    at_s: 3.0,
                    to: Some(PoseDeg {
                        x: -1200.0,
                        y: -500.0,
                        theta: -40.0,
                    }),
                }),
                duration_s: 20.0,
                snapshot_times_s: vec![],
                ..Default::default()
            };
            let run = localize::run(&s, &world).unwrap();
            // localised before the kidnapping, lost right after it
            let before = run.rows.iter().rev().find(|r| r.t_s < 3.0).unwrap();
            let after = run.rows.iter().find(|r| r.t_s > 3.0).unwrap();
            let last = run.last();
            println!(
                "{kind:?} seed {seed}: error before {:.0} mm, just after {:.0} mm, at 20 s {:.0} mm {:.1}°, resets {}",
                before.position_error(),
                after.position_error(),
                last.position_error(),
                last.heading_error().to_degrees(),
                run.resets
            );
            assert!(before.position_error() < 400.0);
            assert!(after.position_error() > 1000.0);
            assert!(
                last.position_error() < 250.0 && last.heading_error().to_degrees() < 15.0,
                "{kind:?} seed {seed}: not recovered"
            );
        }
    }
}

#[test]
fn identical_seeds_give_identical_runs() {
    let world = World::default();
    let s = LocalizeScenario {
        seed: 42,
        script: vec![
            "F100".into(),
            "TL30".into(),
            "FL70".into(),
            "stand".into(),
            "B100".into(),
        ],
        repeat: true,
        duration_s: 5.0,
        ..Default::default()
    };
    let a = localize::run(&s, &world).unwrap();
    let b = localize::run(&s, &world).unwrap();
    assert_eq!(a, b);
    let c = localize::run(
        &LocalizeScenario {
            seed: 43,
            ..s.clone()
        },
        &world,
    )
    .unwrap();
    assert_ne!(a.rows, c.rows);
}

fn assert_sane(f: &dyn Localiser) {
    assert!(!f.particles().is_empty());
    assert!(f.particles().iter().all(|p| p.is_finite()));
    assert!(f.weights().iter().all(|w| w.is_finite() && *w >= 0.0));
    let s: f64 = f.weights().iter().sum();
    assert!((s - 1.0).abs() < 1e-9);
    let e = f.estimate();
    assert!(e.mean.is_finite() && e.std_x.is_finite() && e.std_theta.is_finite());
}

#[test]
fn bad_detections_never_break_the_filter() {
    let world = World::default();
    for kind in [FilterKind::UNIFORM, FilterKind::STANDARD] {
        let mut rng = rng_from_seed(9, 0);
        let mut f = kind.build(&world, 500, &mut rng).unwrap();
        let weird = [
            Detection {
                target: Target::Landmark(0),
                bearing: f64::NAN,
                distance: 1000.0,
            },
            Detection {
                target: Target::Landmark(0),
                bearing: 0.1,
                distance: f64::NAN,
            },
            Detection {
                target: Target::Landmark(1),
                bearing: f64::INFINITY,
                distance: f64::NEG_INFINITY,
            },
            Detection {
                target: Target::Landmark(99),
                bearing: 0.0,
                distance: 100.0,
            },
            Detection {
                target: Target::Ball,
                bearing: 0.0,
                distance: 100.0,
            },
            Detection {
                target: Target::Landmark(2),
                bearing: 0.0,
                distance: -500.0,
            },
            Detection {
                target: Target::Landmark(2),
                bearing: 0.0,
                distance: 0.0,
            },
            Detection {
                target: Target::Landmark(3),
                bearing: 3.0,
                distance: 1e12,
            },
            Detection {
                target: Target::Landmark(3),
                bearing: -3.0,
                distance: 1e-9,
            },
            // contradictory: the same landmark at two places in one frame
            Detection {
                target: Target::Landmark(4),
                bearing: 0.0,
                distance: 500.0,
            },
            Detection {
                target: Target::Landmark(4),
                bearing: 3.0,
                distance: 4000.0,
            },
            Detection {
                target: Target::Landmark(6),
                bearing: 1.0,
                distance: 300.0,
            },
            Detection {
                target: Target::Landmark(7),
                bearing: -1.0,
                distance: 300.0,
            },
        ];
        for round in 0..20 {
            let odo = Odometry {
                delta: Motion::from_degrees(10.0, 0.0, 5.0),
                fraction: 1.0 / 12.0,
            };
            f.update(Some(&odo), &weird, &mut rng);
            assert_sane(f.as_ref());
            for d in &weird {
                f.update(Some(&odo), std::slice::from_ref(d), &mut rng);
                assert_sane(f.as_ref());
            }
            let nan_odo = Odometry {
                delta: Motion::new(f64::NAN, 0.0, 0.0),
                fraction: 0.5,
            };
            f.update(Some(&nan_odo), &weird[..0], &mut rng);
            assert_sane(f.as_ref());
            let inf_odo = Odometry {
                delta: Motion::new(0.0, 1e300, f64::INFINITY),
                fraction: f64::NAN,
            };
            f.update(Some(&inf_odo), &weird[round % 3..round % 3 + 1], &mut rng);
            assert_sane(f.as_ref());
        }
        // contradictory detections eliminate every particle of uniform MCL (standard MCL only
        // down-weights them); malformed ones never reach the particles
        if kind == FilterKind::UNIFORM {
            assert!(f.stats().resets > 0);
        }
        assert!(f.stats().rejected_observations.total() > 0);
        assert!(f.stats().rejected_controls.non_finite > 0);
        // replacing the set with invalid particles falls back to a uniform set
        f.set_particles(
            &[Pose::new(f64::NAN, 0.0, 0.0), Pose::new(5000.0, 0.0, 0.0)],
            &mut rng,
        );
        assert_sane(f.as_ref());
        assert_eq!(f.particles().len(), 500);
        let kept = f.set_particles(
            &[Pose::new(0.0, 0.0, 0.0), Pose::new(5000.0, 0.0, 0.0)],
            &mut rng,
        );
        assert_eq!(kept, 1);
        assert_sane(f.as_ref());
    }
}

#[test]
fn collisions_stop_the_robot_and_are_counted() {
    let world = World::default();
    let start = Pose::from_degrees(0.0, 0.0, 90.0); // facing the +y wall
    let mut sim = Simulator::new(&world, start, 1).unwrap();
    let f100 = world.actions.index_of("F100").unwrap();
    let mut odo_sum = 0.0;
    for _ in 0..20 {
        sim.step(Some(f100), |fr| odo_sum += fr.odometry.delta.dx);
        assert!(world.field.is_pose_free(&sim.pose()));
    }
    assert!(
        (odo_sum - 2000.0).abs() < 1e-6,
        "odometry reports the command: {odo_sum}"
    );
    // heading noise may tilt the path, but the robot ends pressed against the wall (its disc
    // touching y = half_width)
    let wall = world.field.half_width() - world.field.robot_radius();
    assert!(
        sim.pose().y > wall - 1.0 && sim.pose().y <= wall + 1e-9,
        "{:?}",
        sim.pose()
    );
    assert!(sim.collisions() >= 3, "{}", sim.collisions());
    // standing still never collides
    let c = sim.collisions();
    sim.step(None, |_| {});
    assert_eq!(sim.collisions(), c);
}

fn world_with(collision: CollisionModel) -> World {
    WorldConfig {
        collision,
        ..Default::default()
    }
    .check()
    .unwrap()
}

/// Runs `n` times `action` from `start`; returns the end pose, the collisions, the summed
/// odometry (dx, dy) and the summed realised turn, checking that every frame's true pose is free.
fn drive(
    world: &World,
    start: Pose,
    action: &str,
    n: usize,
    seed: u64,
) -> (Pose, u64, f64, f64, f64) {
    let mut sim = Simulator::new(world, start, seed).unwrap();
    let a = world.actions.index_of(action).unwrap();
    let (mut ox, mut oy, mut turn) = (0.0, 0.0, 0.0);
    for _ in 0..n {
        let before = sim.collisions();
        let out = sim.step(Some(a), |fr| {
            ox += fr.odometry.delta.dx;
            oy += fr.odometry.delta.dy;
            assert!(
                world.field.is_pose_free(&fr.true_pose) && fr.true_pose.is_finite(),
                "{:?}",
                fr.true_pose
            );
        });
        assert!(
            sim.collisions() - before <= 1,
            "at most one collision per action"
        );
        assert_eq!(out.collided, sim.collisions() > before);
        assert_eq!(out.pose, sim.pose());
        turn += out.realised.dtheta;
    }
    (sim.pose(), sim.collisions(), ox, oy, turn)
}

#[test]
fn slide_keeps_the_motion_along_the_wall() {
    let stop = world_with(CollisionModel::Stop);
    let slide = world_with(CollisionModel::Slide);
    assert_eq!(World::default().collision, CollisionModel::Stop);
    // the robot centre's limits: its disc touching a side wall or an end wall
    let wall_y = stop.field.half_width() - stop.field.robot_radius();
    let wall_x = stop.field.half_length() - stop.field.robot_radius();
    // (start 30 mm from the wall, action, which coordinate grows along the wall)
    let cases = [
        (Pose::from_degrees(-800.0, wall_y - 30.0, 45.0), "F100", 'x'), // diagonally into the +y wall
        (Pose::from_degrees(-800.0, wall_y - 30.0, 0.0), "FL70", 'x'), // forward-left into the +y wall
        (Pose::from_degrees(-800.0, -wall_y + 30.0, 0.0), "FR70", 'x'), // forward-right into the -y wall
        (
            Pose::from_degrees(-wall_x + 30.0, 400.0, 135.0),
            "F100",
            'y',
        ), // into the -x end wall, beside the goal
    ];
    for (start, action, along) in cases {
        for seed in 0..5 {
            let (ps, cs, oxs, oys, _) = drive(&stop, start, action, 10, seed);
            let (pl, cl, oxl, oyl, turn) = drive(&slide, start, action, 10, seed);
            let (gs, gl) = match along {
                'x' => (ps.x - start.x, pl.x - start.x),
                _ => (ps.y - start.y, pl.y - start.y),
            };
            println!(
                "{action} from {start:?} seed {seed}: stop {ps:?} ({cs} collisions), slide {pl:?} ({cl} collisions)"
            );
            assert!(
                gl > gs + 400.0,
                "{action} seed {seed}: slide {gl:.0} mm vs stop {gs:.0} mm along the wall"
            );
            // the robot ends pressed against the wall it slid along
            let pressed = match along {
                'x' => pl.y.abs() > wall_y - 1.0 && pl.y.abs() <= wall_y + 1e-9,
                _ => pl.x < -wall_x + 1.0 && pl.x >= -wall_x - 1e-9,
            };
            assert!(pressed, "{action} seed {seed}: {pl:?}");
            // every action ran into the wall: one collision each, in both models
            assert_eq!(cl, 10);
            assert_eq!(cs, 10);
            // the sliding robot turns by the whole realised turn (the stopped one does not);
            // odometry reports the command in both
            assert!(
                rtqmdp_world::wrap_angle(pl.theta - start.theta - turn).abs() < 1e-9,
                "{pl:?}"
            );
            assert_eq!((oxs, oys), (oxl, oyl));
            let m = stop
                .actions
                .get(stop.actions.index_of(action).unwrap())
                .motion;
            assert!((oxl - 10.0 * m.dx).abs() < 1e-6 && (oyl - 10.0 * m.dy).abs() < 1e-6);
        }
    }
}

#[test]
fn slide_is_the_same_as_stop_until_the_first_collision() {
    let stop = world_with(CollisionModel::Stop);
    let slide = world_with(CollisionModel::Slide);
    let script = ["F100", "TL30", "FL70", "B100", "R80", "F100L15"];
    let start = Pose::from_degrees(0.0, 0.0, 20.0);
    let mut a = Simulator::new(&stop, start, 4).unwrap();
    let mut b = Simulator::new(&slide, start, 4).unwrap();
    for name in script.iter().cycle().take(30) {
        let i = stop.actions.index_of(name).unwrap();
        let (mut fa, mut fb) = (vec![], vec![]);
        let oa = a.step(Some(i), |fr| {
            fa.push((fr.true_pose, fr.detections.to_vec()))
        });
        let ob = b.step(Some(i), |fr| {
            fb.push((fr.true_pose, fr.detections.to_vec()))
        });
        assert!(!oa.collided && !ob.collided);
        assert_eq!(oa, ob);
        assert_eq!(fa, fb);
    }
}

#[test]
fn sliding_robot_stays_free_everywhere() {
    // random walks hugging the walls, corner cuts and goal mouths included
    let slide = world_with(CollisionModel::Slide);
    let mut rng = rng_from_seed(77, 3);
    let starts = [
        Pose::from_degrees(1900.0, 1100.0, 30.0),
        Pose::from_degrees(-1900.0, -1100.0, -150.0),
        Pose::from_degrees(1990.0, 250.0, 0.0),
        Pose::from_degrees(-1990.0, -250.0, 180.0),
        Pose::from_degrees(0.0, 1200.0, 90.0),
    ];
    let mut total = 0;
    for (k, start) in starts.into_iter().enumerate() {
        let mut sim = Simulator::new(&slide, start, k as u64).unwrap();
        for _ in 0..200 {
            let a = rand::RngExt::random_range(&mut rng, 0..slide.actions.len());
            let c = sim.collisions();
            sim.step(Some(a), |fr| {
                assert!(
                    slide.field.is_pose_free(&fr.true_pose) && fr.true_pose.is_finite(),
                    "{:?}",
                    fr.true_pose
                )
            });
            assert!(sim.collisions() - c <= 1);
        }
        total += sim.collisions();
    }
    assert!(total > 0);
}

#[test]
fn collision_model_is_read_from_toml() {
    let c: WorldConfig = toml::from_str("collision = \"slide\"").unwrap();
    assert_eq!(c.collision, CollisionModel::Slide);
    assert_eq!(c.check().unwrap().collision, CollisionModel::Slide);
    // old files without the key still load, as stop
    let old: WorldConfig = toml::from_str("action_duration = 0.5").unwrap();
    assert_eq!(old.collision, CollisionModel::Stop);
    assert_eq!(old, WorldConfig::default());
    assert!(toml::from_str::<WorldConfig>("collision = \"bounce\"").is_err());
    let back: WorldConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
    assert_eq!(back, c);
}

#[test]
fn camera_frames_timing_and_panning() {
    let world = World::default();
    let mut sim = Simulator::new(&world, Pose::from_degrees(0.0, 0.0, 0.0), 3).unwrap();
    let mut times = vec![];
    let mut pans = vec![];
    let mut seen = [0usize; 8];
    for _ in 0..40 {
        sim.step(None, |fr| {
            times.push(fr.t_s);
            pans.push(fr.pan);
            for d in fr.detections {
                if let Target::Landmark(i) = d.target {
                    seen[i] += 1;
                    let l = &world.landmarks[i];
                    let (b, dist) = fr.true_pose.bearing_distance(l.x, l.y);
                    assert!(
                        (rtqmdp_world::wrap_angle(b - fr.pan)).abs()
                            <= world.camera.half_fov + 1e-12
                    );
                    assert!(dist <= world.camera.far_range);
                    assert!(rtqmdp_world::wrap_angle(d.bearing - b).abs() < 0.5);
                }
            }
        });
    }
    assert_eq!(times.len(), 40 * 12);
    assert!((times[11] - 0.5).abs() < 1e-12 && (times[0] - 0.5 / 12.0).abs() < 1e-12);
    let max_pan = pans.iter().cloned().fold(f64::MIN, f64::max);
    let min_pan = pans.iter().cloned().fold(f64::MAX, f64::min);
    assert!(max_pan > 79f64.to_radians() && max_pan <= 80f64.to_radians() + 1e-12);
    assert!(min_pan < -79f64.to_radians());
    // facing +x from the centre, the head sweeps over the own-goal side only
    assert!(seen[0] > 0 && seen[1] > 0 && seen[6] > 0 && seen[2] > 0 && seen[3] > 0);
    assert_eq!(seen[4] + seen[5] + seen[7], 0);
}

#[test]
fn head_tracks_a_visible_ball() {
    let world = World::default();
    let mut sim = Simulator::new(&world, Pose::from_degrees(1500.0, 0.0, 180.0), 3).unwrap();
    sim.set_ball(Some((1000.0, 300.0)));
    sim.set_head(HeadMode::TrackBall);
    let mut balls = 0;
    sim.step(None, |fr| {
        balls += fr
            .detections
            .iter()
            .filter(|d| d.target == Target::Ball)
            .count()
    });
    assert!(balls >= 8, "{balls}");
}

#[test]
fn outputs_are_written() {
    let world = World::default();
    let dir = tempfile::tempdir().unwrap();
    let s = LocalizeScenario {
        seed: 1,
        duration_s: 2.0,
        snapshot_times_s: vec![0.0, 2.0],
        ..Default::default()
    };
    let run = localize::run(&s, &world).unwrap();
    let files = localize::write_outputs(&run, &world, dir.path()).unwrap();
    assert_eq!(files.len(), 5);
    let csv = std::fs::read_to_string(dir.path().join("localize.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), localize::CSV_HEADER);
    assert_eq!(lines.count(), 1 + 4 * 12);
    assert!(files.iter().all(|f| f.exists()));
    assert!(
        std::fs::read_dir(dir.path()).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .contains(".tmp"))
    );
}

#[test]
fn scenario_round_trips_through_toml_and_rejects_unknown_actions() {
    let s = LocalizeScenario {
        script: vec!["F100".into(), "nope".into()],
        ..Default::default()
    };
    let t = toml::to_string(&s).unwrap();
    let back: LocalizeScenario = toml::from_str(&t).unwrap();
    assert_eq!(back, s);
    let d: LocalizeScenario = toml::from_str("seed = 5").unwrap();
    assert_eq!(d.seed, 5);
    assert!(toml::from_str::<LocalizeScenario>("sed = 5").is_err());
    let err = localize::run(&s, &World::default()).unwrap_err();
    assert!(err.to_string().contains("script[1]"), "{err}");
}

#[test]
fn bad_scenarios_are_refused_naming_the_field() {
    let world = World::default();
    for (s, field) in [
        (
            LocalizeScenario {
                duration_s: 1e12,
                ..Default::default()
            },
            "duration_s",
        ),
        (
            LocalizeScenario {
                duration_s: f64::NAN,
                ..Default::default()
            },
            "duration_s",
        ),
        (
            LocalizeScenario {
                duration_s: -1.0,
                ..Default::default()
            },
            "duration_s",
        ),
        (
            LocalizeScenario {
                ball: Some([f64::NAN, 0.0]),
                ..Default::default()
            },
            "ball",
        ),
        (
            LocalizeScenario {
                particles: Some(0),
                ..Default::default()
            },
            "particles",
        ),
        (
            LocalizeScenario {
                particles: Some(100_000_000_000),
                ..Default::default()
            },
            "particles",
        ),
        (
            LocalizeScenario {
                kidnap: Some(localize::Kidnap {
                    at_s: f64::NAN,
                    to: None,
                }),
                ..Default::default()
            },
            "kidnap.at_s",
        ),
        (
            LocalizeScenario {
                snapshot_times_s: vec![0.0, f64::NAN],
                ..Default::default()
            },
            "snapshot_times_s",
        ),
        (
            LocalizeScenario {
                start: Some(PoseDeg {
                    x: 0.0,
                    y: 5000.0,
                    theta: 0.0,
                }),
                ..Default::default()
            },
            "free",
        ),
    ] {
        let e = match localize::run(&s, &world) {
            Ok(_) => panic!("accepted a scenario with a bad {field}"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains(field), "{e}");
    }
}
