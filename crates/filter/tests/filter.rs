//! Tests of the generic filter and the pose parts.

use rtqmdp_filter::*;
use rtqmdp_world::{Detection, Motion, Odometry, Pose, Target, World, rng_from_seed, wrap_angle};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;
thread_local! { static ALLOCS: Cell<u64> = const { Cell::new(0) }; }
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static A: Counting = Counting;
fn allocs() -> u64 {
    ALLOCS.with(|c| c.get())
}

fn detection(world: &World, truth: &Pose, i: usize) -> Detection {
    let l = &world.landmarks[i];
    let (b, d) = truth.bearing_distance(l.x, l.y);
    Detection {
        target: Target::Landmark(i),
        bearing: b,
        distance: d,
    }
}

#[test]
fn systematic_resampling_is_proportional() {
    let mut rng = rng_from_seed(1, 0);
    let w = [0.5, 0.0, 0.25, 0.25];
    let mut out = Vec::with_capacity(1000);
    Systematic { threshold: 1.0 }.resample(&w, 1000, &mut out, &mut rng);
    let count = |k| out.iter().filter(|&&i| i == k).count();
    assert_eq!(out.len(), 1000);
    assert!((count(0) as i64 - 500).abs() <= 1);
    assert_eq!(count(1), 0);
    assert!((count(2) as i64 - 250).abs() <= 1);
    assert!((effective_sample_size(&[0.25; 4]) - 4.0).abs() < 1e-12);
    assert!(!Systematic { threshold: 1.0 }.should_resample(&[0.25; 4], 4));
    assert!(Systematic { threshold: 1.0 }.should_resample(&[0.25; 4], 5));
    assert!(Systematic { threshold: 0.5 }.should_resample(&[0.97, 0.01, 0.01, 0.01], 4));
}

#[test]
fn estimate_uses_a_circular_mean() {
    let ps = [
        Pose::from_degrees(0.0, 0.0, 175.0),
        Pose::from_degrees(100.0, 0.0, -175.0),
    ];
    let e = PoseEstimate::from_particles(&ps, &[1.0, 1.0]).unwrap();
    assert!(
        (e.mean.theta_deg().abs() - 180.0).abs() < 1e-9,
        "{}",
        e.mean.theta_deg()
    );
    assert!((e.std_theta.to_degrees() - 5.0).abs() < 1e-9);
    assert!((e.mean.x - 50.0).abs() < 1e-12 && (e.std_x - 50.0).abs() < 1e-12);
    assert!((e.cov[0][0] - 2500.0).abs() < 1e-9);
    let e = PoseEstimate::from_particles(&ps, &[3.0, 1.0]).unwrap();
    assert!((e.mean.x - 25.0).abs() < 1e-12);
    assert!(PoseEstimate::from_particles(&ps, &[0.0, f64::NAN]).is_none());
}

#[test]
fn gate_eliminates_exactly_the_inconsistent_particles() {
    let world = World::default();
    let gate = LandmarkGate::new(LandmarkSensor::from_world(&world, 3.0), 3.0, 50);
    let truth = Pose::from_degrees(1000.0, 0.0, 0.0);
    let o = detection(&world, &truth, 6); // own goal, 1100 mm ahead
    assert_eq!(gate.factor(&truth, &o), 1.0);
    // bearing 14° off is inside ±15°, 16° off is not
    assert_eq!(gate.factor(&Pose::from_degrees(1000.0, 0.0, 14.0), &o), 1.0);
    assert_eq!(gate.factor(&Pose::from_degrees(1000.0, 0.0, 16.0), &o), 0.0);
    // distance: d_obs = 1100 is consistent with true d in [1100/1.45, 1100/0.55]
    assert_eq!(
        gate.factor(
            &Pose::from_degrees(2100.0 - 1100.0 / 1.45 - 1.0, 0.0, 0.0),
            &o
        ),
        1.0
    );
    assert_eq!(
        gate.factor(
            &Pose::from_degrees(2100.0 - 1100.0 / 1.45 + 1.0, 0.0, 0.0),
            &o
        ),
        0.0
    );
    assert_eq!(
        gate.factor(
            &Pose::from_degrees(2100.0 - 1100.0 / 0.55 + 1.0, 0.0, 0.0),
            &o
        ),
        1.0
    );
    assert_eq!(
        gate.factor(
            &Pose::from_degrees(2100.0 - 1100.0 / 0.55 - 1.0, 0.0, 0.0),
            &o
        ),
        0.0
    );
    // reset particles are consistent and free
    let support = FreeSpace {
        field: world.field.clone(),
    };
    let mut rng = rng_from_seed(2, 0);
    for _ in 0..2000 {
        let p = gate.sample_consistent(&o, &support, &mut rng).unwrap();
        assert!(world.field.is_pose_free(&p));
        assert_eq!(gate.factor(&p, &o), 1.0, "{p:?}");
    }
}

