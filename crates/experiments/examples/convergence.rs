//! Convergence from an unknown pose (the issue-4 test scenario) over many seeds, with optional
//! overrides: `convergence [uniform|standard] [trials] [jitter_xy_mm] [jitter_theta_deg]
//! [duration_s] [dup|all] [motion_noise_inflation]`.

use rtqmdp_experiments::localize::{self, LocalizeScenario};
use rtqmdp_filter::{FilterKind, FilterSettings};
use rtqmdp_world::WorldConfig;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let kind = match args.get(1).map(String::as_str) {
        Some("standard") => FilterKind::STANDARD,
        _ => FilterKind::UNIFORM,
    };
    let trials: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(50);
    let mut cfg = WorldConfig::default();
    let mut settings = FilterSettings::default();
    let jit = if kind == FilterKind::STANDARD {
        &mut settings.standard_jitter
    } else {
        &mut settings.uniform_jitter
    };
    if let Some(j) = args.get(3).and_then(|s| s.parse().ok()) {
        jit.xy = j;
    }
    if let Some(j) = args.get(4).and_then(|s| s.parse().ok()) {
        jit.theta = j;
    }
    if let Some(d) = args.get(6) {
        jit.duplicates_only = d == "dup";
    }
    if let Some(g) = args.get(7).and_then(|s| s.parse().ok()) {
        settings.motion_noise_inflation = g;
    }
    let jit = jit.clone();
    settings.store(&mut cfg);
    let duration: f64 = args.get(5).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let world = cfg.check().expect("valid world");
    let mut e = vec![];
    for seed in 0..trials {
        let s = LocalizeScenario {
            seed,
            filter: kind,
            duration_s: duration,
            snapshot_times_s: vec![],
            ..Default::default()
        };
        let run = localize::run(&s, &world).expect("run");
        let l = run.last();
        e.push((
            l.position_error(),
            l.heading_error().to_degrees(),
            run.resets,
            l.estimate.std_x.max(l.estimate.std_y),
        ));
    }
    let mut pos: Vec<f64> = e.iter().map(|x| x.0).collect();
    let mut th: Vec<f64> = e.iter().map(|x| x.1).collect();
    let mut sd: Vec<f64> = e.iter().map(|x| x.3).collect();
    pos.sort_by(f64::total_cmp);
    th.sort_by(f64::total_cmp);
    sd.sort_by(f64::total_cmp);
    let q = |v: &[f64], p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    let ok = e.iter().filter(|x| x.0 <= 150.0 && x.1 <= 10.0).count();
    println!(
        "{kind:?} jitter ({}, {}, dup-only {}) after {duration} s: {ok}/{trials} within 150 mm and 10°; pos err p10/p50/p90/max {:.0}/{:.0}/{:.0}/{:.0} mm; heading err p50/p90/max {:.1}/{:.1}/{:.1}°; max(std_x,std_y) p50 {:.0} mm; resets {}",
        jit.xy,
        jit.theta,
        jit.duplicates_only,
        q(&pos, 0.1),
        q(&pos, 0.5),
        q(&pos, 0.9),
        pos[pos.len() - 1],
        q(&th, 0.5),
        q(&th, 0.9),
        th[th.len() - 1],
        q(&sd, 0.5),
        e.iter().map(|x| x.2).sum::<u64>()
    );
}
