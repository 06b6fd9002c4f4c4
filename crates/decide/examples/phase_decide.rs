//! Phase timing (development aid): `phase_decide DIR SCENARIO` times the parts of a decision
//! separately: preparing the particles, drawing the noise, and the full decision.
use rand_distr::{Distribution, StandardNormal};
use rtqmdp_decide::bench::scenario_beliefs;
use rtqmdp_decide::*;
use rtqmdp_tasks::{KeeperConfig, KeeperTask};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let dir = a.first().cloned().unwrap_or("/tmp/keeper".into());
    let kind = a.get(1).cloned().unwrap_or("concentrated".into());
    let task = KeeperTask::new(KeeperConfig::default())?;
    let file = open_policy(&task, std::path::Path::new(&dir))?;
    let solved = Solved::from_file(&task, &file)?;
    let set = scenario_beliefs(&kind, &task.world().field, 1000, 200, 1)?;
    let reps = 20;
    let t = Instant::now();
    let mut acc = 0usize;
    for _ in 0..reps {
        for b in 0..set.len() {
            let bl = set.get(b);
            let ctx = task.context(&bl.ball);
            for p in bl.particles {
                let (c, _) = task.prepare(p, &ctx);
                acc += c.cell().unwrap_or(0) & 1;
            }
        }
    }
    let k = (reps * set.len()) as f64;
    println!("prepare: {:.1} us per belief ({acc})", t.elapsed().as_secs_f64() * 1e6 / k);
    let mut rng = rtqmdp_world::rng_from_seed(1, 2);
    let t = Instant::now();
    let mut s = 0.0f64;
    for _ in 0..reps * set.len() {
        for _ in 0..6000 {
            let z: f64 = StandardNormal.sample(&mut rng);
            s += z;
        }
    }
    println!("6000 normals: {:.1} us ({s})", t.elapsed().as_secs_f64() * 1e6 / k);
    let mut rt = RealTimeQmdp::new(solved, RtConfig::default())?;
    for (name, cfg) in [
        ("stand only", RtConfig { candidates: Candidates::Top(1), stand_still: StandStillRule::Always, ..RtConfig::default() }),
        ("default", RtConfig::default()),
    ] {
        rt.set_config(cfg)?;
        let t = Instant::now();
        let mut c = 0usize;
        for _ in 0..reps {
            for b in 0..set.len() {
                c += rt.decide(&set.get(b))?.options.len();
            }
        }
        println!("{name}: {:.1} us per decision, {:.2} options", t.elapsed().as_secs_f64() * 1e6 / k, c as f64 / k);
    }
    Ok(())
}