#[test]
fn reset_when_every_particle_is_inconsistent() {
    let world = World::default();
    let mut rng = rng_from_seed(3, 0);
    let mut f = uniform_mcl(&world, &FilterParams::default(), 300, &mut rng);
    f.set_particles(&[Pose::from_degrees(-1500.0, 0.0, 0.0)], &mut rng);
    let truth = Pose::from_degrees(1200.0, 300.0, 20.0);
    let o = detection(&world, &truth, 6);
    f.update(None, &[o], &mut rng);
    assert_eq!(f.stats().resets, 1);
    assert_eq!(f.particles().len(), 300);
    let gate = LandmarkGate::new(LandmarkSensor::from_world(&world, 3.0), 3.0, 50);
    let consistent = f
        .particles()
        .iter()
        .filter(|p| gate.factor(p, &o) == 1.0)
        .count();
    assert!(consistent >= 290, "{consistent}");
}

#[test]
fn expansion_resetting_widens_a_cloud_that_is_a_little_off_before_it_resets() {
    let world = World::default();
    assert!(
        FilterParams::of(&world).unwrap().uniform_expansion.is_on(),
        "on by default"
    );
    let truth = Pose::from_degrees(1200.0, 300.0, 20.0);
    // find a landmark and a pose within the expansion radii of the truth (≤ 90 mm, ≤ 11°)
    // that the gate refuses: a one-pose cloud that is a little off
    let gate = LandmarkGate::new(LandmarkSensor::from_world(&world, 3.0), 3.0, 50);
    let (off, i) = (0..world.landmarks.len())
        .flat_map(|i| {
            [(90.0, 0.0), (0.0, 90.0), (-90.0, 0.0), (0.0, -90.0)]
                .into_iter()
                .flat_map(move |(dx, dy)| {
                    [11.0, -11.0].into_iter().map(move |dt: f64| {
                        let off =
                            Pose::new(truth.x + dx, truth.y + dy, truth.theta + dt.to_radians());
                        (off, i)
                    })
                })
        })
        .find(|(off, i)| gate.factor(off, &detection(&world, &truth, *i)) == 0.0)
        .expect("a landmark that refuses a pose a little off");
    let o = detection(&world, &truth, i);
    let mut rng = rng_from_seed(3, 0);
    let mut f = uniform_mcl(&world, &FilterParams::default(), 300, &mut rng);
    f.set_particles(&vec![off; 300], &mut rng);
    f.update(None, &[o], &mut rng);
    let st = f.stats();
    assert_eq!((st.expansions, st.resets), (1, 0), "{st:?}");
    // every particle is consistent and within the radii of where the cloud was
    let e = FilterParams::default().uniform_expansion;
    for p in f.particles() {
        assert_eq!(gate.factor(p, &o), 1.0);
        assert!((p.x - off.x).hypot(p.y - off.y) <= e.xy + 1e-9, "{p:?}");
        assert!(
            wrap_angle(p.theta - off.theta).abs() <= e.theta + 1e-9,
            "{p:?}"
        );
    }
    // without it, the same update resets from the detection: the cloud spreads along it
    let mut c = rtqmdp_world::WorldConfig::default();
    let mut s = FilterSettings::default();
    s.uniform_expansion.xy = 0.0;
    s.uniform_expansion.theta = 0.0;
    s.store(&mut c);
    let plain = c.check().unwrap();
    let mut rng = rng_from_seed(3, 0);
    let mut f = uniform_mcl(&plain, &FilterParams::of(&plain).unwrap(), 300, &mut rng);
    f.set_particles(&vec![off; 300], &mut rng);
    f.update(None, &[o], &mut rng);
    assert_eq!((f.stats().expansions, f.stats().resets), (0, 1));
    let far = f
        .particles()
        .iter()
        .filter(|p| (p.x - off.x).hypot(p.y - off.y) > 500.0)
        .count();
    assert!(far > 100, "{far} of 300 far from the old cloud");
}

#[test]
fn particles_in_walls_are_replaced() {
    let world = World::default();
    let mut rng = rng_from_seed(4, 0);
    let mut f = uniform_mcl(&world, &FilterParams::default(), 200, &mut rng);
    let near_wall: Vec<Pose> = (0..200)
        .map(|i| Pose::from_degrees(-1000.0 + i as f64, 1200.0, 90.0))
        .collect();
    f.set_particles(&near_wall, &mut rng);
    let odo = Odometry {
        delta: Motion::from_degrees(100.0, 0.0, 0.0),
        fraction: 1.0,
    };
    f.update(Some(&odo), &[], &mut rng);
    assert_eq!(f.particles().len(), 200);
    assert!(f.particles().iter().all(|p| world.field.is_pose_free(p)));
}

#[test]
fn steady_state_updates_do_not_allocate() {
    let world = World::default();
    for kind in [FilterKind::UNIFORM, FilterKind::STANDARD] {
        let mut rng = rng_from_seed(5, 0);
        let mut f = kind.build(&world, 1000, &mut rng).unwrap();
        let mut truth = Pose::from_degrees(1500.0, -300.0, 170.0);
        f.set_particles(&[truth], &mut rng);
        let m = Motion::from_degrees(100.0, 0.0, 0.0);
        let odo = Odometry {
            delta: m.segment(0.0, 1.0 / 12.0),
            fraction: 1.0 / 12.0,
        };
        let frame = |t: &Pose| {
            [
                detection(&world, t, 2),
                detection(&world, t, 7),
                detection(&world, t, 3),
            ]
        };
        for _ in 0..10 {
            let obs = frame(&truth);
            f.update(Some(&odo), &obs, &mut rng);
            truth = truth.compose(&odo.delta);
        }
        let obs = frame(&truth);
        let before = allocs();
        for i in 0..200 {
            let o = if i % 2 == 0 { &obs[..2] } else { &obs[..0] };
            f.update(Some(&odo), o, &mut rng);
        }
        // inconsistent detections and resets must not allocate either
        let bad = [Detection {
            target: Target::Landmark(0),
            bearing: 3.0,
            distance: 100.0,
        }];
        f.update(Some(&odo), &bad, &mut rng);
        assert_eq!(allocs() - before, 0, "{kind:?} allocated during updates");
        if kind == FilterKind::UNIFORM {
            assert!(f.stats().resets >= 1);
        }
    }
}

