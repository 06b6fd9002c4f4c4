//! The keeper's classification tables: which pose cells are far enough from every wall and
//! every final region that a particle in them is regular whatever its exact pose.

use crate::task::ParticleTask;
use rtqmdp_tasks::KeeperTask;
use rtqmdp_tasks::keeper::BallView;
use std::f64::consts::PI;

/// Every point of the cell is free (the cell centre's clearance exceeds the robot radius by
/// more than half the cell diagonal), and the cell is not on the grid's edge.
const DEEP: u8 = 1;
/// Some pose of the cell may satisfy the x, y and θ conditions of final case (i).
const MAYBE_WAIT: u8 = 2;
/// Some pose of the cell may satisfy the x and θ conditions of final case (ii).
const MAYBE_POST: u8 = 4;

/// Margin \[mm or degrees\] by which the tables' conservative tests exceed Table 1(c)'s
/// thresholds (far more than any rounding of a cell bound).
const MARGIN: f64 = 1.0;

/// Per pose cell of the keeper: whether the continuous tests (walls, final states) can be
/// skipped for a particle in it ([`ParticleTask::prepare_with`]). The tests are
/// conservative, so a skipped test would have found the particle free and regular.
#[derive(Debug, Clone, Default)]
pub struct KeeperTables {
    bits: Vec<u8>,
}

impl KeeperTables {
    /// The tables of `task` (one clearance computation per pose cell).
    pub fn new(task: &KeeperTask) -> Self {
        let grid = task.pose_grid();
        let ax = grid.axes();
        let field = &ParticleTask::world(task).field;
        let f = &task.config().finals;
        let (w, c) = (&f.wait_in_goal, &f.close_post);
        let half_diag = 0.5 * ax[0].width.hypot(ax[1].width);
        let mut idx = [0usize; 3];
        let bits = (0..grid.len())
            .map(|p| {
                grid.unflat(p, &mut idx);
                let (x0, y0, t0) = (ax[0].lower(idx[0]), ax[1].lower(idx[1]), ax[2].lower(idx[2]));
                let (x1, y1, t1) = (x0 + ax[0].width, y0 + ax[1].width, t0 + ax[2].width);
                let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
                let interior = idx[0] >= 1 && idx[0] + 1 < ax[0].count && idx[1] >= 1 && idx[1] + 1 < ax[1].count;
                let deep = interior && field.inside_walls(cx, cy) && field.clearance(cx, cy) >= field.robot_radius() + half_diag + MARGIN;
                let max_th = t0.abs().max(t1.abs());
                let wait = x1 > w.x - w.half_x - MARGIN
                    && x0 < w.x + w.half_x + MARGIN
                    && y1 > -w.half_y - MARGIN
                    && y0 < w.half_y + MARGIN
                    && max_th > w.min_abs_theta - MARGIN;
                let post = x1 > c.x_min - MARGIN && x0 < c.x_max + MARGIN && max_th > c.min_abs_theta - MARGIN;
                (deep as u8 * DEEP) | (wait as u8 * MAYBE_WAIT) | (post as u8 * MAYBE_POST)
            })
            .collect();
        Self { bits }
    }

    /// True when a particle with heading `theta` (rad) in pose cell `p` and ball `view` is
    /// certainly free and not final ([`KeeperTask::classify`] would return regular).
    #[inline]
    pub(crate) fn surely_regular(&self, task: &KeeperTask, p: usize, theta: f64, view: &BallView) -> bool {
        // An unwrapped heading is judged by its own |θ|, not by its cell.
        if !(-PI..PI).contains(&theta) {
            return false;
        }
        let b = self.bits[p];
        if b & (DEEP | MAYBE_WAIT) != DEEP {
            return false;
        }
        match *view {
            BallView::Invisible => true,
            BallView::Visible { r, phi } => {
                let s = &task.config().finals.secure_ball;
                b & MAYBE_POST == 0 && !(phi.to_degrees().abs() < s.max_abs_phi + MARGIN && r < s.max_r + MARGIN)
            }
            BallView::Touched => false,
        }
    }
}
