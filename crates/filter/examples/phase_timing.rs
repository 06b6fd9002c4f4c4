//! Median cost of each phase of one frame's update at N = 1000 (predict, one observation,
//! resample + postprocess), uniform and standard MCL. `phase_timing [iterations]`.

use rtqmdp_filter::{FilterKind, FilterParams, standard_mcl, uniform_mcl};
use rtqmdp_world::{Detection, Odometry, Target};
use rtqmdp_world::{Motion, Pose, World, rng_from_seed};
use std::time::Instant;

fn main() {
    let iters: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20000);
    let world = World::default();
    let truth = Pose::from_degrees(1500.0, -300.0, 170.0);
    let det = |i: usize| {
        let l = &world.landmarks[i];
        let (b, d) = truth.bearing_distance(l.x, l.y);
        Detection {
            target: Target::Landmark(i),
            bearing: b + 0.02,
            distance: d * 1.05,
        }
    };
    let obs = [det(2), det(7)];
    let m = Motion::from_degrees(100.0, 0.0, 0.0);
    let fwd = Odometry {
        delta: m.segment(0.0, 1.0 / 12.0),
        fraction: 1.0 / 12.0,
    };
    let back = Odometry {
        delta: Motion::new(-fwd.delta.dx, 0.0, 0.0),
        fraction: 1.0 / 12.0,
    };
    for kind in [FilterKind::UNIFORM, FilterKind::STANDARD] {
        let mut rng = rng_from_seed(1, 0);
        // the concrete filter, to time its phases one by one
        let mut f = if kind == FilterKind::STANDARD {
            standard_mcl(&world, &FilterParams::default(), 1000, &mut rng)
        } else {
            uniform_mcl(&world, &FilterParams::default(), 1000, &mut rng)
        };
        let cloud: Vec<Pose> = (0..1000)
            .map(|i| {
                let a = i as f64 * 0.61803;
                Pose::new(
                    truth.x + 80.0 * a.sin(),
                    truth.y + 80.0 * (1.7 * a).cos(),
                    truth.theta + 0.05 * (2.3 * a).sin(),
                )
            })
            .collect();
        f.set_particles(&cloud, &mut rng);
        let (mut tp, mut to, mut tr, mut tt) = (vec![], vec![], vec![], vec![]);
        for i in 0..iters {
            let u = if i % 2 == 0 { &fwd } else { &back };
            let t0 = Instant::now();
            f.predict(u, &mut rng);
            let t1 = Instant::now();
            for o in &obs {
                f.observe(o, &mut rng);
            }
            let t2 = Instant::now();
            f.resample(&mut rng);
            let t3 = Instant::now();
            tp.push((t1 - t0).as_nanos());
            to.push((t2 - t1).as_nanos());
            tr.push((t3 - t2).as_nanos());
            tt.push((t3 - t0).as_nanos());
        }
        let q = |v: &mut Vec<u128>, p: f64| {
            v.sort_unstable();
            v[((v.len() - 1) as f64 * p).round() as usize] as f64 / 1000.0
        };
        println!(
            "{kind:?}: predict p50 {:.1} µs | 2 observations p50 {:.1} µs | resample+postprocess p50 {:.1} µs | whole frame p50 {:.1} µs, p99 {:.1} µs ({} resets, {} resamples)",
            q(&mut tp, 0.5),
            q(&mut to, 0.5),
            q(&mut tr, 0.5),
            q(&mut tt, 0.5),
            q(&mut tt, 0.99),
            f.stats().resets,
            f.stats().resamples
        );
    }
}