#[test]
fn fig6_square_belief() {
    let world = World::default();
    let mut rng = rng_from_seed(6, 0);
    let mut out = Vec::new();
    let truth = Pose::from_degrees(2000.0, -1000.0, 0.0);
    scatter_square(&truth, 250.0, 1000, &world.field, &mut rng, &mut out);
    assert!(out.len() < 1000 && out.len() > 300, "{}", out.len()); // the corner cut and x ≤ 2000 clip it
    assert!(
        out.iter()
            .all(|p| world.field.is_pose_free(p) && p.theta == truth.theta)
    );
    assert!(
        out.iter()
            .all(|p| (p.x - truth.x).abs() <= 250.0 && (p.y - truth.y).abs() <= 250.0)
    );
    scatter_square(
        &Pose::from_degrees(2200.0, 0.0, 0.0),
        0.0,
        1000,
        &world.field,
        &mut rng,
        &mut out,
    );
    assert_eq!(out.len(), 1000);
    let mut f = uniform_mcl(&world, &FilterParams::default(), 1000, &mut rng);
    assert_eq!(f.set_particles(&out, &mut rng), 1000);
    assert!((f.estimate().mean.x - 2200.0).abs() < 1e-9);
}

#[test]
fn malformed_inputs_are_screened_out_and_counted_by_reason() {
    let world = World::default();
    let mut rng = rng_from_seed(9, 0);
    for kind in [FilterKind::UNIFORM, FilterKind::STANDARD] {
        let mut f = kind.build(&world, 200, &mut rng).unwrap();
        let truth = Pose::from_degrees(1200.0, 300.0, 20.0);
        let start: Vec<Pose> = (0..200)
            .map(|i| Pose::from_degrees(1100.0 + i as f64, 300.0, 20.0))
            .collect();
        f.set_particles(&start, &mut rng);
        let before = f.particles().to_vec();
        let good = detection(&world, &truth, 6);
        let max_d = LandmarkSensor::from_world(&world, 3.0).max_distance;
        let bad = [
            Detection {
                bearing: f64::NAN,
                ..good
            },
            Detection {
                distance: f64::INFINITY,
                ..good
            },
            Detection {
                distance: -5.0,
                ..good
            },
            Detection {
                distance: 0.0,
                ..good
            },
            Detection {
                distance: max_d * 1.01,
                ..good
            },
            Detection {
                bearing: 3.5,
                ..good
            },
            Detection {
                target: Target::Landmark(world.landmarks.len()),
                ..good
            },
            Detection {
                target: Target::Landmark(usize::MAX),
                ..good
            },
        ];
        let ball = Detection {
            target: Target::Ball,
            ..good
        };
        f.update(None, &bad, &mut rng);
        f.update(None, &[ball], &mut rng);
        // nothing reached the particles: no elimination, no reset, no resampling
        assert_eq!(f.particles(), &before[..], "{kind:?}");
        let s = f.stats();
        assert_eq!(s.observations, 0);
        assert_eq!(s.ignored_observations, 1);
        assert_eq!(
            s.rejected_observations,
            RejectionCounts {
                non_finite: 2,
                out_of_range: 4,
                unknown_target: 2
            }
        );
        assert_eq!((s.resets, s.resamples), (0, 0));

        let step = Odometry {
            delta: Motion::from_degrees(10.0, 0.0, 0.0),
            fraction: 1.0 / 12.0,
        };
        let bad_odometry = [
            Odometry {
                delta: Motion::new(f64::NAN, 0.0, 0.0),
                ..step
            },
            Odometry {
                delta: Motion::new(0.0, 0.0, f64::INFINITY),
                ..step
            },
            Odometry {
                fraction: f64::NAN,
                ..step
            },
            Odometry {
                fraction: 0.0,
                ..step
            },
            Odometry {
                fraction: 1.5,
                ..step
            },
            Odometry {
                delta: Motion::new(0.0, 0.0, 4.0),
                ..step
            },
            Odometry {
                delta: Motion::new(1e7, 0.0, 0.0),
                ..step
            },
        ];
        for u in &bad_odometry {
            f.update(Some(u), &[], &mut rng);
        }
        assert_eq!(
            f.particles(),
            &before[..],
            "{kind:?}: a refused control moved the particles"
        );
        let s = f.stats();
        assert_eq!(
            s.rejected_controls,
            RejectionCounts {
                non_finite: 3,
                out_of_range: 4,
                unknown_target: 0
            }
        );
        assert_eq!((s.controls, s.uniform_resets), (0, 0));
        // good inputs still work afterwards
        f.update(Some(&step), &[good], &mut rng);
        let s = f.stats();
        assert_eq!((s.controls, s.observations), (1, 1));
        let e = f.estimate();
        assert!(
            e.mean.x.is_finite() && (e.mean.x - 1200.0).abs() < 300.0,
            "{e:?}"
        );
    }
}

