//! Figures a solve writes beside its files ([`ServedTask::figures`](crate::ServedTask::figures)).

use crate::error::ServeError;
use rtqmdp_mdp::OUT_OF_DOMAIN_CODE;
use rtqmdp_policy::StateArrays;
use rtqmdp_tasks::NavigateTask;
use std::path::Path;

/// V\* of the navigation task as a heat map per heading layer (`states` over the task's
/// grid), out-of-domain cells dark, written as the PNG `path`. Only the cells the panels'
/// pixels show are read into the picture (the colour scale is that of every cell), so a
/// building-scale map costs no dense copy.
pub(crate) fn navigate_heat_map(
    t: &NavigateTask,
    states: &dyn StateArrays,
    path: &Path,
) -> Result<(), ServeError> {
    let [nx, ny, nt] = t.model().dims();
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
    let (xs, ys) = h.drawn_cells();
    let slice = ny * nt;
    let (mut values, mut codes) = (vec![0.0f32; slice], vec![0u8; slice]);
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    // layers[it][px * ys.len() + py]
    let mut layers = vec![vec![None; xs.len() * ys.len()]; nt];
    let mut drawn = xs.iter().enumerate().peekable();
    for ix in 0..nx {
        states.fill(ix * slice, &mut values, &mut codes);
        for (&v, &c) in values.iter().zip(&codes) {
            if c != OUT_OF_DOMAIN_CODE {
                (lo, hi) = (lo.min(v), hi.max(v));
            }
        }
        while let Some((px, _)) = drawn.next_if(|&(_, &x)| x == ix) {
            for (py, &iy) in ys.iter().enumerate() {
                for (it, layer) in layers.iter_mut().enumerate() {
                    let s = iy * nt + it;
                    layer[px * ys.len() + py] =
                        (codes[s] != OUT_OF_DOMAIN_CODE).then_some(values[s]);
                }
            }
        }
    }
    for (it, layer) in layers.into_iter().enumerate() {
        h.drawn_panel(
            &format!("θ = {:.2} rad", theta.centre(it).to_radians()),
            layer,
        );
    }
    if lo <= hi {
        h.range(lo, hi);
    }
    h.save_png(path)?;
    Ok(())
}
