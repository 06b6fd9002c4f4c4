//! Locating continuous poses in the cells of a pose grid fast: the successor loops of
//! tasks on (x, y, θ) grids use these instead of `GridSpace::locate`.

use rtqmdp_grid::Axis;

/// [`Axis::locate`] with a fast path for a periodic axis: a value already inside `[lo, hi)`
/// needs no `rem_euclid`; the result is the same.
#[inline(always)]
pub fn locate_exact(ax: &Axis, v: f64) -> Option<usize> {
    let t = (v - ax.lo) / ax.width;
    // (`count as i64 as f64` and the unchecked conversion are `count as f64` and `t as usize`
    // here, cheaper: a grid has fewer than 2⁶³ cells and 0 ≤ t < count)
    if t >= 0.0 && t < ax.count as i64 as f64 {
        // SAFETY: 0 ≤ t < count ≤ i64::MAX, so t truncates to an i64 in range.
        Some(unsafe { t.to_int_unchecked::<i64>() } as usize)
    } else if ax.periodic {
        ax.locate(v)
    } else {
        None
    }
}

/// An axis for the successor loop: multiplies by the reciprocal width instead of dividing, so
/// a point within a rounding error of a cell boundary may land in the neighbouring cell.
#[derive(Debug, Clone, Copy, Default)]
pub struct FastAxis {
    /// Lower edge of the axis.
    pub lo: f64,
    /// 1 / cell width.
    pub inv_width: f64,
    /// Number of cells as f64.
    pub count_f: f64,
    /// Number of cells.
    pub count: usize,
    /// hi − lo.
    pub span: f64,
    /// Whether the axis wraps around (θ).
    pub periodic: bool,
}

impl FastAxis {
    /// The fast form of `a`.
    pub fn new(a: &Axis) -> Self {
        Self {
            lo: a.lo,
            inv_width: 1.0 / a.width,
            count_f: a.count as f64,
            count: a.count,
            span: a.hi - a.lo,
            periodic: a.periodic,
        }
    }

    /// The cell of `v` (wrapped on a periodic axis), `None` outside.
    #[inline(always)]
    pub fn locate(&self, v: f64) -> Option<usize> {
        let t = (v - self.lo) * self.inv_width;
        if t >= 0.0 && t < self.count_f {
            Some(t as usize)
        } else if self.periodic && v.is_finite() {
            let t = (v - self.lo).rem_euclid(self.span) * self.inv_width;
            Some((t as usize).min(self.count - 1))
        } else {
            None
        }
    }
}

/// Pose cell of (x, y, θ) on a pose grid, as `GridSpace::locate` finds it.
#[inline(always)]
pub fn pose_cell_exact(grid: &rtqmdp_grid::GridSpace, x: f64, y: f64, theta: f64) -> Option<usize> {
    let (ax, st) = (grid.axes(), grid.strides());
    Some(
        locate_exact(&ax[0], x)? * st[0]
            + locate_exact(&ax[1], y)? * st[1]
            + locate_exact(&ax[2], theta.to_degrees())? * st[2],
    )
}

/// Grid constants of a pose grid for the successor loop.
#[derive(Debug, Clone, Copy, Default)]
pub struct FastPoseGrid {
    /// The x axis \[mm\].
    pub x: FastAxis,
    /// The y axis \[mm\].
    pub y: FastAxis,
    /// The θ axis \[degrees\].
    pub theta: FastAxis,
    /// Stride of x in the pose index.
    pub sx: usize,
    /// Stride of y in the pose index (θ's is 1).
    pub sy: usize,
}

impl FastPoseGrid {
    /// The fast form of a pose grid whose axes are (x, y, θ) with θ innermost.
    pub fn new(grid: &rtqmdp_grid::GridSpace) -> Self {
        let (ax, st) = (grid.axes(), grid.strides());
        debug_assert_eq!(st[2], 1);
        Self {
            x: FastAxis::new(&ax[0]),
            y: FastAxis::new(&ax[1]),
            theta: FastAxis::new(&ax[2]),
            sx: st[0],
            sy: st[1],
        }
    }

    /// The pose cell of (x, y, θ \[rad\]), `None` outside the grid.
    #[inline(always)]
    pub fn cell(&self, x: f64, y: f64, theta: f64) -> Option<usize> {
        Some(
            self.x.locate(x)? * self.sx
                + self.y.locate(y)? * self.sy
                + self.theta.locate(theta.to_degrees())?,
        )
    }
}
