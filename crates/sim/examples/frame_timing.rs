//! Wall-clock cost of one frame's filter update (N = 1000) on frames of a real simulated run:
//! prints p50, p99 and max over every frame, for frames with and without detections.
//!
//! `frame_timing [uniform|standard] [actions]`

use rtqmdp_filter::FilterKind;
use rtqmdp_sim::Simulator;
use rtqmdp_world::{Pose, World, rng_from_seed};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let kind = if args.get(1).map(String::as_str) == Some("standard") {
        FilterKind::STANDARD
    } else {
        FilterKind::UNIFORM
    };
    let actions: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(2000);
    let world = World::default();
    let start = Pose::from_degrees(0.0, 0.0, 0.0);
    let mut sim = Simulator::new(&world, start, 7).unwrap();
    let mut rng = rng_from_seed(7, 2);
    let mut f = kind.build(&world, 1000, &mut rng);
    f.set_particles(&[start], &mut rng);
    // a walk that stays on the field: forward, turn, sidestep, back
    let script = [
        "F100", "F100", "TL30", "F70L30", "L80", "B100", "TR30", "FR70", "F100R15", "B70L15",
    ];
    let script: Vec<usize> = script
        .iter()
        .map(|n| world.actions.index_of(n).unwrap())
        .collect();
    let (mut with, mut without, mut ndet) = (Vec::new(), Vec::new(), 0usize);
    let mut step_ns = Vec::new();
    for i in 0..actions {
        // keep away from the walls: head back to the centre when near them
        let p = sim.pose();
        let a = if p.x.abs() > 1500.0 || p.y.abs() > 900.0 {
            let (b, _) = p.bearing_distance(0.0, 0.0);
            if b.abs() < 0.5 {
                world.actions.index_of("F100").unwrap()
            } else {
                world
                    .actions
                    .index_of(if b > 0.0 { "TL30" } else { "TR30" })
                    .unwrap()
            }
        } else {
            script[i % script.len()]
        };
        let t0 = Instant::now();
        let mut inner = 0u128;
        sim.step(Some(a), |fr| {
            let t = Instant::now();
            f.update(Some(&fr.odometry), fr.detections, &mut rng);
            let ns = t.elapsed().as_nanos();
            inner += ns;
            ndet += fr.detections.len();
            if fr.detections.is_empty() {
                without.push(ns)
            } else {
                with.push(ns)
            }
        });
        step_ns.push(t0.elapsed().as_nanos() - inner);
    }
    let q = |v: &mut Vec<u128>, p: f64| {
        v.sort_unstable();
        v[((v.len() - 1) as f64 * p).round() as usize] as f64 / 1000.0
    };
    let mut all: Vec<u128> = with.iter().chain(without.iter()).copied().collect();
    let frames = all.len();
    println!(
        "{kind:?}, N = 1000, {frames} frames ({:.2} detections/frame, {} resets): all frames p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
        ndet as f64 / frames as f64,
        f.stats().resets,
        q(&mut all, 0.5),
        q(&mut all, 0.99),
        q(&mut all, 1.0)
    );
    println!(
        "  frames with detections ({}): p50 {:.1} µs, p99 {:.1} µs; without ({}): p50 {:.1} µs, p99 {:.1} µs",
        with.len(),
        q(&mut with, 0.5),
        q(&mut with, 0.99),
        without.len(),
        q(&mut without, 0.5),
        q(&mut without, 0.99)
    );
    println!(
        "  simulator alone, per action (12 frames): p50 {:.2} µs, p99 {:.2} µs",
        q(&mut step_ns, 0.5),
        q(&mut step_ns, 0.99)
    );
}
