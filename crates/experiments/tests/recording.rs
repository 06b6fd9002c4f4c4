//! A simulated recording through the CARMEN writer, the reader and the replay: the same seed
//! gives the same trajectory, the known-start tracking follows the truth, and what the replay
//! skips is counted.

use rtqmdp_experiments::recording::{
    RecordingInput, RecordingStart, ReplayOptions, localize_recording,
};
use rtqmdp_experiments::simulated_recording::{SimulateInput, simulate_to_folder};
use rtqmdp_tasks::NavigateConfig;
use std::path::PathBuf;

fn office() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/maps/office.yaml")
}

#[test]
fn a_simulated_carmen_log_replays_deterministically_and_tracks_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let config = NavigateConfig::default();
    let sim = SimulateInput {
        map: office(),
        seconds: 20.0,
        seed: 4,
        start: None,
        out: dir.path().join("sim"),
    };
    let run = simulate_to_folder(&sim, &config).unwrap();
    assert_eq!(
        run.scans.len(),
        201,
        "10 Hz for 20 s, the first scan at t = 0"
    );
    let first = run.truth[0].1;
    let input = RecordingInput {
        map: Some(office()),
        bag: None,
        carmen: Some(sim.out.join("run.log")),
        scan_topic: "/scan".into(),
        odom_topic: "/odom".into(),
        base_frame: "base_link".into(),
        laser_pose: None,
        start: RecordingStart::Known(first),
        truth: Some(sim.out.join("truth.csv")),
        policy: None,
        replay: true,
    };
    let options = ReplayOptions {
        start: input.start,
        seed: 9,
        ..ReplayOptions::default()
    };
    let replay = |out: &str, options: &ReplayOptions| {
        let o = dir.path().join(out);
        let summary = localize_recording(&input, &config, options, &o, |_, _| {}).unwrap();
        (
            summary,
            std::fs::read_to_string(o.join("trajectory.csv")).unwrap(),
        )
    };
    let (a, ta) = replay("a", &options);
    let (_, tb) = replay("b", &options);
    assert_eq!(ta, tb, "the same seed gives the same trajectory");
    let (_, tc) = replay(
        "c",
        &ReplayOptions {
            seed: 10,
            ..options.clone()
        },
    );
    assert_ne!(ta, tc, "another seed draws other particles");
    assert_eq!(a.scans_read, 201);
    assert_eq!(
        a.updates
            + a.skipped.gated
            + a.skipped.no_odometry
            + a.skipped.odometry_gap
            + a.skipped.layout_changed,
        a.scans_read
    );
    assert!(a.updates >= 10, "the robot moves: {a}");
    assert!(
        a.skipped.gated > 0,
        "scans between 0.25 m of motion are gated: {a}"
    );
    let acc = a.accuracy.expect("a truth was given");
    assert_eq!(acc.compared, a.updates);
    assert!(acc.median_xy_m <= 0.1 && acc.max_xy_m <= 0.5, "{a}");
    // replay.html: one step per update, the map, the scan's returns, no decisions
    let page = std::fs::read_to_string(dir.path().join("a/replay.html")).unwrap();
    let start = page.find("id=\"log\">").unwrap() + 9;
    let json = &page[start..start + page[start..].find("</script>").unwrap()];
    let log = rtqmdp_experiments::episode::EpisodeLog::parse(json, "replay.html").unwrap();
    assert_eq!(log.steps.len(), a.updates);
    assert!(log.map.is_some() && log.actions.is_empty());
    assert!(
        log.steps
            .iter()
            .all(|st| st.decision.is_none() && st.scan.as_ref().is_some_and(|sc| sc.len() >= 20))
    );
    // the reference pose is the truth, not the estimate (within the replay's accuracy)
    let st = &log.steps[log.steps.len() / 2];
    let e = st.estimate.unwrap();
    assert!((st.truth[0] - e[0]).hypot(st.truth[1] - e[1]) < 500.0);
}

/// `ScanLocaliser` (what `rtqmdp.Localiser` wraps) driven step by step from a simulated run:
/// robot-frame odometry deltas between the scans, the gate holding back scans after too little
/// motion, tracking from the known start, and a layout change refused with its reason.
#[test]
fn a_scan_localiser_tracks_a_simulated_run_step_by_step() {
    use rtqmdp_experiments::recording::ScanLocaliser;
    use rtqmdp_filter::{FilterKind, FilterParams};
    use rtqmdp_recordings::{LaserMount, Options, Recording};
    let dir = tempfile::tempdir().unwrap();
    let config = NavigateConfig::default().with_map(&office());
    let sim = SimulateInput {
        map: office(),
        seconds: 20.0,
        seed: 6,
        start: None,
        out: dir.path().join("sim"),
    };
    let run = simulate_to_folder(&sim, &config).unwrap();
    let data = Recording::open(sim.out.join("run.log"), &Options::default())
        .unwrap()
        .read_all()
        .unwrap();
    let world = config.map_world(config.load_map().unwrap()).unwrap();
    let params = FilterParams::of(&world).unwrap();
    let mount = data.mount.unwrap_or(LaserMount::IDENTITY);
    let mut loc = ScanLocaliser::new(&world, &params, FilterKind::LIDAR, mount, None, 3).unwrap();
    loc.reset(Some(run.truth[0].1)).unwrap();
    let (mut updates, mut gated, mut errors) = (0, 0, Vec::new());
    let mut last: Option<[f64; 3]> = None;
    for (scan, sim_scan) in data.scans.iter().zip(&run.scans) {
        let odo = sim_scan.odometry;
        if let Some(p) = last {
            // the odometry motion since the previous scan, in the previous pose's frame
            let (s, c) = p[2].sin_cos();
            let (dx, dy) = (odo[0] - p[0], odo[1] - p[1]);
            let dyaw = (odo[2] - p[2] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            loc.predict([c * dx + s * dy, -s * dx + c * dy, dyaw])
                .unwrap();
        }
        last = Some(odo);
        if loc.update(scan).unwrap() {
            updates += 1;
            let e = loc.estimate();
            let truth = run
                .truth
                .iter()
                .min_by(|a, b| {
                    (a.0 - scan.stamp_s)
                        .abs()
                        .total_cmp(&(b.0 - scan.stamp_s).abs())
                })
                .unwrap()
                .1;
            errors.push((e.x - truth[0]).hypot(e.y - truth[1]));
            let w: f64 = loc.weights().iter().sum();
            assert!((w - 1.0).abs() < 1e-9, "weights sum to {w}");
            assert_eq!(loc.particles().len(), loc.weights().len());
        } else {
            gated += 1;
        }
    }
    assert!(
        updates >= 10 && gated > 0,
        "{updates} updates, {gated} gated"
    );
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    assert!(median <= 0.1, "median error {median} m");
    let mut other = data.scans[0].clone();
    other.ranges.pop();
    let e = loc.update(&other).unwrap_err().to_string();
    assert!(e.contains("ranges"), "{e}");
}
