//! The paper's Fig. 4: keeper trajectories of π\* with the state known, from six start poses
//! and balls, drawn with their arrows and written as `rollouts.csv`.

use crate::ExperimentError;
use rtqmdp_plot::FieldPlot;
use rtqmdp_policy::write_atomically;
use rtqmdp_tasks::KeeperTask;
use rtqmdp_tasks::keeper::RolloutEnd;
use rtqmdp_world::{Pose, rng_from_seed};
use std::path::Path;

/// A start pose (x mm, y mm, θ deg) and a static ball (field x, y mm; `None`: no ball in sight).
pub type Fig4Start = ((f64, f64, f64), Option<(f64, f64)>);

/// Step limit of a Fig. 4 rollout (the default of `rtqmdp plot rollouts`; `reproduce` uses it).
pub const MAX_STEPS: usize = 200;

/// The six starts of Fig. 4.
pub const FIG4_STARTS: [Fig4Start; 6] = [
    ((1300.0, 0.0, 180.0), None),
    ((1200.0, 900.0, 0.0), Some((1700.0, -700.0))),
    ((1900.0, -900.0, 90.0), Some((1300.0, 400.0))),
    ((1500.0, -1000.0, 45.0), Some((1150.0, -250.0))),
    ((1900.0, 800.0, -90.0), Some((1250.0, 750.0))),
    ((1600.0, 300.0, -150.0), Some((2050.0, -600.0))),
];

/// Draws Fig. 4 into `out` (fig4.png, fig4.svg, rollouts.csv) and returns one line per rollout.
pub fn draw(
    keeper: &KeeperTask,
    policy: &[u8],
    out: &Path,
    seed: u64,
    max_steps: usize,
) -> Result<Vec<String>, ExperimentError> {
    std::fs::create_dir_all(out).map_err(crate::error::io_error(out))?;
    let mut plot = FieldPlot::new(
        keeper.world(),
        "Fig. 4: keeper trajectories of the optimal policy with the state known",
    );
    plot.zoom((850.0, 2550.0), (-1500.0, 1500.0))
        .width(900)
        .arrow_length(90.0);
    let mut csv =
        crate::table::CsvText::new(&["rollout", "step", "x", "y", "theta", "action", "end"]);
    let mut rng = rng_from_seed(seed, 0);
    let mut lines = Vec::new();
    for (i, &((x, y, t), ball)) in FIG4_STARTS.iter().enumerate() {
        let r = keeper.rollout(
            policy,
            Pose::from_degrees(x, y, t),
            ball,
            max_steps,
            &mut rng,
        );
        let end = match r.end {
            RolloutEnd::Final(case) => serde_json::to_value(case)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_else(|| "final".into()),
            RolloutEnd::OutOfDomain => "out_of_domain".into(),
            RolloutEnd::StepLimit => "step_limit".into(),
        };
        for (k, p) in r.poses.iter().enumerate() {
            let action = r
                .actions
                .get(k)
                .map(|&a| keeper.world().actions.get(a as usize).name.clone())
                .unwrap_or_default();
            csv.row([
                i.to_string(),
                k.to_string(),
                format!("{:.1}", p.x),
                format!("{:.1}", p.y),
                format!("{:.2}", p.theta_deg()),
                action,
                end.clone(),
            ]);
        }
        let label = match ball {
            Some(_) => format!("{}: {} steps, {end}", i + 1, r.actions.len()),
            None => format!("{} (no ball): {} steps, {end}", i + 1, r.actions.len()),
        };
        plot.add_trajectory_with_arrows(&r.poses, &label, 3);
        if let Some((bx, by)) = ball {
            plot.add_point(bx, by, "");
        }
        lines.push(format!("rollout {label}"));
    }
    plot.save_png(out.join("fig4.png"))?;
    plot.save_svg(out.join("fig4.svg"))?;
    let csv = csv.finish();
    write_atomically(&out.join("rollouts.csv"), |w| w.write_all(csv.as_bytes()))?;
    Ok(lines)
}