/// The spread-scaled kernel (a regularised particle filter's): before a resampling its σ per
/// axis becomes the factor times the cloud's standard deviation; a fixed jitter keeps its σ.
#[test]
fn spread_scaled_jitter_follows_the_cloud() {
    let cloud: Vec<Pose> = (0..100)
        .map(|i| {
            Pose::new(
                1000.0 + (i % 10) as f64 * 20.0,
                -500.0 + (i / 10) as f64 * 40.0,
                0.1 * ((i % 5) as f64 - 2.0),
            )
        })
        .collect();
    let w = vec![0.01; 100];
    let e = PoseEstimate::from_particles(&cloud, &w).unwrap();
    let mut k = Jitter::scaled_to_spread(0.5, false);
    assert_eq!(k.current_sigmas(), [0.0; 3]);
    k.prepare(&cloud, &w);
    let [sx, sy, st] = k.current_sigmas();
    assert!(
        (sx - 0.5 * e.std_x).abs() < 1e-9
            && (sy - 0.5 * e.std_y).abs() < 1e-9
            && (st - 0.5 * e.std_theta).abs() < 1e-12
    );
    assert!(sy > sx, "the kernel is wider along the wider axis");
    let mut f = Jitter::fixed(80.0, 0.1, true);
    f.prepare(&cloud, &w);
    assert_eq!(f.current_sigmas(), [80.0, 80.0, 0.1]);
    // the jittered particles spread by about the kernel's σ
    let world = World::default();
    let support = FreeSpace {
        field: world.field.clone(),
    };
    let mut rng = rng_from_seed(4, 0);
    let mut dy = Vec::new();
    for _ in 0..4000 {
        let mut p = Pose::new(0.0, 0.0, 0.0);
        k.postprocess(&mut p, true, &support, &mut rng);
        dy.push(p.y);
    }
    let var = dy.iter().map(|v| v * v).sum::<f64>() / dy.len() as f64;
    assert!(
        (var.sqrt() / sy - 1.0).abs() < 0.05,
        "std {} against sigma {sy}",
        var.sqrt()
    );
}

/// The filter's section reads where users write it (`[filter]` of a world file,
/// `[world.filter]` of a task configuration), and its errors name the key.
#[test]
fn the_filter_section_reads_from_the_world_and_names_bad_keys() {
    let c: rtqmdp_world::WorldConfig = toml::from_str(
        "[filter]\nkind = \"standard\"\nparticles = 300\ngate_sigmas = 2.5\n\
         [filter.uniform_jitter]\nxy = 80.0\ntheta = 8.0\nduplicates_only = true\n",
    )
    .unwrap();
    let world = c.check().unwrap();
    let p = FilterParams::of(&world).unwrap();
    assert_eq!((p.kind, p.particles, p.gate_sigmas), ("standard", 300, 2.5));
    assert!((p.uniform_jitter.sigma_theta - 8f64.to_radians()).abs() < 1e-15);
    assert_eq!(p.standard_jitter, FilterParams::default().standard_jitter);
    // an empty section is every default; storing the defaults reads them back
    assert_eq!(
        FilterParams::of(&World::default()).unwrap(),
        FilterParams::default()
    );
    let mut c = rtqmdp_world::WorldConfig::default();
    FilterSettings::default().store(&mut c);
    assert_eq!(
        FilterSettings::of_config(&c).unwrap(),
        FilterSettings::default()
    );

    let path = |s: FilterSettings| match s.check().unwrap_err() {
        FilterError::Invalid { path, .. } => path,
        e => panic!("{e}"),
    };
    let bad = |f: fn(&mut FilterSettings)| {
        let mut s = FilterSettings::default();
        f(&mut s);
        path(s)
    };
    assert_eq!(bad(|s| s.particles = 0), "filter.particles");
    assert_eq!(bad(|s| s.particles = MAX_PARTICLES + 1), "filter.particles");
    assert_eq!(bad(|s| s.ess_threshold = 2.0), "filter.ess_threshold");
    assert_eq!(bad(|s| s.gate_sigmas = f64::NAN), "filter.gate_sigmas");
    assert_eq!(bad(|s| s.kind = "kalman".into()), "filter.kind");
    assert_eq!(bad(|s| s.lidar.z_rand = 0.0), "filter.lidar.z_rand");
    assert_eq!(
        bad(|s| s.uniform_expansion.theta = -1.0),
        "filter.uniform_expansion.theta"
    );
    // an unknown key is refused when the section is read, naming it
    let c: rtqmdp_world::WorldConfig = toml::from_str("[filter]\ngate_sigma = 2.0\n").unwrap();
    let e = FilterSettings::of_config(&c).unwrap_err().to_string();
    assert!(e.contains("gate_sigma"), "{e}");
    // a bad section is an error of the build, not a panic
    let world = c.check().unwrap();
    let mut rng = rng_from_seed(1, 0);
    assert!(matches!(
        FilterKind::UNIFORM.build(&world, 10, &mut rng),
        Err(FilterError::Section { .. })
    ));
}

