//! Trace one navigation trial of real-time Q_MDP on the office map: every decision's true
//! pose, the belief's mean and spread, the chosen action and the best Q values.
//! `cargo run --release -p rtqmdp-experiments --example nav_debug -- SEED lidar|lidar-uniform known|unknown [FIRST_STEP] [STEPS]`.
//! Another map: `NAV_MAP=M.yaml NAV_GOAL=X,Y,THETA` (metres, radians), optionally
//! `NAV_POLICY=DIR` (a solve folder of that map and goal, instead of solving) and
//! `NAV_FROM=X,Y,THETA` (the start, instead of the seed's random one), `NAV_CONFIG=FILE.toml`
//! (a navigation configuration, e.g. only a `[localisation]` section).

use rtqmdp_decide::Solved;
use rtqmdp_experiments::navigate_trials::{
    NavMethod, NavigateConfig as Trials, StartKnowledge, run_trial_with,
};
use rtqmdp_filter::{FilterKind, PoseEstimate};
use rtqmdp_mdp::ValueIteration;
use rtqmdp_sim::closed_loop::{DecisionView, LoopObserver};
use rtqmdp_tasks::{NavigateConfig, NavigateTask};

struct Trace {
    from: u64,
    steps: u64,
    names: Vec<String>,
}

impl LoopObserver<()> for Trace {
    fn on_decision(&mut self, v: &DecisionView<'_, ()>) {
        if v.step < self.from || v.step >= self.from + self.steps {
            return;
        }
        let e = PoseEstimate::from_particles(v.particles, v.weights).unwrap();
        let t = v.truth;
        print!(
            "step {:4} truth ({:.3}, {:.3}, {:5.1}°) mean ({:.3}, {:.3}, {:5.1}°) sd ({:.0} mm, {:.1}°) coll {}",
            v.step,
            t.x / 1000.0,
            t.y / 1000.0,
            t.theta.to_degrees(),
            e.mean.x / 1000.0,
            e.mean.y / 1000.0,
            e.mean.theta.to_degrees(),
            e.std_x.hypot(e.std_y),
            e.std_theta.to_degrees(),
            v.collisions
        );
        match v.decision {
            Ok(d) => {
                let mut opts: Vec<_> = d.options.iter().collect();
                opts.sort_by(|a, b| b.q.total_cmp(&a.q));
                let name = |c: &rtqmdp_decide::Choice| match c.action() {
                    Some(a) => self.names[a].clone(),
                    None => "stand".into(),
                };
                print!("  -> {}", name(&d.choice));
                for o in opts.iter().take(3) {
                    print!("  {}={:.2}", name(&o.choice), o.q);
                }
                println!();
            }
            Err(e) => println!("  refused: {e}"),
        }
    }
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let seed: u64 = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(6);
    let kind = FilterKind::named(a.get(2).map_or("lidar", |s| s.as_str())).unwrap();
    let start = if a.get(3).is_none_or(|s| s == "known") {
        StartKnowledge::Known
    } else {
        StartKnowledge::Unknown
    };
    let from: u64 = a.get(4).and_then(|s| s.parse().ok()).unwrap_or(0);
    let steps: u64 = a.get(5).and_then(|s| s.parse().ok()).unwrap_or(30);
    let env_pose = |k: &str| {
        std::env::var(k)
            .ok()
            .map(|t| rtqmdp_tasks::navigate::parse_pose(&t).unwrap())
    };
    let root = std::env::var("NAV_MAP")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/maps/office.yaml")
        });
    let base: NavigateConfig = match std::env::var("NAV_CONFIG") {
        Ok(f) => toml::from_str(&std::fs::read_to_string(f).unwrap()).unwrap(),
        Err(_) => NavigateConfig::default(),
    };
    let task = NavigateTask::new(
        NavigateConfig {
            goal: Some(env_pose("NAV_GOAL").unwrap_or([8.0, 3.75, 0.0])),
            ..base
        }
        .with_map(&root),
    )
    .unwrap();
    let file;
    let sol;
    let solved = match std::env::var("NAV_POLICY") {
        Ok(dir) => {
            file = rtqmdp_policy::SolveFolder::new(std::path::Path::new(&dir))
                .open_verified()
                .unwrap()
                .1;
            Solved::from_file(&task, &file).unwrap()
        }
        Err(_) => {
            sol = task
                .solve_dense(&ValueIteration::default().tolerance(0.01))
                .unwrap();
            Solved::new(&task, &sol.values, &sol.policy).unwrap()
        }
    };
    let mut trace = Trace {
        from,
        steps,
        names: task
            .config()
            .actions
            .iter()
            .map(|a| a.name.clone())
            .collect(),
    };
    let r = run_trial_with(
        solved,
        NavMethod::RTQMDP,
        kind,
        start,
        seed,
        &Trials {
            from: env_pose("NAV_FROM").map(|[x, y, t]| [x * 1000.0, y * 1000.0, t]),
            ..Trials::default()
        },
        &mut [&mut trace],
    )
    .unwrap();
    println!(
        "reached {} after {} s, {} collisions",
        r.reached, r.time_s, r.collisions
    );
}
