//! Cost of stepping the world without a filter: one 0.5 s action (12 camera frames with
//! detections), walking and standing still.

use criterion::{Criterion, criterion_group, criterion_main};
use rtqmdp_sim::Simulator;
use rtqmdp_world::{Pose, World};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let world = World::default();
    let f100 = world.actions.index_of("F100").unwrap();
    let b100 = world.actions.index_of("B100").unwrap();
    let mut sim = Simulator::new(&world, Pose::from_degrees(0.0, 0.0, 30.0), 1).unwrap();
    let mut k = 0usize;
    c.bench_function("sim_step_walking_action", |b| {
        b.iter(|| {
            k += 1;
            let a = if k.is_multiple_of(2) { f100 } else { b100 };
            let mut n = 0;
            sim.step(Some(a), |fr| n += fr.detections.len());
            black_box(n)
        })
    });
    c.bench_function("sim_step_standing_still", |b| {
        b.iter(|| {
            let mut n = 0;
            sim.step(None, |fr| n += fr.detections.len());
            black_box(n)
        })
    });
}

criterion_group! {
    name = benches;
    // plots off: the workspace builds plotters without system fonts, which criterion's plots need
    config = Criterion::default().without_plots();
    targets = bench
}
criterion_main!(benches);
