//! `rtqmdp export-mdp TASK --out mdp.npz`.

use anyhow::{Context, Result, bail};
use rtqmdp_mdp::Model;
use rtqmdp_policy::GridJson;
use rtqmdp_policy::mdp_export::{build_explicit, estimate_nonzeros, estimated_bytes};
use rtqmdp_serve::TaskEntry;
use rtqmdp_serve::solve::BuiltTask;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `rtqmdp export-mdp`.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// The task (keeper, return, navigate).
    #[arg(value_parser = crate::tasks::parse_task)]
    pub task: &'static TaskEntry,
    /// The `.npz` file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// A TOML configuration.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Discount γ in (0, 1], overriding the configuration's.
    #[arg(long)]
    pub discount: Option<f64>,
    /// Refuse exports larger than this many GiB (default: half the available memory).
    #[arg(long)]
    pub max_gib: Option<f64>,
}

fn available_gib() -> f64 {
    rtqmdp_mdp::limits::available_memory()
        .map(|b| b as f64 / (1u64 << 30) as f64)
        .unwrap_or(8.0)
}

/// `rtqmdp export-mdp`.
pub fn run(args: ExportArgs) -> Result<ExitCode> {
    let text = crate::tasks::read_config(args.config.as_deref())?;
    let task = rtqmdp_serve::solve::build_named(
        args.task.name,
        text.as_deref(),
        args.config.as_deref(),
        args.discount,
    )?;
    export(task.model(), task.as_ref(), &args)
}

fn export(model: &dyn Model, task: &dyn BuiltTask, args: &ExportArgs) -> Result<ExitCode> {
    let n = model.space().len();
    let nnz = estimate_nonzeros(model, (n / 20_000).max(1));
    let bytes = estimated_bytes(nnz, n + 1, model.n_actions());
    let gib = bytes as f64 / (1u64 << 30) as f64;
    let limit = match args.max_gib {
        Some(g) if g.is_finite() && g > 0.0 => g,
        Some(g) => bail!(
            "--max-gib: expected a finite positive number of GiB, got {}",
            crate::limits::short_number(g)
        ),
        None => available_gib() / 2.0,
    };
    if gib > limit {
        bail!(
            "the explicit {} MDP would have about {:.2e} non-zeros and need about {gib:.1} GiB in memory and on disk \
             (limit {limit:.1} GiB; raise it with --max-gib, or export a coarser grid with --config)",
            args.task.name,
            nnz as f64
        );
    }
    eprintln!(
        "building {} rows x {} actions (about {:.2e} non-zeros, {gib:.2} GiB) ...",
        n + 1,
        model.n_actions(),
        nnz as f64
    );
    let mdp = build_explicit(model);
    let header = rtqmdp_policy::PolicyHeader {
        task: args.task.name.into(),
        space: model.space().clone(),
        actions: (0..model.n_actions())
            .map(|a| model.action_info(a))
            .collect(),
        config_hash: task.config_hash().into(),
        solve: serde_json::Value::Null,
    };
    let info = serde_json::json!({
        "task": args.task.name,
        "config_hash": task.config_hash(),
        "rows": "grid cells in global order (sub-spaces in the order listed, each row-major like the .npy export), then one absorbing out-of-domain row",
        "terminal_rows": "final and out-of-domain cells are absorbing: self-loop, reward 0; their values are folded into R",
        "discount": model.discount(),
        "grid": GridJson::from_header(&header),
    });
    mdp.write_npz(model, &info, &args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!("wrote {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}