/// A registry value takes one more kind by one line; names stay unique.
#[test]
fn a_registry_takes_one_more_kind_and_refuses_a_second_of_a_name() {
    fn build(
        world: &World,
        p: &FilterParams,
        n: usize,
        rng: &mut rtqmdp_world::Rng64,
    ) -> Result<Box<dyn Localiser>, FilterError> {
        Ok(Box::new(uniform_mcl(world, p, n, rng)))
    }
    const AGAIN: FilterKind = FilterKind::new(&FilterSpec {
        name: "uniform-again",
        about: "uniform MCL under another name",
        on_map: false,
        build,
    });
    let mut filters = Filters::builtin();
    filters.register(AGAIN).unwrap();
    assert_eq!(filters.named("uniform-again").unwrap(), AGAIN);
    assert_eq!(filters.iter().count(), FilterKind::ALL.len() + 1);
    assert!(matches!(
        filters.register(AGAIN),
        Err(FilterError::Duplicate {
            name: "uniform-again"
        })
    ));
    assert!(
        FilterKind::named("uniform-again").is_err(),
        "the built-in list is unchanged"
    );
    let mut rng = rng_from_seed(2, 0);
    let f = AGAIN.build(&World::default(), 50, &mut rng).unwrap();
    assert_eq!(f.particles().len(), 50);
}

