//! Prints a return-to-goal trial step by step (true pose, estimate, decision):
//! `cargo run --release -p rtqmdp-experiments --example trace_trial -- DIR START SEED METHOD FILTER`
//! with DIR a `solve return` output folder.
use rtqmdp_decide::{Belief, BeliefPolicy, MeanPosePolicy, RealTimeQmdp, RtConfig, Solved};
use rtqmdp_filter::FilterKind;
use rtqmdp_sim::Simulator;
use rtqmdp_tasks::{ReturnConfig, ReturnTask};
use rtqmdp_world::{Pose, rng_from_seed};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let dir = std::path::Path::new(&a[1]);
    let start = rtqmdp_experiments::return_trials::PAPER_STARTS[a[2].parse::<usize>().unwrap()];
    let seed: u64 = a[3].parse().unwrap();
    let task = ReturnTask::new(ReturnConfig::default()).unwrap();
    let file = rtqmdp_decide::open_policy(&task, &dir.join("policy.rtqp")).unwrap();
    let solved = Solved::from_file(&task, &file).unwrap();
    let world = task.world();
    let kind = if a[5] == "standard" {
        FilterKind::STANDARD
    } else {
        FilterKind::UNIFORM
    };
    let mut sim =
        Simulator::new(world, Pose::from_degrees(start.0, start.1, start.2), seed).unwrap();
    let mut frng = rng_from_seed(seed, 2);
    let mut filter = kind
        .build(world, 1000, &mut frng)
        .expect("a keeper-field filter kind");
    let mut policy: Box<dyn BeliefPolicy> = match a[4].as_str() {
        "rtqmdp" => Box::new(
            RealTimeQmdp::new(
                solved,
                RtConfig {
                    seed,
                    stand_still: rtqmdp_decide::StandStillRule::Never,
                    ..RtConfig::default()
                },
            )
            .unwrap(),
        ),
        "rtqmdp-voted" => Box::new(
            RealTimeQmdp::new(
                solved,
                RtConfig {
                    seed,
                    ..RtConfig::default()
                },
            )
            .unwrap(),
        ),
        "impl1" => Box::new(MeanPosePolicy::impl1(solved)),
        _ => Box::new(MeanPosePolicy::impl2(solved)),
    };
    for step in 0..360 {
        let p = sim.pose();
        if task.is_final(&p) {
            println!("reached at step {step}");
            break;
        }
        let e = filter.estimate();
        let d = policy
            .decide(&Belief::from_filter(filter.as_ref(), ()))
            .unwrap()
            .to_owned();
        if step % 5 == 0 || step < 20 {
            let name = d
                .choice
                .action()
                .map(|i| world.actions.get(i).name.clone())
                .unwrap_or("stand".into());
            let best: Vec<String> = {
                let mut o = d.options.clone();
                o.sort_by(|x, y| y.q.total_cmp(&x.q));
                o.iter()
                    .take(3)
                    .map(|o| format!("{:?}={:.2}", o.choice, o.q))
                    .collect()
            };
            println!(
                "{step:3} true ({:.0},{:.0},{:.0}) est ({:.0},{:.0},{:.0}) sd ({:.0},{:.0},{:.0}) -> {name}  {}",
                p.x,
                p.y,
                p.theta_deg(),
                e.mean.x,
                e.mean.y,
                e.mean.theta_deg(),
                e.std_x,
                e.std_y,
                e.std_theta.to_degrees(),
                best.join(" ")
            );
        }
        let act = d.choice.action();
        sim.step(act, |f| {
            filter.update(Some(&f.odometry), f.detections, &mut frng)
        });
    }
}
