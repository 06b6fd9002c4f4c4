//! Development aid on the concentrated beliefs of the benchmark: `tail_decide DIR` lists the
//! slowest decisions with their ball and option counts; `tail_decide DIR B` times belief B
//! alone; `tail_decide DIR B x` times the batched successor values of belief B per successor.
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
    if a.get(2).is_some() {
        let b: usize = a[1].parse()?;
        let belief = set.get(b);
        let ctx = task.context(&belief.ball);
        let mut batch = KeeperBatch::default();
        let tables = task.tables();
        let mut rng = rtqmdp_world::rng_from_seed(1, 1);
        use rand_distr::Distribution;
        for p in belief.particles {
            let (c, prep) = task.prepare_with(p, &ctx, &tables);
            if c != ParticleClass::OutOfDomain {
                let z: [f64; 6] = std::array::from_fn(|_| rand_distr::StandardNormal.sample(&mut rng));
                batch.push(&prep, &MotionFactors::new(&task.world().noise, &z));
            }
        }
        let mut q = vec![0.0; 1000];
        let t = Instant::now();
        let mut acc = 0.0;
        for k in 0..20000 {
            let a = task.world().actions.get(k % 40).motion;
            task.batch_values(&mut batch, &ctx, &a, &solved, &mut q);
            acc += q[7];
        }
        println!("batch_values: {:.2} ns per successor ({} particles) {acc}", t.elapsed().as_secs_f64() * 1e9 / 20000.0 / batch.len() as f64, batch.len());
        return Ok(());
    }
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
