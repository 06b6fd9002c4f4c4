//! Development aid for timing under load: `perf_decide DIR [SCENARIO] [ROUNDS]` runs real-time
//! Q_MDP on the benchmark's beliefs (`concentrated`, `wide`, `uniform`; seeds as the
//! benchmark's) ROUNDS times, cycling through every (belief, repeat) pair per round, and keeps
//! each pair's fastest time: preemption by other processes only ever adds time, so the minimum
//! over rounds is close to the quiet-machine time. Prints p50/p99/max of those minima and the
//! slowest beliefs with their option counts. `perf_decide DIR SCENARIO 0` makes one pass
//! without timing (for `valgrind --tool=callgrind`). Also prints a checksum of the decisions
//! (choices and values), to compare variants. `perf_decide DIR SCENARIO kernelB` times the
//! successor pass alone on belief B. PERF_FAST_TASK=1 skips the transition sampling. A fourth argument B restricts the run to belief B.
use rtqmdp_decide::*;
use rtqmdp_experiments::decide_bench::{scenario_beliefs, wide_keeper_beliefs};
use rtqmdp_tasks::particle::KeeperBatch;
use rtqmdp_tasks::{KeeperConfig, KeeperTask};
use std::time::Instant;

fn seed_of(seed: u64, belief: usize, repeat: usize) -> u64 {
    rtqmdp_world::splitmix64(
        seed ^ rtqmdp_world::splitmix64(((belief as u64) << 20) | repeat as u64),
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let dir = a.first().cloned().unwrap_or("/tmp/keeper".into());
    let kind = a.get(1).cloned().unwrap_or("concentrated".into());
    let rounds: usize = a
        .get(2)
        .filter(|s| !s.starts_with("kernel"))
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(15);
    // optional: only this belief
    let only: Option<usize> = a.get(3).map(|s| s.parse()).transpose()?;
    // PERF_FAST_TASK=1: build the task with one transition sample (the decision makers do
    // not use the transition tables; the checksum shows the decisions are the same) so that
    // a run under valgrind does not spend minutes on the sampling.
    let fast = std::env::var_os("PERF_FAST_TASK").is_some();
    let mut config = KeeperConfig::default();
    if fast {
        config.transitions.pose_samples = 1;
        config.transitions.ball_samples = 1;
    }
    let task = KeeperTask::new(config)?;
    let file =
        rtqmdp_policy::PolicyFile::open(&std::path::Path::new(&dir).join(POLICY_FILE), None)?;
    let solved = if fast {
        Solved::new(&task, file.values(), file.policy())?
    } else {
        Solved::from_file(&task, &file)?
    };
    let set = match kind.as_str() {
        "wide" => wide_keeper_beliefs(solved, 1000, 200, 1),
        k => scenario_beliefs(k, &task.world().field, 1000, 200, 1)?,
    };
    if let Some(b) = a.get(2).and_then(|s| s.strip_prefix("kernel")) {
        // `perf_decide DIR SCENARIO kernelB`: the fastest of 3000 `batch_values` calls on
        // belief B's particles, per successor, for a few actions.
        let b: usize = b.parse()?;
        let belief = set.get(b);
        let ctx = task.context(&belief.observation);
        let mut batch = KeeperBatch::default();
        let tables = task.tables();
        let mut rng = rtqmdp_world::rng_from_seed(1, 1);
        use rand_distr::Distribution;
        for p in belief.particles {
            let (c, prep) = task.prepare_with(p, &ctx, &tables);
            if c != ParticleClass::OutOfDomain {
                let z: [f64; 6] =
                    std::array::from_fn(|_| rand_distr::StandardNormal.sample(&mut rng));
                batch.push(&prep, &MotionFactors::new(&task.world().noise, &z));
            }
        }
        let mut q = vec![0.0; 1000];
        for a in [0usize, 5, 17, 33] {
            let m = task.world().actions.get(a).motion;
            let mut best = f64::INFINITY;
            for _ in 0..3000 {
                let t = Instant::now();
                task.batch_values(&mut batch, &ctx, &m, solved.table(), &mut q);
                best = best.min(t.elapsed().as_secs_f64());
            }
            println!(
                "belief {b} action {a}: {:.2} ns per successor ({} particles, ball {:?})",
                best * 1e9 / batch.len() as f64,
                batch.len(),
                belief.observation
            );
        }
        return Ok(());
    }
    let mut rt = RealTimeQmdp::new(solved, RtConfig::default())?;
    let repeats = 5;
    let pairs = set.len() * repeats;
    let mut best = vec![f64::INFINITY; pairs];
    let mut opts = vec![0usize; pairs];
    let mut sum = 0u64;
    for round in 0..rounds.max(1) {
        for r in 0..repeats {
            for b in 0..set.len() {
                if only.is_some_and(|o| o != b) {
                    continue;
                }
                let belief = set.get(b);
                rt.reseed(seed_of(1, b, r + 1));
                let t = Instant::now();
                let d = rt.decide(&belief)?;
                let us = t.elapsed().as_secs_f64() * 1e6;
                let k = r * set.len() + b;
                if round == 0 {
                    sum = sum
                        .wrapping_mul(0x100000001b3)
                        .wrapping_add(d.value.to_bits() ^ d.choice.index(40) as u64);
                    for o in d.options {
                        sum = sum.wrapping_mul(31).wrapping_add(o.q.to_bits());
                    }
                }
                opts[k] = d.options.len();
                best[k] = best[k].min(us);
            }
        }
    }
    println!("checksum {sum:016x}");
    if rounds == 0 {
        return Ok(());
    }
    let mut v = best.clone();
    v.sort_by(f64::total_cmp);
    let rank = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
    let mean_opts = opts.iter().sum::<usize>() as f64 / pairs as f64;
    println!(
        "{kind}: min over {rounds} rounds, p50 {:.1} p90 {:.1} p99 {:.1} max {:.1} us, mean {:.1} us, {mean_opts:.2} options",
        rank(0.5),
        rank(0.9),
        rank(0.99),
        v[v.len() - 1],
        best.iter().sum::<f64>() / pairs as f64
    );
    let mut idx: Vec<usize> = (0..pairs).collect();
    idx.sort_by(|&x, &y| best[y].total_cmp(&best[x]));
    for &k in idx.iter().take(12) {
        let b = k % set.len();
        println!(
            "  {:.1} us belief {b} repeat {} options {} ball {:?}",
            best[k],
            k / set.len(),
            opts[k],
            set.balls[b]
        );
    }
    Ok(())
}
