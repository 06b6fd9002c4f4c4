//! Profiling loop: `profile_decide DIR SCENARIO DECISIONS` runs real-time Q_MDP on the
//! scenario's beliefs and prints the mean time per decision.
use rtqmdp_decide::bench::scenario_beliefs;
use rtqmdp_decide::*;
use rtqmdp_tasks::{KeeperConfig, KeeperTask};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let dir = a.first().cloned().unwrap_or("/tmp/keeper".into());
    let kind = a.get(1).cloned().unwrap_or("concentrated".into());
    let count: usize = a.get(2).map(|s| s.parse()).transpose()?.unwrap_or(20000);
    let task = KeeperTask::new(KeeperConfig::default())?;
    let file = open_policy(&task, std::path::Path::new(&dir))?;
    let solved = Solved::from_file(&task, &file)?;
    let set = scenario_beliefs(&kind, &task.world().field, 1000, 200, 1)?;
    let mut rt = RealTimeQmdp::new(solved, RtConfig::default())?;
    let t = std::time::Instant::now();
    let mut c = 0usize;
    for k in 0..count {
        c += rt.decide(&set.get(k % set.len()))?.options.len();
    }
    println!("{kind}: {:.1} us per decision, {:.2} options", t.elapsed().as_secs_f64() * 1e6 / count as f64, c as f64 / count as f64);
    Ok(())
}