/// The recording sections of `[localisation]` are optional: absent from the defaults (so the
/// TOML every existing task shows is what it was), read and checked when written, and their
/// errors name the field.
#[test]
fn the_recording_sections_are_optional_named_and_absent_from_the_defaults() {
    let t = toml::Table::try_from(LidarFilterConfig::default()).unwrap();
    assert_eq!(t.len(), 18, "{t:?}");
    assert!(!t.contains_key("odometry") && !t.contains_key("adaptive"));
    let mut c = rtqmdp_world::WorldConfig::default();
    FilterSettings::default().store(&mut c);
    assert!(!c.filter.contains_key("lidar"));

    let l: LidarFilterConfig = toml::from_str(
        "max_beams = 60\n[odometry]\nalpha3 = 0.1\nupdate_min_d = 0.5\n\
         [adaptive]\nmax_particles = 3000\n",
    )
    .unwrap();
    l.check("localisation").unwrap();
    let o = l
        .odometry
        .as_ref()
        .unwrap()
        .check("localisation.odometry")
        .unwrap();
    assert_eq!((o.motion.alpha1, o.motion.alpha3), (0.2, 0.1));
    assert_eq!((o.gate.min_d, o.gate.min_a), (500.0, 0.2));
    let a = l
        .adaptive
        .as_ref()
        .unwrap()
        .check("localisation.adaptive")
        .unwrap();
    assert_eq!(
        (a.min_particles, a.max_particles, a.pf_err, a.pf_z),
        (500, 3000, 0.05, 0.99)
    );
    assert_eq!((a.bin_xy, a.bin_theta), (500.0, 10f64.to_radians()));
    // written back, the sections come back
    let back: LidarFilterConfig = toml::from_str(&toml::to_string(&l).unwrap()).unwrap();
    assert_eq!(back, l);
    // nav2's defaults
    let d = OdometryMotionConfig::default().check("o").unwrap();
    assert_eq!(
        d.motion,
        OdometryMotion {
            alpha1: 0.2,
            alpha2: 0.2,
            alpha3: 0.2,
            alpha4: 0.2
        }
    );
    assert_eq!((d.gate.min_d, d.gate.min_a), (250.0, 0.2));
    let d = AdaptiveCountConfig::default().check("a").unwrap();
    assert_eq!(
        (d.min_particles, d.max_particles, d.pf_err, d.pf_z),
        (500, 2000, 0.05, 0.99)
    );

    let path = |s: FilterSettings| match s.check().unwrap_err() {
        FilterError::Invalid { path, .. } => path,
        e => panic!("{e}"),
    };
    let odo = |f: fn(&mut OdometryMotionConfig)| {
        let mut o = OdometryMotionConfig::default();
        f(&mut o);
        let mut s = FilterSettings::default();
        s.lidar.odometry = Some(o);
        path(s)
    };
    assert_eq!(odo(|o| o.alpha2 = -0.1), "filter.lidar.odometry.alpha2");
    assert_eq!(odo(|o| o.alpha4 = f64::NAN), "filter.lidar.odometry.alpha4");
    assert_eq!(
        odo(|o| o.update_min_d = -1.0),
        "filter.lidar.odometry.update_min_d"
    );
    assert_eq!(
        odo(|o| o.update_min_a = 4.0),
        "filter.lidar.odometry.update_min_a"
    );
    let ada = |f: fn(&mut AdaptiveCountConfig)| {
        let mut a = AdaptiveCountConfig::default();
        f(&mut a);
        let mut s = FilterSettings::default();
        s.lidar.adaptive = Some(a);
        path(s)
    };
    assert_eq!(
        ada(|a| a.min_particles = 0),
        "filter.lidar.adaptive.min_particles"
    );
    assert_eq!(
        ada(|a| a.max_particles = 499),
        "filter.lidar.adaptive.max_particles"
    );
    assert_eq!(
        ada(|a| a.max_particles = MAX_PARTICLES + 1),
        "filter.lidar.adaptive.max_particles"
    );
    assert_eq!(ada(|a| a.pf_err = 0.0), "filter.lidar.adaptive.pf_err");
    assert_eq!(
        ada(|a| a.pf_z = f64::INFINITY),
        "filter.lidar.adaptive.pf_z"
    );
    // an unknown key inside a section is refused, naming it
    let e = toml::from_str::<LidarFilterConfig>("[odometry]\nalpha5 = 0.2\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("alpha5"), "{e}");
}

/// A 6 m × 4 m map at 0.1 m with one occupied column at x ∈ [1.0, 1.1) m, a 0.2 m disc.
fn wall_world() -> std::sync::Arc<rtqmdp_world::MapWorld> {
    use rtqmdp_world::{Occupancy, OccupancyMap};
    let map = OccupancyMap::from_fn(60, 40, 0.1, [0.0, 0.0], |ix, _| {
        if ix == 10 {
            Occupancy::Occupied
        } else {
            Occupancy::Free
        }
    });
    let obstacle = |o: Occupancy| o == Occupancy::Occupied;
    let space = rtqmdp_map::FreeSpaceMap::new(&map, obstacle, vec![(0.0, 0.2)]);
    let lidar = rtqmdp_map::LidarConfig::default().check("lidar").unwrap();
    std::sync::Arc::new(rtqmdp_world::MapWorld::new(map, space, lidar))
}

/// A lidar localiser opting into the recording parts: motion from two odometry poses,
/// KLD-sampling's particle count, deterministic for a seed, and no allocation once reserved.
#[test]
fn a_lidar_localiser_predicts_from_odometry_poses_and_adapts_its_count() {
    let map = wall_world();
    let world = World::default();
    let params = FilterParams::default();
    let exact = OdometryMotion {
        alpha1: 0.0,
        alpha2: 0.0,
        alpha3: 0.0,
        alpha4: 0.0,
    };
    let nav2 = OdometryMotionConfig::default()
        .check("odometry")
        .unwrap()
        .motion;
    let adaptive = AdaptiveCountConfig::default().check("adaptive").unwrap();
    let cloud: Vec<Pose> = (0..1000)
        .map(|i| {
            Pose::new(
                3000.0 + (i % 10) as f64 * 10.0,
                2000.0 + (i / 10 % 10) as f64 * 10.0,
                0.001 * (i % 50) as f64,
            )
        })
        .collect();
    let run = |seed: u64| {
        let mut rng = rng_from_seed(seed, 0);
        let mut f = LidarFilter::likelihood_field(&world, &map, &params, 1000, &mut rng);
        assert_eq!(f.set_particles(&cloud, &mut rng), 1000);
        // noise-free: each particle moves 0.3 m along its heading and turns 0.1 rad, whatever
        // the odometry frame (here rotated by 1 rad and shifted)
        let prev = Pose::new(-5000.0, 700.0, 1.0);
        let now = Pose::new(
            -5000.0 + 300.0 * 1f64.cos(),
            700.0 + 300.0 * 1f64.sin(),
            1.1,
        );
        assert!(f.predict_odometry(&exact, &prev, &now, &mut rng));
        for (p, q) in f.particles().iter().zip(&cloud) {
            let (s, c) = q.theta.sin_cos();
            assert!((p.x - (q.x + 300.0 * c)).abs() < 1e-5, "{p:?} from {q:?}");
            assert!((p.y - (q.y + 300.0 * s)).abs() < 1e-5);
            assert!(wrap_angle(p.theta - q.theta - 0.1).abs() < 1e-9);
        }
        // a concentrated cloud (inside one or two bins) resamples to min_particles
        let mut kld = KldResampler::new(adaptive);
        assert!(f.resample_adaptive(&mut kld, &mut rng));
        assert_eq!(f.particles().len(), 500);
        assert!(kld.occupied_bins() <= 2);
        assert!(f.weights().iter().all(|&w| w == 1.0 / 500.0));
        // with nav2's noise the cloud moves on; then spread over the whole map: the maximum
        assert!(f.predict_odometry(&nav2, &now, &prev, &mut rng));
        f.reset_uniform(&mut rng);
        assert!(f.resample_adaptive(&mut kld, &mut rng));
        assert_eq!(f.particles().len(), 2000);
        // a bad odometry pose moves nothing and is counted
        let before = f.particles().to_vec();
        let nan = Pose::new(f64::NAN, 0.0, 0.0);
        assert!(!f.predict_odometry(&nav2, &prev, &nan, &mut rng));
        assert_eq!(f.particles(), &before[..]);
        assert_eq!(f.stats().rejected_controls.non_finite, 1);

        // steady state: odometry, a scan, adaptive resampling; no allocation
        let scan = rtqmdp_world::Scan {
            ranges: (0..map.lidar.beams())
                .map(|k| 0.5 + (k % 13) as f64 * 0.2)
                .collect(),
        };
        let mut gate = OdometryMotionConfig::default()
            .check("odometry")
            .unwrap()
            .gate;
        let mut pose = Pose::new(0.0, 0.0, 0.0);
        assert!(f.filter.observe(&scan, &mut rng));
        f.resample_adaptive(&mut kld, &mut rng);
        let mut counts = Vec::with_capacity(64);
        let allocated = allocs();
        let mut updates = 0;
        for i in 0..60 {
            pose = Pose::new(pose.x + 40.0, pose.y, pose.theta + 0.01 * (i % 3) as f64);
            if let Some(last) = gate.pass(&pose) {
                f.filter.count_update();
                f.predict_odometry(&nav2, &last, &pose, &mut rng);
                f.filter.observe(&scan, &mut rng);
                f.resample_adaptive(&mut kld, &mut rng);
                updates += 1;
                counts.push(f.particles().len());
            }
        }
        assert_eq!(allocs() - allocated, 0, "the recording's updates allocated");
        // 2.4 m travelled, a filter update about every 0.25 m
        assert!((8..=12).contains(&updates), "{updates}");
        assert!(
            counts.iter().all(|n| (500..=2000).contains(n)),
            "{counts:?}"
        );
        (f.particles().to_vec(), counts)
    };
    let a = run(3);
    assert_eq!(a, run(3));
    assert_ne!(a.0, run(4).0);
}

/// The map filters' contact rules (`docs/world.md`, "Recovery and global localisation on a
/// map, revised"): a particle driven into the wall stops at it (`stop`), is dropped (`drop`,
/// and `sensed` with a free reading: every particle contradicted, so the filter resets), and a
/// blocked reading drops the particles that moved freely.
#[test]
fn map_filters_stop_blocked_particles_and_read_the_bumper() {
    let map = wall_world();
    let world = World::default();
    // 0.5 m forward: from x = 1.5 m facing the wall (its face at x = 1.1 m, the disc's radius
    // 0.2 m) the footprint touches it at x = 1.3 m
    let forward = Odometry {
        delta: Motion::new(500.0, 0.0, 0.0),
        fraction: 1.0,
    };
    let facing = |n: usize| -> Vec<Pose> {
        (0..n)
            .map(|i| Pose::new(1500.0, 1000.0 + i as f64 * 2.0, std::f64::consts::PI))
            .collect()
    };
    let build = |rule: ContactRule, rng: &mut rtqmdp_world::Rng64| {
        let mut params = FilterParams::default();
        params.lidar.contact = rule;
        LidarFilter::likelihood_field(&world, &map, &params, 500, rng)
    };
    let mut rng = rng_from_seed(5, 0);

    let mut f = build(ContactRule::Stop, &mut rng);
    f.set_particles(&facing(500), &mut rng);
    f.update_frame(Some(&forward), &[], None, &mut rng);
    assert_eq!(f.stats().uniform_resets, 0);
    for p in f.particles() {
        assert!(map.is_pose_free(p), "{p:?}");
        assert!((1290.0..1400.0).contains(&p.x), "not at the wall: {p:?}");
    }

    // `drop` checks where a particle ends: the few whose noise carried them past the 0.1 m
    // wall survive (the rule's flaw), every other is dropped
    let mut f = build(ContactRule::Drop, &mut rng);
    f.set_particles(&facing(500), &mut rng);
    f.update_frame(Some(&forward), &[], None, &mut rng);
    if f.stats().uniform_resets == 0 {
        let mut survivors = f
            .particles()
            .iter()
            .zip(f.weights())
            .filter(|(_, w)| **w > 0.0);
        assert!(survivors.all(|(p, _)| p.x < 1000.0));
    }
    // a free reading that every particle contradicts is not used: they stop at the wall
    let mut f = build(ContactRule::Sensed, &mut rng);
    f.set_particles(&facing(500), &mut rng);
    f.sense_contact(false);
    f.update_frame(Some(&forward), &[], None, &mut rng);
    assert_eq!(f.stats().uniform_resets, 0);
    assert!(
        f.particles()
            .iter()
            .all(|p| (1290.0..1400.0).contains(&p.x))
    );
    assert!(f.weights().iter().all(|&w| w > 0.0));

    // half the cloud faces away from the wall and moves freely: a blocked reading drops it
    let mut cloud = facing(250);
    cloud.extend(facing(250).iter().map(|p| Pose::new(p.x, p.y, 0.0)));
    let mut f = build(ContactRule::Sensed, &mut rng);
    f.set_particles(&cloud, &mut rng);
    f.sense_contact(true);
    f.update_frame(Some(&forward), &[], None, &mut rng);
    let kept = |f: &LidarFilter| -> Vec<Pose> {
        f.particles()
            .iter()
            .zip(f.weights())
            .filter(|(_, w)| **w > 0.0)
            .map(|(p, _)| *p)
            .collect()
    };
    let k = kept(&f);
    assert_eq!(k.len(), 250);
    assert!(k.iter().all(|p| (1290.0..1400.0).contains(&p.x)));
    // and a free reading keeps the half that moved freely
    let mut g = build(ContactRule::Sensed, &mut rng);
    g.set_particles(&cloud, &mut rng);
    g.sense_contact(false);
    g.update_frame(Some(&forward), &[], None, &mut rng);
    let k = kept(&g);
    assert_eq!(k.len(), 250);
    assert!(k.iter().all(|p| p.x > 1700.0));
    // the reading is for one frame: the next, unreported, stops blocked particles again
    f.update_frame(Some(&forward), &[], None, &mut rng);
    assert_eq!(f.stats().uniform_resets, 0);
}

/// A uniform belief meets its first scan drawn from the poses consistent with it
/// (`global_init = "scan"`), not as uniform particles weighed by it.
#[test]
fn a_uniform_map_belief_starts_from_the_scan() {
    use rtqmdp_world::{Occupancy, OccupancyMap};
    // a closed 6 m × 4 m room with the wall world's column in it, so that every beam returns
    let room = OccupancyMap::from_fn(60, 40, 0.1, [0.0, 0.0], |ix, iy| {
        if ix == 10 || ix == 0 || iy == 0 || ix == 59 || iy == 39 {
            Occupancy::Occupied
        } else {
            Occupancy::Free
        }
    });
    let obstacle = |o: Occupancy| o == Occupancy::Occupied;
    let space = rtqmdp_map::FreeSpaceMap::new(&room, obstacle, vec![(0.0, 0.2)]);
    let lidar = rtqmdp_map::LidarConfig::default().check("lidar").unwrap();
    let map = std::sync::Arc::new(rtqmdp_world::MapWorld::new(room, space, lidar));
    let world = World::default();
    let params = FilterParams::default();
    assert_eq!(params.lidar.global_init, GlobalInit::Scan);
    let mut rng = rng_from_seed(9, 0);
    let mut ranges = Vec::new();
    map.lidar
        .scan(map.space.grid(), [2.5, 2.0, 0.5], &mut rng, &mut ranges);
    let scan = rtqmdp_world::Scan { ranges };
    let mut gate = LidarGate::new(&map, &params.lidar);
    gate.prepare(&scan);
    let share = |poses: &[Pose], gate: &LidarGate| {
        poses.iter().filter(|p| gate.factor(p, &scan) > 0.0).count() as f64 / poses.len() as f64
    };
    let uniform: Vec<Pose> = (0..2000)
        .map(|_| map.sample_free_pose(&mut rng).unwrap())
        .collect();
    let by_chance = share(&uniform, &gate);
    assert!(gate.factor(&Pose::new(2500.0, 2000.0, 0.5), &scan) > 0.0);
    for kind in ["lidar", "lidar-uniform"] {
        let mut f = if kind == "lidar" {
            LidarFilter::likelihood_field(&world, &map, &params, 1000, &mut rng)
        } else {
            LidarFilter::uniform_gate(&world, &map, &params, 1000, &mut rng)
        };
        assert!(share(f.particles(), &gate) < 2.0 * by_chance + 0.05);
        f.update_frame(None, &[], Some(&scan), &mut rng);
        let after = share(f.particles(), &gate);
        assert!(
            after > 0.9 && after > 2.0 * by_chance,
            "{kind}: {after} consistent after the first scan, {by_chance} of uniform poses"
        );
        // a belief that was given is not redrawn
        let given: Vec<Pose> = uniform[..1000].to_vec();
        f.set_particles(&given, &mut rng);
        let mut g = f.clone();
        g.update_frame(None, &[], None, &mut rng);
        assert_eq!(g.particles(), &given[..]);
    }
}

/// The contact check of a particle's path (the clearance shortcut, then cell steps) says
/// "free" exactly when a 1 mm march along the same path finds every pose free, and a contact
/// it reports is free and short of the end.
#[test]
fn the_path_contact_check_agrees_with_a_fine_march() {
    use rand::RngExt;
    use rtqmdp_filter::lidar::{contact_on_path, path_is_free};
    let map = wall_world();
    let mut rng = rng_from_seed(21, 0);
    let (mut free, mut blocked) = (0, 0);
    for _ in 0..3000 {
        let from = map.sample_free_pose(&mut rng).unwrap();
        let len = rng.random_range(0.0..600.0);
        let dir = rng.random_range(-3.2..3.2);
        let to = Pose::new(
            from.x + len * f64::cos(dir),
            from.y + len * f64::sin(dir),
            from.theta + rng.random_range(-0.5..0.5),
        );
        let steps = (len.ceil() as usize).max(1);
        let marched = (1..=steps).all(|i| {
            let f = i as f64 / steps as f64;
            map.is_pose_free(&Pose::new(
                from.x + f * (to.x - from.x),
                from.y + f * (to.y - from.y),
                from.theta + f * wrap_angle(to.theta - from.theta),
            ))
        });
        let contact = contact_on_path(&map, &from, &to);
        assert_eq!(path_is_free(&map, &from, &to), contact.is_none());
        // the blocked band beside the wall (the disc's 0.2 m either side of a 0.1 m column) is
        // wider than the 0.1 m cells, so stepping by cells misses nothing a march finds
        assert_eq!(contact.is_none(), marched, "{from:?} -> {to:?}");
        match contact {
            Some(c) => {
                assert!(map.is_pose_free(&c));
                blocked += 1;
            }
            None => free += 1,
        }
    }
    assert!(
        free > 500 && blocked > 100,
        "{free} free, {blocked} blocked"
    );
}
