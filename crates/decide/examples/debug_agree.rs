//! Debug: compare real-time and exact Q values on a few beliefs.
use rtqmdp_decide::bench::scenario_beliefs;
use rtqmdp_decide::*;
use rtqmdp_tasks::{KeeperConfig, KeeperTask};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let kind = std::env::args().nth(1).unwrap_or("wide".into());
    let task = KeeperTask::new(KeeperConfig::default())?;
    let file = open_policy(&task, std::path::Path::new("/tmp/keeper"))?;
    let solved = Solved::from_file(&task, &file)?;
    let set = scenario_beliefs(&kind, &task.world().field, 1000, 6, 1)?;
    let mut rt = RealTimeQmdp::new(solved, RtConfig { candidates: Candidates::All, stand_still: StandStillRule::Always, ..Default::default() })?;
    let mut ex = ExactQmdp::new(solved);
    for b in 0..set.len() {
        let belief = set.get(b);
        let e = ex.decide(&belief)?.to_owned();
        let r = rt.decide(&belief)?.to_owned();
        println!("belief {b} ball {:?}: exact {:?} {:.2}  rt {:?} {:.2}", belief.ball, e.choice, e.value, r.choice, r.value);
        for (o, eo) in r.options.iter().zip(&e.options) {
            println!("  {:?}: exact {:8.2}  rt {:8.2} ± {:.2}  votes {:.3}", eo.choice, eo.q, o.q, o.std_error, eo.votes);
        }
    }
    Ok(())
}
