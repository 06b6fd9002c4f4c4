//! Micro-timing of the observation factors alone (developer aid).
use rtqmdp_filter::{LandmarkGate, LandmarkGaussian, LandmarkSensor, Reweight};
use rtqmdp_world::{Detection, Target};
use rtqmdp_world::{Pose, World};
use std::time::Instant;
fn main() {
    let world = World::default();
    let truth = Pose::from_degrees(1500.0, -300.0, 170.0);
    let l = &world.landmarks[2];
    let (b, d) = truth.bearing_distance(l.x, l.y);
    let o = Detection {
        target: Target::Landmark(2),
        bearing: b + 0.02,
        distance: d * 1.05,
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
    let gate = LandmarkGate::new(LandmarkSensor::from_world(&world), 3.0, 50);
    let gauss = LandmarkGaussian {
        sensor: LandmarkSensor::from_world(&world),
        reset_gate: 3.0,
        reset_tries: 50,
    };
    let mut w = vec![1.0; 1000];
    for _ in 0..3 {
        let t = Instant::now();
        for _ in 0..1000 {
            for (p, w) in cloud.iter().zip(w.iter_mut()) {
                *w = gate.factor(std::hint::black_box(p), &o);
                std::hint::black_box(*w);
            }
        }
        let g = t.elapsed().as_nanos() as f64 / 1e6;
        let t = Instant::now();
        for _ in 0..1000 {
            for (p, w) in cloud.iter().zip(w.iter_mut()) {
                *w = gauss.factor(std::hint::black_box(p), &o);
                std::hint::black_box(*w);
            }
        }
        let h = t.elapsed().as_nanos() as f64 / 1e6;
        let t = Instant::now();
        let mut acc = 0.0;
        for _ in 0..1000 {
            for p in &cloud {
                let p = std::hint::black_box(p);
                acc += (p.x * p.x + p.y * p.y).sqrt();
            }
        }
        let k = t.elapsed().as_nanos() as f64 / 1e6;
        println!(
            "per particle: gate {g:.1} ns, gaussian {h:.1} ns, sqrt loop {k:.1} ns ({acc:.0})"
        );
    }
}
