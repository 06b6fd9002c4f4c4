//! Fuzz target `filter_update`: the particle filter (uniform and standard MCL) driven by
//! arbitrary odometry and detections — any f64 bit pattern (NaN, ±inf, subnormal, huge),
//! any landmark index, ball detections — through its public API (`update`, `predict`,
//! `observe`, `estimate`), optionally in a world with fuzzed sensor and filter parameters
//! (every such world passes `WorldConfig::check`, every such setting `FilterSettings::check`).
//!
//! After every step: no panic, at least one particle, one finite non-negative weight per
//! particle summing to 1, every particle of positive weight valid (finite, free), and a
//! finite estimate.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rtqmdp_filter::{FilterParams, FilterSettings, PoseFilter, Support, standard_mcl, uniform_mcl};
use rtqmdp_fuzz::Bytes;
use rtqmdp_world::{Detection, Motion, Odometry, Target, World, WorldConfig, rng_from_seed};

/// Filter steps per input at most (keeps one execution in the milliseconds).
const MAX_STEPS: usize = 64;

/// The default world with sensor, noise and landmark parameters read from `b`, and the filter
/// settings read from `b`; the defaults of either when it does not pass its check.
fn fuzzed_world(b: &mut Bytes) -> (World, FilterParams) {
    let mut c = WorldConfig::default();
    let mut s = FilterSettings::default();
    c.camera.bearing_sigma = b.f64_with_scale(0.01);
    c.camera.distance_sigma_ratio = b.f64_with_scale(1e-4);
    c.camera.near_range = b.f64_with_scale(1.0);
    c.camera.far_range = b.f64_with_scale(1.0);
    s.gate_sigmas = b.f64_with_scale(1e-3);
    s.motion_noise_inflation = b.f64_with_scale(1e-3);
    s.ess_threshold = b.f64_with_scale(1e-4);
    s.reset_tries = 1 + (b.u8() % 50) as usize;
    s.uniform_jitter.xy = b.f64_with_scale(0.01);
    s.uniform_jitter.theta = b.f64_with_scale(0.01);
    s.uniform_jitter.duplicates_only = b.u8() & 1 == 1;
    s.standard_jitter.xy = b.f64_with_scale(0.01);
    s.standard_jitter.theta = b.f64_with_scale(0.01);
    c.motion_noise.scale_sigma = b.f64_with_scale(1e-4);
    c.motion_noise.add_sigma_xy = b.f64_with_scale(0.01);
    c.motion_noise.add_sigma_theta = b.f64_with_scale(0.01);
    for _ in 0..b.u8() % 3 {
        let i = b.u8() as usize % c.landmarks.len();
        c.landmarks[i].x = b.f64_with_scale(1.0);
        c.landmarks[i].y = b.f64_with_scale(1.0);
    }
    (c.check().unwrap_or_default(), s.check().unwrap_or_default())
}

fn odometry(b: &mut Bytes) -> Odometry {
    let delta = Motion::new(b.f64_with_scale(0.1), b.f64_with_scale(0.1), b.f64_with_scale(1e-4));
    Odometry { delta, fraction: b.f64_with_scale(1.0 / 32768.0) }
}

fn detection(b: &mut Bytes, landmarks: usize) -> Detection {
    let t = b.u8();
    let target = match t {
        0..200 => Target::Landmark(t as usize % (landmarks + 2)),
        200..250 => Target::Ball,
        _ => Target::Landmark(b.u64() as usize),
    };
    Detection { target, bearing: b.f64_with_scale(1e-4), distance: b.f64_with_scale(0.2) }
}

fn check_invariants(f: &PoseFilter, step: usize) {
    let (ps, ws) = (f.particles(), f.weights());
    assert!(!ps.is_empty(), "step {step}: no particle left");
    assert_eq!(ps.len(), ws.len(), "step {step}: one weight per particle");
    let mut sum = 0.0;
    for (p, &w) in ps.iter().zip(ws) {
        assert!(w.is_finite() && w >= 0.0, "step {step}: weight {w}");
        assert!(w == 0.0 || f.support.is_valid(p), "step {step}: invalid particle {p:?} has weight {w}");
        sum += w;
    }
    assert!((sum - 1.0).abs() < 1e-9, "step {step}: weights sum to {sum}");
    let e = f.estimate();
    assert!(e.mean.is_finite(), "step {step}: estimate {e:?}");
    assert!(e.std_x.is_finite() && e.std_y.is_finite() && e.std_theta.is_finite(), "step {step}: estimate {e:?}");
    assert!(e.cov.iter().flatten().all(|v| v.is_finite()), "step {step}: estimate {e:?}");
    assert!((0.0..=1.0 + 1e-9).contains(&e.theta_concentration), "step {step}: estimate {e:?}");
}

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes::new(data);
    let flags = b.u8();
    let n = 50 + (b.u8() % 151) as usize;
    let mut rng = rng_from_seed(b.u64(), 0);
    let (world, params) =
        if flags & 2 == 0 { (World::default(), FilterParams::default()) } else { fuzzed_world(&mut b) };
    let nl = world.landmarks.len();
    let mut f = if flags & 1 == 0 {
        uniform_mcl(&world, &params, n, &mut rng)
    } else {
        standard_mcl(&world, &params, n, &mut rng)
    };
    check_invariants(&f, 0);
    let mut dets = Vec::with_capacity(4);
    for step in 1..=MAX_STEPS {
        if b.is_empty() {
            break;
        }
        let op = b.u8();
        match op % 4 {
            0 | 1 => {
                let odo = if op & 4 != 0 { Some(odometry(&mut b)) } else { None };
                dets.clear();
                for _ in 0..(op >> 3) % 5 {
                    dets.push(detection(&mut b, nl));
                }
                f.update(odo.as_ref(), &dets, &mut rng);
            }
            2 => {
                let odo = odometry(&mut b);
                let _ = f.predict(&odo, &mut rng);
            }
            _ => {
                let det = detection(&mut b, nl);
                let _ = f.observe(&det, &mut rng);
            }
        }
        check_invariants(&f, step);
    }
});
