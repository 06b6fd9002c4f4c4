//! Figures a solve writes beside its files ([`ServedTask::figures`](crate::ServedTask::figures)).

use crate::error::ServeError;
use rtqmdp_mdp::Model;
use rtqmdp_tasks::NavigateTask;
use std::path::Path;

/// V\* of the navigation task as a heat map per heading layer (`values` indexed as the task's
/// grid), out-of-domain cells dark, written as the PNG `path`.
pub(crate) fn navigate_heat_map(
    t: &NavigateTask,
    values: &[f32],
    path: &Path,
) -> Result<(), ServeError> {
    let [nx, ny, nt] = t.backup().model().dims();
    let theta = &t.grid().axes()[2];
    let g = t.config().goal.unwrap_or_default();
    let mut h = rtqmdp_plot::HeatMapGrid::new(
        &format!(
            "V* of navigate on {}, goal ({:.2} m, {:.2} m, {:.2} rad), per heading",
            t.config().map.display(),
            g[0],
            g[1],
            g[2]
        ),
        nx,
        ny,
    );
    for it in 0..nt {
        let layer = (0..nx * ny)
            .map(|xy| {
                let s = xy * nt + it;
                (t.cell_kind(s) != rtqmdp_mdp::CellKind::OutOfDomain).then_some(values[s])
            })
            .collect();
        h.panel(
            &format!("θ = {:.2} rad", theta.centre(it).to_radians()),
            layer,
        );
    }
    h.save_png(path)?;
    Ok(())
}
