//! Debug one navigation trial: `nav_debug SEED [lidar|lidar-uniform] [known|unknown]`.
use rtqmdp_decide::Solved;
use rtqmdp_experiments::navigate_trials::{
    NavMethod, NavigateConfig as Trials, StartKnowledge, run_trial,
};
use rtqmdp_filter::FilterKind;
use rtqmdp_mdp::ValueIteration;
use rtqmdp_tasks::{NavigateConfig, NavigateTask};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let seed: u64 = a[1].parse().unwrap();
    let kind = FilterKind::named(&a[2]).unwrap();
    let start = if a[3] == "known" {
        StartKnowledge::Known
    } else {
        StartKnowledge::Unknown
    };
    let root =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/maps/office.yaml");
    let task = NavigateTask::new(
        NavigateConfig {
            goal: Some([8.0, 3.75, 0.0]),
            ..NavigateConfig::default()
        }
        .with_map(&root),
    )
    .unwrap();
    let sol = ValueIteration::default()
        .tolerance(0.01)
        .solve(task.backup())
        .unwrap();
    let solved = Solved::new(&task, &sol.values, &sol.policy).unwrap();
    let r = run_trial(
        solved,
        NavMethod::Rtqmdp,
        kind,
        start,
        seed,
        &Trials::default(),
    )
    .unwrap();
    println!(
        "reached {} t {} coll {} start {:?}",
        r.reached, r.time_s, r.collisions, r.start_pose
    );
    for (i, p) in r.path.iter().enumerate().take(80) {
        print!("{i}:({:.2},{:.2}) ", p.0, p.1);
    }
    println!();
}
