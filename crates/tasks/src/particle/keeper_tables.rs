//! The keeper's classification tables: which pose cells are far enough from every wall and
//! every final region that a particle in them is regular whatever its exact pose, and, for
//! the cells near a wall, a fine raster of the positions that are certainly free.

use crate::KeeperTask;
use crate::keeper::BallView;
use rtqmdp_decide::ParticleTask;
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

/// Side \[mm\] of the squares of the free raster.
const RASTER: f64 = 10.0;

/// Per pose cell of the keeper: whether the continuous tests (walls, final states) can be
/// skipped for a particle in it ([`ParticleTask::prepare_with`]). The tests are
/// conservative, so a skipped test would have found the particle free and regular.
#[derive(Debug, Clone, Default)]
pub struct KeeperTables {
    bits: Vec<u8>,
    /// The grid's box `[x0, x1) × [y0, y1)` (the domain test of `KeeperTask::classify`).
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    /// Squares of side [`RASTER`] over the box, row by row (`nx` per row): bit set when every
    /// point of the square is free (`Field::is_free`), by the same clearance argument as
    /// [`DEEP`] (the clearance at the square's centre exceeds the robot radius by more than
    /// half the square's diagonal). Set only where it matters: in pose cells that are not
    /// [`DEEP`].
    free: Vec<u64>,
    nx: usize,
    ny: usize,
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
                let (x0, y0, t0) = (
                    ax[0].lower(idx[0]),
                    ax[1].lower(idx[1]),
                    ax[2].lower(idx[2]),
                );
                let (x1, y1, t1) = (x0 + ax[0].width, y0 + ax[1].width, t0 + ax[2].width);
                let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
                let interior = idx[0] >= 1
                    && idx[0] + 1 < ax[0].count
                    && idx[1] >= 1
                    && idx[1] + 1 < ax[1].count;
                let deep = interior
                    && field.inside_walls(cx, cy)
                    && field.clearance(cx, cy) >= field.robot_radius() + half_diag + MARGIN;
                let max_th = t0.abs().max(t1.abs());
                let wait = x1 > w.x - w.half_x - MARGIN
                    && x0 < w.x + w.half_x + MARGIN
                    && y1 > -w.half_y - MARGIN
                    && y0 < w.half_y + MARGIN
                    && max_th > w.min_abs_theta - MARGIN;
                let post = x1 > c.x_min - MARGIN
                    && x0 < c.x_max + MARGIN
                    && max_th > c.min_abs_theta - MARGIN;
                (deep as u8 * DEEP) | (wait as u8 * MAYBE_WAIT) | (post as u8 * MAYBE_POST)
            })
            .collect::<Vec<u8>>();
        let g = &task.config().grid;
        let (x0, x1, y0, y1) = (g.x.lo, g.x.hi, g.y.lo, g.y.hi);
        let nx = ((x1 - x0) / RASTER).ceil() as usize;
        let ny = ((y1 - y0) / RASTER).ceil() as usize;
        let mut free = vec![0u64; (nx * ny).div_ceil(64)];
        // (x, y) columns of pose cells where some heading's cell is not DEEP
        let (sx, sy) = (grid.strides()[0], grid.strides()[1]);
        let shallow = |ix: usize, iy: usize| {
            (0..ax[2].count).any(|it| bits[ix * sx + iy * sy + it] & DEEP == 0)
        };
        let r = field.robot_radius();
        // the necessary conditions `Field::is_free` tests before the clearance
        let (bx, by) = (
            field.half_length() + field.goal_depth() - r,
            field.half_width() - r,
        );
        let half = 0.5 * RASTER * std::f64::consts::SQRT_2;
        for j in 0..ny {
            for i in 0..nx {
                let (xa, ya) = (x0 + i as f64 * RASTER, y0 + j as f64 * RASTER);
                let (xb, yb) = (xa + RASTER, ya + RASTER);
                let (cx, cy) = (0.5 * (xa + xb), 0.5 * (ya + yb));
                let (Some(ix), Some(iy)) = (ax[0].locate(cx), ax[1].locate(cy)) else {
                    continue;
                };
                if !shallow(ix, iy) {
                    continue;
                }
                let boxed =
                    xa.abs().max(xb.abs()) <= bx - MARGIN && ya.abs().max(yb.abs()) <= by - MARGIN;
                if boxed
                    && field.inside_walls(cx, cy)
                    && field.clearance(cx, cy) >= r + half + MARGIN
                {
                    let k = j * nx + i;
                    free[k / 64] |= 1 << (k % 64);
                }
            }
        }
        Self {
            bits,
            x0,
            x1,
            y0,
            y1,
            free,
            nx,
            ny,
        }
    }

    /// True when `(x, y)` is certainly free: inside the grid's box and in a square of the
    /// free raster.
    #[inline]
    fn surely_free(&self, x: f64, y: f64) -> bool {
        if !(x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1) {
            return false;
        }
        // SAFETY: 0 ≤ (x − x0) / RASTER < nx + 1 (and likewise for y), far inside i64.
        let (fi, fj) = unsafe {
            (
                ((x - self.x0) * (1.0 / RASTER)).to_int_unchecked::<i64>(),
                ((y - self.y0) * (1.0 / RASTER)).to_int_unchecked::<i64>(),
            )
        };
        let i = (fi as usize).min(self.nx - 1);
        let j = (fj as usize).min(self.ny - 1);
        let k = j * self.nx + i;
        self.free[k / 64] >> (k % 64) & 1 != 0
    }

    /// True when a particle at `(x, y)` in pose cell `p` is certainly free and inside the
    /// grid's box (the tests [`KeeperTask::classify_free`] may skip).
    #[inline]
    pub(crate) fn surely_free_in(&self, p: usize, x: f64, y: f64) -> bool {
        self.bits[p] & DEEP != 0 || self.surely_free(x, y)
    }

    /// True when a particle at `(x, y)` with heading `theta` (rad) in pose cell `p` and ball
    /// `view` is certainly free and not final ([`KeeperTask::classify`] would return regular).
    #[inline]
    pub(crate) fn surely_regular(
        &self,
        task: &KeeperTask,
        p: usize,
        x: f64,
        y: f64,
        theta: f64,
        view: &BallView,
    ) -> bool {
        // An unwrapped heading is judged by its own |θ|, not by its cell.
        if !(-PI..PI).contains(&theta) {
            return false;
        }
        let b = self.bits[p];
        if b & MAYBE_WAIT != 0 || (b & DEEP == 0 && !self.surely_free(x, y)) {
            return false;
        }
        match *view {
            BallView::Invisible => true,
            BallView::Visible { r, phi } => {
                let s = &task.config().finals.secure_ball;
                b & MAYBE_POST == 0
                    && !(phi.to_degrees().abs() < s.max_abs_phi + MARGIN && r < s.max_r + MARGIN)
            }
            BallView::Touched => false,
        }
    }
}
