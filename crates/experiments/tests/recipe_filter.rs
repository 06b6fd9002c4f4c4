//! **The recipe for a new filter kind** (ARCHITECTURE.md, "Add a filter"): copy this file.
//!
//! A filter kind is a type implementing [`Localiser`], a [`Build`](rtqmdp_filter::Build)
//! constructor and a `const` [`FilterKind`]; registering it is one line. Here the toy kind
//! `still` keeps its particles where they are (it ignores odometry and detections), is
//! registered in a [`Filters`] registry, and runs in the protocols, which take a
//! [`FilterKind`] value: the localisation scenario and two §3.4 return trials.
//!
//! In the filter crate itself, a new built-in kind lives in a file of its own under
//! `crates/filter/src/` and its constant goes in [`FilterKind::ALL`] (`kinds.rs`): that line is
//! its registration, and every tool then accepts its name (`--filter still`). Its parameters,
//! if it has any, are fields of [`FilterSettings`](rtqmdp_filter::FilterSettings) (the
//! `[world.filter]` section), read from [`FilterParams`] by the constructor.

mod common;

use rtqmdp_experiments::localize::{self, InitialBelief, LocalizeScenario, PoseDeg};
use rtqmdp_experiments::return_trials::{Method, TrialConfig, TrialSpec, run_trial};
use rtqmdp_filter::{
    FilterError, FilterKind, FilterParams, FilterSpec, FilterStats, Filters, Localiser,
};
use rtqmdp_world::{Detection, Odometry, Pose, Rng64, World};

/// The toy localiser: `n` particles that never move.
struct Still {
    world: World,
    particles: Vec<Pose>,
    weights: Vec<f64>,
    stats: FilterStats,
}

impl Localiser for Still {
    fn update(&mut self, _odometry: Option<&Odometry>, _detections: &[Detection], _: &mut Rng64) {
        self.stats.updates += 1;
    }
    fn particles(&self) -> &[Pose] {
        &self.particles
    }
    fn weights(&self) -> &[f64] {
        &self.weights
    }
    fn set_particles(&mut self, poses: &[Pose], _: &mut Rng64) -> usize {
        let usable: Vec<Pose> = poses
            .iter()
            .copied()
            .filter(|p| p.is_finite() && self.world.is_pose_free(p))
            .collect();
        if !usable.is_empty() {
            let n = self.particles.len();
            self.particles = (0..n).map(|i| usable[i % usable.len()]).collect();
        }
        usable.len()
    }
    fn reset_uniform(&mut self, rng: &mut Rng64) {
        for p in &mut self.particles {
            *p = self.world.sample_free_pose(rng);
        }
    }
    fn stats(&self) -> FilterStats {
        self.stats
    }
}

/// Its constructor: `n` particles uniform over the free poses (it has no parameters of its
/// own; a kind that has reads them from `_params`).
fn build_still(
    world: &World,
    _params: &FilterParams,
    n: usize,
    rng: &mut Rng64,
) -> Result<Box<dyn Localiser>, FilterError> {
    let mut f = Still {
        world: world.clone(),
        particles: vec![Pose::new(0.0, 0.0, 0.0); n],
        weights: vec![1.0 / n as f64; n],
        stats: FilterStats::default(),
    };
    f.reset_uniform(rng);
    Ok(Box::new(f))
}

/// The kind: name, description, world, constructor.
const STILL: FilterKind = FilterKind::new(&FilterSpec {
    name: "still",
    about: "keeps its particles where they are (the recipe's toy filter)",
    on_map: false,
    build: build_still,
});

#[test]
fn a_filter_kind_registered_by_one_line_runs_in_the_protocols() {
    let mut filters = Filters::builtin();
    filters.register(STILL).unwrap(); // the one line
    let still = filters.named("still").unwrap();

    // the localisation scenario: a known start, 2 s of panning while standing still
    let world = World::default();
    let start = PoseDeg {
        x: -1000.0,
        y: 300.0,
        theta: 20.0,
    };
    let scenario = LocalizeScenario {
        seed: 3,
        start: Some(start),
        belief: InitialBelief::Known,
        duration_s: 2.0,
        filter: still,
        particles: Some(50),
        snapshot_times_s: vec![0.0, 2.0],
        ..LocalizeScenario::default()
    };
    let run = localize::run(&scenario, &world).unwrap();
    assert!(run.filter.updates > 0, "the scenario drove the filter");
    let [first, last] = [&run.snapshots[0], &run.snapshots[run.snapshots.len() - 1]];
    assert_eq!(first.particles, last.particles, "still does not move");
    assert!(last.estimate.mean.is_finite());

    // two §3.4 return trials with the solved return task
    let (ret, _) = common::ret();
    let cfg = TrialConfig {
        particles: 100,
        max_steps: 40,
        ..TrialConfig::default()
    };
    for (method, seed) in [(Method::RTQMDP, 1), (Method::IMPL1, 2)] {
        let spec = TrialSpec {
            method,
            filter: still,
            start_index: 0,
            start: (-1000.0, 300.0, 20.0),
            seed,
        };
        let r = run_trial(common::ret_solved(), ret.world(), &spec, &cfg).unwrap();
        assert_eq!(r.spec.filter.name(), "still");
        assert!(r.steps > 0 && r.steps <= 40, "{r:?}");
    }
}
