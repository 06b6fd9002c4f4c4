//! Convergence of the lidar localisers on the shipped office map: `cargo run --release -p
//! rtqmdp-experiments --example map_localise -- [SEEDS] [PARTICLES] [SECONDS]`.

use rtqmdp_decide::Solved;
use rtqmdp_experiments::navigate_trials::localisation_run;
use rtqmdp_filter::FilterKind;
use rtqmdp_mdp::{StopReason, ValueIteration};
use rtqmdp_tasks::{NavigateConfig, NavigateTask};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seeds: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(20);
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let secs: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(60.0);
    let root =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/maps/office.yaml");
    let cfg = NavigateConfig {
        goal: Some([8.0, 3.75, 0.0]),
        ..NavigateConfig::default()
    }
    .with_map(&root);
    let task = NavigateTask::new(cfg).expect("office task");
    let sol = task
        .solve_dense(&ValueIteration::default().tolerance(0.01))
        .expect("solve");
    assert_eq!(sol.stop_reason, StopReason::Converged);
    let solved = Solved::new(&task, &sol.values, &sol.policy).expect("solved");
    for kind in [FilterKind::LIDAR, FilterKind::LIDAR_UNIFORM] {
        for kidnap in [None, Some(secs / 2.0)] {
            let t0 = std::time::Instant::now();
            let mut ok = 0;
            for seed in 1..=seeds {
                let r = localisation_run(solved, kind, n, seed, secs, kidnap).expect("run");
                if r.converged(0.3, 0.3, 5.0) {
                    ok += 1;
                } else {
                    let last = r.errors.last().unwrap();
                    eprintln!(
                        "  {} seed {seed}: final error {:.2} m {:.2} rad",
                        kind.name(),
                        last.0,
                        last.1
                    );
                }
            }
            println!(
                "{} kidnap {:?}: {ok}/{seeds} converged ({:.1} s)",
                kind.name(),
                kidnap,
                t0.elapsed().as_secs_f64()
            );
        }
    }
}
