//! Debug: how many actions get votes for wide beliefs under several ball estimates.
use rtqmdp_decide::bench::uniform_belief;
use rtqmdp_decide::*;
use rtqmdp_tasks::{KeeperConfig, KeeperTask};
use rand::RngExt;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let task = KeeperTask::new(KeeperConfig::default())?;
    let file = open_policy(&task, std::path::Path::new("/tmp/keeper"))?;
    let solved = Solved::from_file(&task, &file)?;
    let mut rt = RealTimeQmdp::new(solved, RtConfig::default())?;
    let field = &task.world().field;
    let w = vec![1e-3; 1000];
    let mut p = Vec::new();
    for (name, x1) in [("x<2100", 2100.0), ("x<2300", 2300.0)] {
        for kind in 0..4 {
            let mut counts = Vec::new();
            for b in 0..30u64 {
                let mut rng = rtqmdp_world::rng_from_seed(9, b);
                uniform_belief((1000.0, x1), (-1250.0, 1250.0), 1000, field, &mut rng, &mut p);
                let ball = match kind {
                    0 => BallEstimate::NotSeen,
                    1 => BallEstimate::RobotFrame { r: rng.random_range(200.0..1900.0), phi: rng.random_range(-85.0f64..85.0).to_radians() },
                    2 => BallEstimate::Field { x: rng.random_range(0.0..2000.0), y: rng.random_range(-1200.0..1200.0) },
                    _ => BallEstimate::RobotFrame { r: rng.random_range(200.0..600.0), phi: rng.random_range(-85.0f64..85.0).to_radians() },
                };
                let d = rt.decide(&Belief::new(&p, &w, ball))?;
                counts.push(d.voted_actions());
            }
            counts.sort();
            println!("{name} ball kind {kind}: voted min {} median {} max {}", counts[0], counts[15], counts[29]);
        }
    }
    Ok(())
}
