//! One camera frame's filter update at N = 1000: a 1/12 sub-step of a walking action (F100)
//! and the detections of a typical frame (two landmarks), uniform and standard MCL.

use criterion::{Criterion, criterion_group, criterion_main};
use rtqmdp_filter::FilterKind;
use rtqmdp_world::{Detection, Odometry, Target};
use rtqmdp_world::{Motion, Pose, World, rng_from_seed};
use std::hint::black_box;

fn detection(world: &World, truth: &Pose, i: usize) -> Detection {
    let l = &world.landmarks[i];
    let (b, d) = truth.bearing_distance(l.x, l.y);
    Detection {
        target: Target::Landmark(i),
        bearing: b + 0.02,
        distance: d * 1.05,
    }
}

fn bench(c: &mut Criterion) {
    let world = World::default();
    let truth = Pose::from_degrees(1500.0, -300.0, 170.0);
    let obs = [detection(&world, &truth, 2), detection(&world, &truth, 7)];
    let m = Motion::from_degrees(100.0, 0.0, 0.0);
    // forward and backward sub-steps alternate so the cloud stays where the detections are
    let fwd = Odometry {
        delta: m.segment(0.0, 1.0 / 12.0),
        fraction: 1.0 / 12.0,
    };
    let back = Odometry {
        delta: Motion::new(-fwd.delta.dx, 0.0, 0.0),
        fraction: 1.0 / 12.0,
    };
    let odos = [fwd, back];
    for kind in [FilterKind::UNIFORM, FilterKind::STANDARD] {
        let mut rng = rng_from_seed(1, 0);
        let mut f = kind.build(&world, 1000, &mut rng).unwrap();
        // a localised cloud around the truth (the steady state)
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
        c.bench_function(&format!("frame_update_{kind:?}_N1000_2det"), |b| {
            let mut k = 0;
            b.iter(|| {
                k ^= 1;
                f.update(Some(black_box(&odos[k])), black_box(&obs[..]), &mut rng);
            })
        });
        f.set_particles(&cloud, &mut rng);
        c.bench_function(&format!("frame_update_{kind:?}_N1000_nodet"), |b| {
            let mut k = 0;
            b.iter(|| {
                k ^= 1;
                f.update(Some(black_box(&odos[k])), black_box(&obs[..0]), &mut rng)
            })
        });
    }
}

criterion_group! {
    name = benches;
    // plots off: the workspace builds plotters without system fonts, which criterion's plots need
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
