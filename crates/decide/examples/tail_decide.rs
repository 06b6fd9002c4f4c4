//! Development aid: `tail_decide DIR`: the slowest concentrated decisions with their ball and
//! candidate counts.
use rtqmdp_decide::bench::scenario_beliefs;
use rtqmdp_decide::*;
use rtqmdp_tasks::{KeeperConfig, KeeperTask};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let dir = a.first().cloned().unwrap_or("/tmp/keeper".into());
    let task = KeeperTask::new(KeeperConfig::default())?;
    let file = open_policy(&task, std::path::Path::new(&dir))?;
    let solved = Solved::from_file(&task, &file)?;
    let set = scenario_beliefs("concentrated", &task.world().field, 1000, 200, 1)?;
    let mut rt = RealTimeQmdp::new(solved, RtConfig::default())?;
    if let Some(b) = a.get(1) {
        let b: usize = b.parse()?;
        let t = Instant::now();
        for k in 0..50_000u64 {
            rt.reseed(k);
            rt.decide(&set.get(b))?;
        }
        println!("belief {b}: {:.1} us", t.elapsed().as_secs_f64() * 1e6 / 50_000.0);
        return Ok(());
    }
    let mut rows = Vec::new();
    for r in 0..5 {
        for b in 0..set.len() {
            rt.reseed((b * 7 + r) as u64);
            let t = Instant::now();
            let d = rt.decide(&set.get(b))?;
            let us = t.elapsed().as_secs_f64() * 1e6;
            rows.push((us, b, d.options.len(), matches!(set.balls[b], BallEstimate::NotSeen)));
        }
    }
    rows.sort_by(|a, b| b.0.total_cmp(&a.0));
    for r in rows.iter().take(25) {
        println!("{:.1} us belief {} options {} unseen {}", r.0, r.1, r.2, r.3);
    }
    let med = |unseen: bool| {
        let mut v: Vec<f64> = rows.iter().filter(|r| r.3 == unseen).map(|r| r.0).collect();
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2], v[v.len() * 99 / 100])
    };
    println!("unseen p50/p99 {:?}, seen p50/p99 {:?}", med(true), med(false));
    Ok(())
}
