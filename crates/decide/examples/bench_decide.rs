//! `cargo run --release -p rtqmdp-decide --example bench_decide -- DIR [agreement_beliefs]`:
//! the decision benchmark on a solved keeper policy (DIR from `rtqmdp solve keeper --out DIR`),
//! printing the JSON of `rtqmdp bench decide`.
use rtqmdp_decide::bench::{BenchOptions, bench_decide};
use rtqmdp_decide::{Solved, open_policy};
use rtqmdp_tasks::{KeeperConfig, KeeperTask};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = args.next().unwrap_or_else(|| "results/keeper".into());
    let mut opts = BenchOptions::default();
    if let Some(a) = args.next() {
        opts.agreement_beliefs = a.parse()?;
    }
    let task = KeeperTask::new(KeeperConfig::default())?;
    let file = open_policy(&task, std::path::Path::new(&dir))?;
    let solved = Solved::from_file(&task, &file)?;
    let report = bench_decide(solved, &opts)?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
