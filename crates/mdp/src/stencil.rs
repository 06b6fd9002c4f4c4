//! Compiled Bellman operators: [`StencilBackup`] for translation-invariant pose-grid tasks and
//! [`CsrBackup`] for any [`Model`] compiled once into successor lists.
//!
//! Both accumulate every Q in `f64` in the model's successor order, computing each term as
//! `p · (r + γ V(s'))` exactly as [`ExplicitBackup`](crate::ExplicitBackup) does, so on the same
//! model and sweep mode they give **bit-identical** values and policies (the tests check it).
//!
//! # The stencil kernel
//!
//! A [`StencilModel`] is a grid `nx × ny × nt` (x, y, heading; row-major, heading fastest)
//! whose transitions do not depend on the x-y cell: from heading cell `it` action `a` lands at
//! offset `(dix, diy)` in heading cell `itheta` with probability `p`, one stencil per
//! `(it, a)`. The reward of a transition is a function of where it lands: the landing reward of
//! the destination x-y cell, or [`StencilModel::out_reward`] when it lands out of the domain
//! (off the grid or on a cell that is out of the domain).
//!
//! Each sweep first writes `u(s') = r(s') + γ V(s')` into a value array **padded** by the
//! stencil's reach on every x-y border, whose padding and out-of-domain cells hold the constant
//! `r_out + γ V_out`. A stencil entry is then a (flat offset, weight) pair and
//! `Q(s, a) = Σ_e p_e · u(base(s) + offset_e)` runs with no bounds or domain checks. The padded
//! buffers are allocated once in [`StencilBackup::new`] (the Gauss–Seidel blocks' working
//! copies on the first sweep with a given block size); a sweep allocates nothing.
//!
//! Two layouts of the padded array serve the two sweep modes:
//!
//! * **Gauss–Seidel** keeps the state order (heading fastest) and backs up one state at a
//!   time in that order, four actions in lockstep, as its semantics require (a backup reads the
//!   values already updated in its block).
//! * **Jacobi** uses a heading-major copy: one padded x-y plane per heading cell, y fastest,
//!   rows rounded up to the vector width. Since the stencil does not depend on the x-y cell,
//!   one entry `(offset, p)` applies to a whole run of consecutive y cells of one heading and
//!   reads them with one contiguous load: the kernel vectorises across states (runs of 8 or
//!   32 y cells, two actions in lockstep), not across entries. Each lane sums its own Q in the
//!   same entry order with separate IEEE multiplies and adds (no fused multiply-add), so the
//!   values are those of the scalar kernel bit for bit, on AVX-512, AVX2 (detected at run time)
//!   or the portable build alike.
//!
//! Gauss–Seidel blocks are whole x-slices (`ny · nt` states): a block of `block` states is
//! rounded down to whole slices (at least one). Blocks are fixed by the mode, never by the
//! thread count, so results do not depend on it.

use crate::backup::{StateBackup, chunked_sweep, terminal_code};
use crate::model::{CellKind, FINAL_CODE, MAX_ACTIONS, Model, OUT_OF_DOMAIN_CODE, Successor};
use crate::{Backup, MdpError, SweepMode};
use rayon::prelude::*;
use rtqmdp_grid::{GridSpace, StateSpace};
use std::sync::Mutex;

/// One entry of a pose stencil: the destination's x-y cell offset and heading cell, with its
/// probability.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StencilStep {
    /// Offset in x cells.
    pub dix: i32,
    /// Offset in y cells.
    pub diy: i32,
    /// Destination heading cell (absolute index).
    pub itheta: u32,
    /// Probability.
    pub p: f32,
}

/// A translation-invariant MDP over a 3-axis pose grid (x, y, heading, heading fastest).
///
/// It is a [`Model`] itself (successors visited with bounds checks, for checking and export);
/// [`StencilBackup`] is its fast Bellman operator.
#[derive(Debug, Clone)]
pub struct StencilModel {
    space: StateSpace,
    dims: [usize; 3],
    n_actions: usize,
    /// `stencils[it * m + a]`.
    stencils: Vec<Vec<StencilStep>>,
    kinds: Vec<CellKind>,
    landing_reward: Vec<f32>,
    out_reward: f32,
    discount: f64,
    out_value: f32,
}

/// The cell counts `[nx, ny, nt]` of a 3-axis grid.
fn dims_of(grid: &GridSpace) -> Result<[usize; 3], MdpError> {
    let shape = grid.shape();
    match shape.as_slice() {
        &[nx, ny, nt] => Ok([nx, ny, nt]),
        _ => Err(MdpError::BadParameter {
            field: "grid",
            expected: "a grid of three axes (x, y, heading)",
            got: format!("{} axes", shape.len()),
        }),
    }
}

impl StencilModel {
    /// A stencil model over `grid` (three axes: x, y, heading) with `n_actions` actions;
    /// `stencils[it * n_actions + a]` is the stencil of action `a` from heading cell `it`,
    /// `kinds` the kind of every state, `landing_reward[ix * ny + iy]` the reward of a
    /// transition landing in x-y cell `(ix, iy)`, `out_reward` that of one landing out of the
    /// domain, `out_value` the value of being out of the domain.
    ///
    /// Checks the sizes, the discount, that every stencil's probabilities lie in \[0, 1\] and sum
    /// to 1 within 1e-4, that heading targets exist, and that rewards and terminal values are
    /// finite.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        grid: GridSpace,
        n_actions: usize,
        stencils: Vec<Vec<StencilStep>>,
        kinds: Vec<CellKind>,
        landing_reward: Vec<f32>,
        out_reward: f32,
        discount: f64,
        out_value: f32,
    ) -> Result<Self, MdpError> {
        let dims = dims_of(&grid)?;
        let [nx, ny, nt] = dims;
        let bad = |field, expected, got: String| MdpError::BadParameter {
            field,
            expected,
            got,
        };
        if n_actions == 0 || n_actions > MAX_ACTIONS {
            return Err(MdpError::ActionCount {
                max: MAX_ACTIONS,
                got: n_actions,
            });
        }
        if !(discount > 0.0 && discount <= 1.0) {
            return Err(bad("discount", "a number in (0, 1]", discount.to_string()));
        }
        if stencils.len() != nt * n_actions {
            return Err(bad(
                "stencils",
                "one stencil per (heading cell, action)",
                stencils.len().to_string(),
            ));
        }
        if kinds.len() != nx * ny * nt {
            return Err(bad("kinds", "one kind per state", kinds.len().to_string()));
        }
        if landing_reward.len() != nx * ny {
            return Err(bad(
                "landing_reward",
                "one reward per x-y cell",
                landing_reward.len().to_string(),
            ));
        }
        if !out_reward.is_finite() || !out_value.is_finite() {
            return Err(bad(
                "out_reward",
                "finite out-of-domain reward and value",
                format!("{out_reward}, {out_value}"),
            ));
        }
        if let Some(r) = landing_reward.iter().find(|r| !r.is_finite()) {
            return Err(bad("landing_reward", "finite rewards", r.to_string()));
        }
        for (s, k) in kinds.iter().enumerate() {
            if let CellKind::Final(v) = k
                && !v.is_finite()
            {
                return Err(MdpError::BadModel {
                    state: s,
                    action: 0,
                    what: format!("final value {v} is not finite"),
                });
            }
        }
        for (k, st) in stencils.iter().enumerate() {
            let what = if st.iter().any(|e| e.itheta as usize >= nt) {
                Some("a heading target is not a heading cell".to_string())
            } else if st.iter().any(|e| !(0.0..=1.0).contains(&e.p)) {
                Some("a probability is outside [0, 1]".to_string())
            } else {
                let total: f64 = st.iter().map(|e| e.p as f64).sum();
                ((total - 1.0).abs() > 1e-4).then(|| format!("probabilities sum to {total}, not 1"))
            };
            if let Some(what) = what {
                return Err(MdpError::BadModel {
                    state: k / n_actions,
                    action: k % n_actions,
                    what: format!("stencil of heading cell {}: {what}", k / n_actions),
                });
            }
        }
        Ok(Self {
            space: StateSpace::single(grid),
            dims,
            n_actions,
            stencils,
            kinds,
            landing_reward,
            out_reward,
            discount,
            out_value,
        })
    }

    /// `[nx, ny, nt]`.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The stencil of action `a` from heading cell `it`.
    pub fn stencil(&self, it: usize, a: usize) -> &[StencilStep] {
        &self.stencils[it * self.n_actions + a]
    }

    /// Reward of a transition landing out of the domain.
    pub fn out_reward(&self) -> f32 {
        self.out_reward
    }

    /// Reward of a transition landing in x-y cell `(ix, iy)`.
    pub fn landing_reward(&self, ix: usize, iy: usize) -> f32 {
        self.landing_reward[ix * self.dims[1] + iy]
    }

    /// The landing state of entry `e` from state `s`, or `None` when it is out of the domain.
    #[inline]
    fn target(&self, s: usize, e: &StencilStep) -> Option<usize> {
        let [nx, ny, nt] = self.dims;
        let (ix, iy) = ((s / (ny * nt)) as i64, ((s / nt) % ny) as i64);
        let (jx, jy) = (ix + e.dix as i64, iy + e.diy as i64);
        if jx < 0 || jy < 0 || jx >= nx as i64 || jy >= ny as i64 {
            return None;
        }
        let q = (jx as usize * ny + jy as usize) * nt + e.itheta as usize;
        (self.kinds[q] != CellKind::OutOfDomain).then_some(q)
    }
}

impl Model for StencilModel {
    fn space(&self) -> &StateSpace {
        &self.space
    }
    fn n_actions(&self) -> usize {
        self.n_actions
    }
    fn discount(&self) -> f64 {
        self.discount
    }
    fn cell_kind(&self, s: usize) -> CellKind {
        self.kinds[s]
    }
    fn out_of_domain_value(&self) -> f32 {
        self.out_value
    }
    fn successors(&self, s: usize, a: usize, visit: &mut dyn FnMut(Successor, f32, f32)) {
        let [_, ny, nt] = self.dims;
        for e in self.stencil(s % nt, a) {
            match self.target(s, e) {
                Some(q) => visit(
                    Successor::State(q),
                    e.p,
                    self.landing_reward[q / (ny * nt) * ny + (q / nt) % ny],
                ),
                None => visit(Successor::OutOfDomain, e.p, self.out_reward),
            }
        }
    }
}

/// The compiled Bellman operator of a [`StencilModel`] (see the [module docs](self)).
pub struct StencilBackup {
    model: StencilModel,
    /// Padding in x-y cells on every border.
    pad: usize,
    /// Padded y count `ny + 2 pad`.
    pny: usize,
    /// `starts[k]..starts[k + 1]`: the entries of stencil `k = it * m + a`.
    starts: Vec<usize>,
    offsets: Vec<isize>,
    probs: Vec<f64>,
    /// 0 regular, 1 final, 2 out of the domain.
    kinds: Vec<u8>,
    fixed: Vec<f32>,
    /// `r + γ V` of any out-of-domain landing.
    u_out: f64,
    /// The previous sweep's padded `u`, and the Gauss–Seidel blocks' working copies.
    buffers: Mutex<(Vec<f64>, GsBlocks)>,
    /// The heading-major layout of the Jacobi kernel (see [`Lanes`]).
    lanes: Lanes,
    /// Which instruction set the Jacobi kernel runs with.
    simd: Simd,
}

/// The heading-major padded layout of the vectorised Jacobi kernel: one padded x-y plane per
/// heading cell, y fastest, each padded row `ny` rounded up to [`LANE`] plus `2 pad` long, so
/// that a stencil entry read for a run of consecutive y cells of one heading is one contiguous
/// load, and every lane of a run ending past `ny` still reads inside its row.
struct Lanes {
    /// Padded row length `round_up(ny, LANE) + 2 pad`.
    pny: usize,
    /// Cells per heading plane `(nx + 2 pad) · pny`.
    plane: usize,
    /// Entry offsets in this layout, `itheta · plane + dix · pny + diy` (the same entry order
    /// as `StencilBackup::offsets`).
    offsets: Vec<isize>,
    /// Whether any state of the run of [`LANE`] y cells starting at `iy = LANE · c` of
    /// x-slice `ix` and heading `it` is regular, at `(it · nx + ix) · ny_runs + c`.
    live: Vec<bool>,
    /// Runs of [`LANE`] y cells per row, `ceil(ny / LANE)`.
    ny_runs: usize,
    /// The padded `u` of the previous sweep in this layout.
    u: Mutex<Vec<f64>>,
}

/// y cells per vector run of the Jacobi kernel (one AVX-512 register of `f64`).
const LANE: usize = 8;

/// y cells backed up together by the Jacobi kernel when the row has room: four runs of
/// [`LANE`] (four independent dependency chains per action and entry).
const WIDE: usize = 4 * LANE;

/// The instruction set of the vectorised Jacobi kernel, detected once at run time. Every
/// choice computes the same values bit for bit (separate IEEE multiplies and adds in the same
/// order per lane; no fused multiply-add).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Simd {
    /// Whatever the compilation target allows (SSE2 on x86-64).
    Portable,
    /// AVX2.
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// AVX-512F.
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Simd {
    fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Simd::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Simd::Avx2;
            }
        }
        Simd::Portable
    }

    /// Every choice this machine supports (for the tests).
    #[cfg(test)]
    fn supported() -> Vec<Self> {
        let mut all = vec![Simd::Portable];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                all.push(Simd::Avx2);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                all.push(Simd::Avx512);
            }
        }
        all
    }
}

/// Jacobi sweeps split the work into chunks of this many x-slices at most (any split gives
/// the same result).
const JACOBI_SLICES: usize = 4;

/// The working copies of the Gauss–Seidel blocks: block `c` (x-slices `c · slices ..`) gets
/// its own padded `u` over its slices and `pad` slices either side, copied from the previous
/// sweep's before the block runs and updated in place, so that a backup reads the values of
/// its own block already updated this sweep and the previous sweep's everywhere else with no
/// test per read.
struct GsBlocks {
    /// x-slices per block the copies are sized for (0: none yet).
    slices: usize,
    copies: Vec<Vec<f64>>,
}

/// Where a run of the Jacobi kernel writes: the chunk's values and codes (state `first` at
/// index 0), the previous values and the running max change.
struct LaneOut<'a> {
    first: usize,
    v: &'a [f32],
    vn: &'a mut [f32],
    pn: &'a mut [u8],
    max_change: &'a mut f32,
}

/// Per lane: when `q > best` (strictly: the lowest action wins ties), `best = q` and the best
/// action becomes `a`.
#[inline(always)]
fn keep_best<const W: usize>(best: &mut [f64; W], best_a: &mut [f64; W], q: &[f64; W], a: usize) {
    let af = a as f64;
    for l in 0..W {
        let gt = q[l] > best[l];
        best[l] = if gt { q[l] } else { best[l] };
        best_a[l] = if gt { af } else { best_a[l] };
    }
}

/// A pointer the tasks of [`StencilBackup::fill_lanes`] write through, each its own cells.
struct SharedMut(*mut f64);
// SAFETY: the tasks sharing it write disjoint cells (see `fill_lanes`).
unsafe impl Sync for SharedMut {}

/// The Jacobi kernel compiled for AVX2 (runs of [`LANE`] y cells: two registers).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn jacobi_avx2(
    b: &StencilBackup,
    ix0: usize,
    lu: &[f64],
    v: &[f32],
    vn: &mut [f32],
    pn: &mut [u8],
) -> f32 {
    b.jacobi_lanes::<LANE>(ix0, lu, v, vn, pn)
}

/// The Jacobi kernel compiled for AVX-512F (runs of [`WIDE`] y cells: four registers).
///
/// # Safety
/// The CPU must support AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn jacobi_avx512(
    b: &StencilBackup,
    ix0: usize,
    lu: &[f64],
    v: &[f32],
    vn: &mut [f32],
    pn: &mut [u8],
) -> f32 {
    b.jacobi_lanes::<WIDE>(ix0, lu, v, vn, pn)
}

impl StencilBackup {
    /// Compiles `model`: stencils into flat offsets of the padded array, the two padded
    /// buffers (allocated here, once).
    pub fn new(model: StencilModel) -> Result<Self, MdpError> {
        let [nx, ny, nt] = model.dims;
        let m = model.n_actions;
        let pad = model
            .stencils
            .iter()
            .flatten()
            .map(|e| e.dix.unsigned_abs().max(e.diy.unsigned_abs()) as usize)
            .max()
            .unwrap_or(0);
        if pad > nx.max(ny) + 1 {
            return Err(MdpError::BadParameter {
                field: "stencils",
                expected: "offsets within the grid's extent",
                got: format!("an offset of {pad} cells"),
            });
        }
        let pny = ny + 2 * pad;
        let len = (nx + 2 * pad)
            .checked_mul(pny)
            .and_then(|c| c.checked_mul(nt))
            .ok_or(MdpError::BadParameter {
                field: "grid",
                expected: "a padded grid that fits in memory",
                got: format!("{nx} x {ny} x {nt} with padding {pad}"),
            })?;
        let mut starts = Vec::with_capacity(nt * m + 1);
        let (mut offsets, mut probs) = (Vec::new(), Vec::new());
        starts.push(0);
        for st in &model.stencils {
            for e in st {
                offsets.push(
                    (e.dix as isize * pny as isize + e.diy as isize) * nt as isize
                        + e.itheta as isize,
                );
                probs.push(e.p as f64);
            }
            starts.push(offsets.len());
        }
        let kinds: Vec<u8> = model
            .kinds
            .iter()
            .map(|k| match k {
                CellKind::Regular => 0,
                CellKind::Final(_) => 1,
                CellKind::OutOfDomain => 2,
            })
            .collect();
        let fixed = model
            .kinds
            .iter()
            .map(|k| match k {
                CellKind::Final(v) => *v,
                CellKind::OutOfDomain => model.out_value,
                CellKind::Regular => 0.0,
            })
            .collect();
        let u_out = model.out_reward as f64 + model.discount * model.out_value as f64;
        let ny_runs = ny.div_ceil(LANE);
        let lpny = ny_runs * LANE + 2 * pad;
        let plane = (nx + 2 * pad) * lpny;
        let lanes_len = plane.checked_mul(nt).ok_or(MdpError::BadParameter {
            field: "grid",
            expected: "a padded grid that fits in memory",
            got: format!("{nx} x {ny} x {nt} with padding {pad}"),
        })?;
        let lane_offsets = model
            .stencils
            .iter()
            .flatten()
            .map(|e| {
                e.itheta as isize * plane as isize + e.dix as isize * lpny as isize + e.diy as isize
            })
            .collect();
        let mut live = vec![false; nt * nx * ny_runs];
        for (s, &k) in kinds.iter().enumerate() {
            if k == 0 {
                let (ix, iy, it) = (s / (ny * nt), (s / nt) % ny, s % nt);
                live[(it * nx + ix) * ny_runs + iy / LANE] = true;
            }
        }
        let lanes = Lanes {
            pny: lpny,
            plane,
            offsets: lane_offsets,
            live,
            ny_runs,
            u: Mutex::new(vec![u_out; lanes_len]),
        };
        Ok(Self {
            pad,
            pny,
            starts,
            offsets,
            probs,
            kinds,
            fixed,
            u_out,
            buffers: Mutex::new((
                vec![u_out; len],
                GsBlocks {
                    slices: 0,
                    copies: Vec::new(),
                },
            )),
            lanes,
            simd: Simd::detect(),
            model,
        })
    }

    /// Mean number of entries of a stencil (successors per state-action backup).
    pub fn mean_stencil_len(&self) -> f64 {
        self.offsets.len() as f64 / (self.starts.len() - 1).max(1) as f64
    }

    /// The model.
    pub fn model(&self) -> &StencilModel {
        &self.model
    }

    /// Padded index of the heading-0 cell of x-y cell `(ix, iy)`.
    #[inline]
    fn base(&self, ix: usize, iy: usize) -> usize {
        ((ix + self.pad) * self.pny + iy + self.pad) * self.model.dims[2]
    }

    /// Number of padded cells per x-slice.
    fn slice_len(&self) -> usize {
        self.pny * self.model.dims[2]
    }

    /// `u = r + γ v` of state `s` (in x-y cell `xy`) for the padded array.
    #[inline]
    fn u_of(&self, s: usize, xy: usize, v: f32) -> f64 {
        if self.kinds[s] == 2 {
            self.u_out
        } else {
            self.model.landing_reward[xy] as f64 + self.model.discount * v as f64
        }
    }

    /// Writes `u` of every state into the padded `prev` (padding cells stay constant).
    fn fill(&self, v: &[f32], prev: &mut [f64]) {
        let [_, ny, nt] = self.model.dims;
        let sl = self.slice_len();
        let skip = self.pad * sl;
        let nx = self.model.dims[0];
        prev[skip..skip + nx * sl]
            .par_chunks_mut(sl)
            .enumerate()
            .for_each(|(ix, slice)| {
                for iy in 0..ny {
                    let xy = ix * ny + iy;
                    let b = (iy + self.pad) * nt;
                    for it in 0..nt {
                        let s = xy * nt + it;
                        slice[b + it] = self.u_of(s, xy, v[s]);
                    }
                }
            });
    }

    /// Writes `u` of every state into the heading-major padded `lu` (padding cells, and the
    /// lanes of a row past `ny`, stay constant).
    fn fill_lanes(&self, v: &[f32], lu: &mut [f64]) {
        let [nx, ny, nt] = self.model.dims;
        let (pad, pny, plane) = (self.pad, self.lanes.pny, self.lanes.plane);
        debug_assert_eq!(lu.len(), plane * nt);
        let out = SharedMut(lu.as_mut_ptr());
        (0..nx).into_par_iter().for_each(|ix| {
            let out = &out;
            // Row by row of each plane (sequential writes; the x-slice of `v` stays cached).
            for it in 0..nt {
                let row = it * plane + (ix + pad) * pny + pad;
                for iy in 0..ny {
                    let xy = ix * ny + iy;
                    let s = xy * nt + it;
                    let u = self.u_of(s, xy, v[s]);
                    // SAFETY: `row + iy` is the cell of x-y cell (ix, iy) in plane `it`, inside
                    // `lu` (len `plane * nt`), and only the task of `ix` writes the cells of
                    // x-row `ix`, so no two tasks write the same cell.
                    unsafe { *out.0.add(row + iy) = u };
                }
            }
        });
    }

    /// Backs up the x-slices `ix0..` that `vn`/`pn` hold in Jacobi mode with the vectorised
    /// kernel, reading the heading-major `lu`: for each x-slice and heading, runs of `WIDE`
    /// consecutive y cells starting at a run of [`LANE`] with a regular state (runs with none
    /// only write their terminal values; the last wide run is moved back to end at the row's
    /// end; runs of [`LANE`] in a row shorter than `WIDE`), each lane summing its own Q in the entry order of the
    /// scalar kernel (so bit for bit the same values).
    #[inline(always)]
    fn jacobi_lanes<const WIDE: usize>(
        &self,
        ix0: usize,
        lu: &[f64],
        v: &[f32],
        vn: &mut [f32],
        pn: &mut [u8],
    ) -> f32 {
        let [nx, ny, nt] = self.model.dims;
        let first = ix0 * ny * nt;
        let n_slices = vn.len() / (ny * nt);
        let runs = self.lanes.ny_runs;
        let mut max_change = 0.0f32;
        for ix in ix0..ix0 + n_slices {
            for it in 0..nt {
                let row_live = (it * nx + ix) * runs;
                let mut run = 0;
                while run < runs {
                    let iy = run * LANE;
                    let mut out = LaneOut {
                        first,
                        v,
                        vn: &mut *vn,
                        pn: &mut *pn,
                        max_change: &mut max_change,
                    };
                    let wide = WIDE / LANE;
                    if !self.lanes.live[row_live + run] {
                        // No regular state: the terminal values only, and a wide run starts
                        // at the next live run.
                        self.lane_run::<LANE>(ix, iy, it, lu, &mut out);
                        run += 1;
                    } else if run + wide <= runs {
                        self.lane_run::<WIDE>(ix, iy, it, lu, &mut out);
                        run += wide;
                    } else if runs >= wide {
                        // The row's last wide run, moved back to end at the row's end: it
                        // backs up some states a second time, to the same values.
                        self.lane_run::<WIDE>(ix, (runs - wide) * LANE, it, lu, &mut out);
                        run = runs;
                    } else {
                        self.lane_run::<LANE>(ix, iy, it, lu, &mut out);
                        run += 1;
                    }
                }
            }
        }
        max_change
    }

    /// `q[l] += p_e · u[base + offset_e + l]` for every lane `l` of entry `e`.
    #[inline(always)]
    fn add_entry<const W: usize>(&self, q: &mut [f64; W], e: usize, base: usize, lu: &[f64]) {
        debug_assert!(e < self.probs.len() && e < self.lanes.offsets.len());
        // SAFETY: every entry index comes from `starts`, built with `probs` and
        // `lanes.offsets` in `new` (so `e` < both lengths).
        let (p, off) = unsafe {
            (
                *self.probs.get_unchecked(e),
                *self.lanes.offsets.get_unchecked(e),
            )
        };
        let j = base.wrapping_add_signed(off);
        debug_assert!(j + W <= lu.len());
        // SAFETY: `base` is the padded cell of lane 0 of a run whose lanes `iy + l` (l < W) lie
        // below `ny_runs · LANE`; every entry moves at most `pad` cells in x and y to a heading
        // plane < nt, and a padded row is `ny_runs · LANE + 2 pad` long, so `j .. j + W` lies
        // inside one row of `lu`.
        let src = unsafe { &*(lu.as_ptr().add(j) as *const [f64; W]) };
        for l in 0..W {
            q[l] += p * src[l];
        }
    }

    /// Backs up the `W` states `(ix, iy + l, it)`, `l < W` (those with `iy + l < ny`), all
    /// actions, reading the heading-major `lu`.
    #[inline(always)]
    fn lane_run<const W: usize>(
        &self,
        ix: usize,
        iy: usize,
        it: usize,
        lu: &[f64],
        out: &mut LaneOut<'_>,
    ) {
        let [nx, ny, nt] = self.model.dims;
        let m = self.model.n_actions;
        let r0 = (it * nx + ix) * self.lanes.ny_runs + iy / LANE;
        let live = self.lanes.live[r0..r0 + W / LANE].contains(&true);
        let mut best = [f64::NEG_INFINITY; W];
        // The best action as a float lane (a select, like `best`), converted once at the end.
        let mut best_a = [0.0f64; W];
        if live {
            let base = (ix + self.pad) * self.lanes.pny + iy + self.pad;
            let k0 = it * m;
            // Two actions in lockstep over their common entries (twice the independent
            // dependency chains); each Q is still summed in its own entry order.
            let mut a = 0;
            while a + 2 <= m {
                let st = &self.starts[k0 + a..k0 + a + 3];
                let common = (st[1] - st[0]).min(st[2] - st[1]);
                let (mut q0, mut q1) = ([0.0f64; W], [0.0f64; W]);
                for e in 0..common {
                    self.add_entry(&mut q0, st[0] + e, base, lu);
                    self.add_entry(&mut q1, st[1] + e, base, lu);
                }
                for e in st[0] + common..st[1] {
                    self.add_entry(&mut q0, e, base, lu);
                }
                for e in st[1] + common..st[2] {
                    self.add_entry(&mut q1, e, base, lu);
                }
                keep_best(&mut best, &mut best_a, &q0, a);
                keep_best(&mut best, &mut best_a, &q1, a + 1);
                a += 2;
            }
            if a < m {
                let mut q = [0.0f64; W];
                for e in self.starts[k0 + a]..self.starts[k0 + a + 1] {
                    self.add_entry(&mut q, e, base, lu);
                }
                keep_best(&mut best, &mut best_a, &q, a);
            }
        }
        for l in 0..W.min(ny - iy) {
            let s = (ix * ny + iy + l) * nt + it;
            let i = s - out.first;
            match self.kinds[s] {
                0 => {
                    let val = best[l] as f32;
                    out.vn[i] = val;
                    out.pn[i] = best_a[l] as u8;
                    *out.max_change = out.max_change.max((val - out.v[s]).abs());
                }
                1 => {
                    out.vn[i] = self.fixed[s];
                    out.pn[i] = FINAL_CODE;
                }
                _ => {
                    out.vn[i] = self.fixed[s];
                    out.pn[i] = OUT_OF_DOMAIN_CODE;
                }
            }
        }
    }

    /// One Jacobi sweep with the vectorised kernel on `simd`.
    fn sweep_jacobi(&self, simd: Simd, v: &[f32], v_next: &mut [f32], policy: &mut [u8]) -> f32 {
        let [nx, ny, nt] = self.model.dims;
        let per_slice = ny * nt;
        let mut lu = self
            .lanes
            .u
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        self.fill_lanes(v, &mut lu);
        let lu: &[f64] = &lu;
        let slices = JACOBI_SLICES.min(nx.div_ceil(8)).max(1);
        v_next
            .par_chunks_mut(slices * per_slice)
            .zip(policy.par_chunks_mut(slices * per_slice))
            .enumerate()
            .map(|(c, (vn, pn))| self.jacobi_chunk(simd, c * slices, lu, v, vn, pn))
            .reduce(|| 0.0, f32::max)
    }

    /// [`jacobi_lanes`](Self::jacobi_lanes) with the instruction set `simd`.
    fn jacobi_chunk(
        &self,
        simd: Simd,
        ix0: usize,
        lu: &[f64],
        v: &[f32],
        vn: &mut [f32],
        pn: &mut [u8],
    ) -> f32 {
        match simd {
            Simd::Portable => self.jacobi_lanes::<LANE>(ix0, lu, v, vn, pn),
            // SAFETY: `Simd::detect` chose these only where the CPU has the feature.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { jacobi_avx2(self, ix0, lu, v, vn, pn) },
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { jacobi_avx512(self, ix0, lu, v, vn, pn) },
        }
    }

    /// Best (Q, action) of state `s` at padded base `base`, reading `u` through `read`.
    ///
    /// Four actions are accumulated in lockstep (four independent dependency chains, each
    /// still summed in its own entry order, so every Q is the same bit for bit as one action
    /// at a time); the longer stencils finish alone.
    #[inline(always)]
    fn best(&self, it: usize, base: usize, read: impl Fn(usize) -> f64) -> (f32, u8) {
        let m = self.model.n_actions;
        let mut best = f64::NEG_INFINITY;
        let mut best_a = 0u8;
        let k0 = it * m;
        let tail = |q: &mut f64, lo: usize, hi: usize| {
            for (&off, &p) in self.offsets[lo..hi].iter().zip(&self.probs[lo..hi]) {
                *q += p * read(base.wrapping_add_signed(off));
            }
        };
        let mut a = 0;
        while a + 4 <= m {
            let st = &self.starts[k0 + a..k0 + a + 5];
            let lo = [st[0], st[1], st[2], st[3]];
            let len = [st[1] - st[0], st[2] - st[1], st[3] - st[2], st[4] - st[3]];
            let common = len[0].min(len[1]).min(len[2]).min(len[3]);
            let mut q = [0.0f64; 4];
            let (probs, offsets) = (&self.probs[..], &self.offsets[..]);
            for e in 0..common {
                for c in 0..4 {
                    let i = lo[c] + e;
                    debug_assert!(i < probs.len() && i < offsets.len());
                    // SAFETY: lo[c] + e < starts[k0 + a + c + 1] <= offsets.len() == probs.len()
                    // (the CSR starts are built from these arrays in `new`).
                    let (p, off) = unsafe { (*probs.get_unchecked(i), *offsets.get_unchecked(i)) };
                    q[c] += p * read(base.wrapping_add_signed(off));
                }
            }
            for c in 0..4 {
                tail(&mut q[c], lo[c] + common, lo[c] + len[c]);
                if q[c] > best {
                    best = q[c];
                    best_a = (a + c) as u8;
                }
            }
            a += 4;
        }
        for a in a..m {
            let k = k0 + a;
            let mut q = 0.0f64;
            tail(&mut q, self.starts[k], self.starts[k + 1]);
            if q > best {
                best = q;
                best_a = a as u8;
            }
        }
        (best as f32, best_a)
    }

    /// Backs up the states of x-slices `ix0..` (as many as `vn` holds) in place in `copy`, the
    /// block's working copy of the padded `u` from padded index `lo` on (see [`GsBlocks`]),
    /// state by state in index order (Gauss–Seidel).
    fn run_block(
        &self,
        ix0: usize,
        v: &[f32],
        copy: &mut [f64],
        lo: usize,
        vn: &mut [f32],
        pn: &mut [u8],
    ) -> f32 {
        let [_, ny, nt] = self.model.dims;
        let first = ix0 * ny * nt;
        let mut max_change = 0.0f32;
        for (i, (vo, po)) in vn.iter_mut().zip(pn.iter_mut()).enumerate() {
            let s = first + i;
            if self.kinds[s] != 0 {
                *vo = self.fixed[s];
                *po = if self.kinds[s] == 1 {
                    FINAL_CODE
                } else {
                    OUT_OF_DOMAIN_CODE
                };
                continue;
            }
            let it = s % nt;
            let xy = s / nt;
            let base = self.base(xy / ny, xy % ny) - lo;
            let c: &[f64] = copy;
            let (val, a) = self.best(it, base, |j| {
                debug_assert!(j < c.len());
                // SAFETY: `base` is the state's x-y cell in the copy, which spans the block's
                // slices and `pad` slices either side; every stencil offset moves at most `pad`
                // cells in x and y (the padding) to a heading cell < nt, so `j` lies inside it.
                unsafe { *c.get_unchecked(j) }
            });
            copy[base + it] = self.u_of(s, xy, val);
            *vo = val;
            *po = a;
            max_change = max_change.max((val - v[s]).abs());
        }
        max_change
    }
}

impl Backup for StencilBackup {
    fn n_states(&self) -> usize {
        self.kinds.len()
    }
    fn n_actions(&self) -> usize {
        self.model.n_actions
    }
    fn cell_kind(&self, s: usize) -> CellKind {
        self.model.kinds[s]
    }
    fn out_of_domain_value(&self) -> f32 {
        self.model.out_value
    }
    fn supports(&self, _mode: SweepMode) -> bool {
        true
    }

    fn sweep(&self, mode: SweepMode, v: &[f32], v_next: &mut [f32], policy: &mut [u8]) -> f32 {
        let [nx, ny, nt] = self.model.dims;
        let per_slice = ny * nt;
        let sl = self.slice_len();
        match mode {
            SweepMode::Jacobi => self.sweep_jacobi(self.simd, v, v_next, policy),
            SweepMode::BlockGaussSeidel { block } => {
                let mut guard = self
                    .buffers
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
                let (prev, blocks) = &mut *guard;
                self.fill(v, prev);
                let prev: &[f64] = prev;
                let slices = (block / per_slice).max(1).min(nx);
                if blocks.slices != slices {
                    // Once per block size, not per sweep.
                    blocks.copies = (0..nx.div_ceil(slices))
                        .map(|c| vec![0.0; ((nx - c * slices).min(slices) + 2 * self.pad) * sl])
                        .collect();
                    blocks.slices = slices;
                }
                v_next
                    .par_chunks_mut(slices * per_slice)
                    .zip(policy.par_chunks_mut(slices * per_slice))
                    .zip(blocks.copies.par_iter_mut())
                    .enumerate()
                    .map(|(c, ((vn, pn), copy))| {
                        // Padded slice `c · slices` is grid slice `c · slices − pad`.
                        let lo = c * slices * sl;
                        let len = copy.len();
                        copy.copy_from_slice(&prev[lo..lo + len]);
                        self.run_block(c * slices, v, copy, lo, vn, pn)
                    })
                    .reduce(|| 0.0, f32::max)
            }
        }
    }

    fn q_values(&self, s: usize, v: &[f32], out: &mut [f32]) {
        let [_, ny, nt] = self.model.dims;
        for (a, o) in out.iter_mut().enumerate() {
            let mut q = 0.0f64;
            for e in self.model.stencil(s % nt, a) {
                let u = match self.model.target(s, e) {
                    Some(j) => self.u_of(j, j / (ny * nt) * ny + (j / nt) % ny, v[j]),
                    None => self.u_out,
                };
                q += e.p as f64 * u;
            }
            *o = q as f32;
        }
    }
}

/// Any [`Model`] compiled once into CSR successor lists (target, probability, reward per
/// entry), swept by the same chunked loop as [`ExplicitBackup`](crate::ExplicitBackup)
/// without the model's per-successor callbacks. Bit-identical to it on the same model and mode.
pub struct CsrBackup {
    n_actions: usize,
    /// `starts[s * m + a]..starts[s * m + a + 1]`; empty for terminal states.
    starts: Vec<u64>,
    /// Successor state, or `u32::MAX` for out of the domain.
    targets: Vec<u32>,
    probs: Vec<f32>,
    rewards: Vec<f32>,
    kinds: Vec<CellKind>,
    fixed: Vec<f32>,
    discount: f64,
    out_value: f32,
}

/// The target code of an out-of-domain successor in [`CsrBackup`].
const CSR_OUT: u32 = u32::MAX;

impl CsrBackup {
    /// Compiles `model` (checked as [`ExplicitBackup::new`](crate::ExplicitBackup::new) does).
    pub fn new<M: Model + ?Sized>(model: &M) -> Result<Self, MdpError> {
        // The same checks of actions, discount and terminal values.
        let explicit = crate::ExplicitBackup::new(model)?;
        let n = model.space().len();
        let m = model.n_actions();
        let mut starts = Vec::with_capacity(n * m + 1);
        let (mut targets, mut probs, mut rewards) = (Vec::new(), Vec::new(), Vec::new());
        starts.push(0u64);
        let mut kinds = Vec::with_capacity(n);
        let mut fixed = Vec::with_capacity(n);
        for s in 0..n {
            let kind = explicit.cell_kind(s);
            kinds.push(kind);
            fixed.push(explicit.initial_value(s));
            for a in 0..m {
                if kind == CellKind::Regular {
                    model.successors(s, a, &mut |succ, p, r| {
                        targets.push(match succ {
                            Successor::State(j) => j as u32,
                            Successor::OutOfDomain => CSR_OUT,
                        });
                        probs.push(p);
                        rewards.push(r);
                    });
                }
                starts.push(targets.len() as u64);
            }
        }
        Ok(Self {
            n_actions: m,
            starts,
            targets,
            probs,
            rewards,
            kinds,
            fixed,
            discount: model.discount(),
            out_value: model.out_of_domain_value(),
        })
    }

    /// Number of stored successor entries.
    pub fn entries(&self) -> usize {
        self.targets.len()
    }

    #[inline(always)]
    fn best(&self, s: usize, read: &dyn Fn(usize) -> f32) -> (f32, u8) {
        let (g, out) = (self.discount, self.out_value as f64);
        let mut best = f64::NEG_INFINITY;
        let mut best_a = 0u8;
        for a in 0..self.n_actions {
            let k = s * self.n_actions + a;
            let (lo, hi) = (self.starts[k] as usize, self.starts[k + 1] as usize);
            let mut q = 0.0f64;
            for e in lo..hi {
                let t = self.targets[e];
                let v = if t == CSR_OUT {
                    out
                } else {
                    read(t as usize) as f64
                };
                q += self.probs[e] as f64 * (self.rewards[e] as f64 + g * v);
            }
            if q > best {
                best = q;
                best_a = a as u8;
            }
        }
        (best as f32, best_a)
    }
}

impl StateBackup for CsrBackup {
    #[inline]
    fn terminal(&self, s: usize) -> Option<(f32, u8)> {
        terminal_code(self.kinds[s]).map(|code| (self.fixed[s], code))
    }
    #[inline]
    fn best_of(&self, s: usize, read: &dyn Fn(usize) -> f32) -> (f32, u8) {
        self.best(s, read)
    }
}

impl Backup for CsrBackup {
    fn n_states(&self) -> usize {
        self.kinds.len()
    }
    fn n_actions(&self) -> usize {
        self.n_actions
    }
    fn cell_kind(&self, s: usize) -> CellKind {
        self.kinds[s]
    }
    fn out_of_domain_value(&self) -> f32 {
        self.out_value
    }
    fn supports(&self, _mode: SweepMode) -> bool {
        true
    }
    fn sweep(&self, mode: SweepMode, v: &[f32], v_next: &mut [f32], policy: &mut [u8]) -> f32 {
        chunked_sweep(self, mode, v, v_next, policy)
    }
    fn q_values(&self, s: usize, v: &[f32], out: &mut [f32]) {
        let (g, outv) = (self.discount, self.out_value as f64);
        for (a, o) in out.iter_mut().enumerate() {
            let k = s * self.n_actions + a;
            let mut q = 0.0f64;
            for e in self.starts[k] as usize..self.starts[k + 1] as usize {
                let t = self.targets[e];
                let val = if t == CSR_OUT {
                    outv
                } else {
                    v[t as usize] as f64
                };
                q += self.probs[e] as f64 * (self.rewards[e] as f64 + g * val);
            }
            *o = q as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ExplicitBackup, ValueIteration};
    use rtqmdp_grid::Axis;

    /// A small noisy stencil model with walls, a goal column and border exits.
    fn model(nx: usize, ny: usize, nt: usize) -> StencilModel {
        let grid = GridSpace::new(
            "pose",
            vec![
                Axis::with_count("x", 0.0, 1.0, nx, false).unwrap(),
                Axis::with_count("y", 0.0, 1.0, ny, false).unwrap(),
                Axis::with_count("theta", 0.0, 1.0, nt, true).unwrap(),
            ],
        )
        .unwrap();
        let m = 5;
        let dirs = [
            (1, 0),
            (1, 1),
            (0, 1),
            (-1, 1),
            (-1, 0),
            (-1, -1),
            (0, -1),
            (1, -1),
        ];
        let mut stencils = Vec::new();
        for it in 0..nt {
            for a in 0..m {
                let d = dirs[(it * 8 / nt + a) % 8];
                let k = if a == 4 { 2 } else { 1 };
                stencils.push(vec![
                    StencilStep {
                        dix: d.0 * k,
                        diy: d.1 * k,
                        itheta: it as u32,
                        p: 0.7,
                    },
                    StencilStep {
                        dix: d.0,
                        diy: 0,
                        itheta: ((it + 1) % nt) as u32,
                        p: 0.1,
                    },
                    StencilStep {
                        dix: 0,
                        diy: d.1,
                        itheta: ((it + nt - 1) % nt) as u32,
                        p: 0.1,
                    },
                    StencilStep {
                        dix: 0,
                        diy: 0,
                        itheta: it as u32,
                        p: 0.1,
                    },
                ]);
            }
        }
        let kinds = (0..nx * ny * nt)
            .map(|s| {
                let (ix, iy) = (s / (ny * nt), (s / nt) % ny);
                // A wall across x, and blocks of whole vector runs out of the domain in the
                // middle of some rows (runs the Jacobi kernel skips).
                if (ix == nx / 2 && iy > 1) || (ix % 3 == 1 && (8..24).contains(&iy)) {
                    CellKind::OutOfDomain
                } else if ix == nx - 1 {
                    CellKind::Final(2.0)
                } else {
                    CellKind::Regular
                }
            })
            .collect();
        let landing = (0..nx * ny).map(|c| -1.0 - (c % 3) as f32 * 0.25).collect();
        StencilModel::new(grid, m, stencils, kinds, landing, -30.0, 0.97, -5.0).unwrap()
    }

    #[test]
    fn stencil_and_csr_equal_the_explicit_model_bit_for_bit() {
        let m = model(13, 9, 6);
        let explicit = ExplicitBackup::new(&m).unwrap();
        let csr = CsrBackup::new(&m).unwrap();
        let stencil = StencilBackup::new(m.clone()).unwrap();
        for mode in [
            SweepMode::Jacobi,
            SweepMode::BlockGaussSeidel { block: 9 * 6 * 3 },
            SweepMode::BlockGaussSeidel { block: 1 << 20 },
        ] {
            for threads in [1, 2] {
                let vi = ValueIteration::default()
                    .tolerance(1e-6)
                    .mode(mode)
                    .threads(threads);
                let a = vi.solve(&explicit).unwrap();
                let b = vi.solve(&stencil).unwrap();
                let c = vi.solve(&csr).unwrap();
                assert_eq!(a.sweeps, b.sweeps, "{mode:?}");
                assert_eq!(a.values, b.values, "{mode:?}");
                assert_eq!(a.policy, b.policy, "{mode:?}");
                assert_eq!(a.values, c.values, "{mode:?}");
                assert_eq!(a.policy, c.policy, "{mode:?}");
                let (mut qa, mut qb) = (vec![0.0; 5], vec![0.0; 5]);
                for s in (0..m.space().len()).filter(|&s| m.cell_kind(s) == CellKind::Regular) {
                    explicit.q_values(s, &a.values, &mut qa);
                    stencil.q_values(s, &a.values, &mut qb);
                    assert_eq!(qa, qb, "state {s}");
                }
            }
        }
    }

    #[test]
    fn every_jacobi_kernel_equals_the_explicit_model_on_awkward_sizes() {
        // ny not a multiple of the lane width (and below it, and spanning wide runs plus a
        // tail), a single heading, a grid narrower than the stencil's reach.
        for (nx, ny, nt) in [(13, 9, 6), (7, 37, 1), (5, 3, 4), (4, 70, 2), (9, 8, 3)] {
            let m = model(nx, ny, nt);
            let explicit = ExplicitBackup::new(&m).unwrap();
            let mut stencil = StencilBackup::new(m.clone()).unwrap();
            for threads in [1, 2] {
                let vi = ValueIteration::default()
                    .tolerance(1e-6)
                    .mode(SweepMode::Jacobi)
                    .threads(threads);
                let a = vi.solve(&explicit).unwrap();
                for simd in Simd::supported() {
                    stencil.simd = simd;
                    let b = vi.solve(&stencil).unwrap();
                    let what = format!("{nx}x{ny}x{nt}, {simd:?}, {threads} threads");
                    assert_eq!(a.sweeps, b.sweeps, "{what}");
                    assert!(
                        a.values
                            .iter()
                            .zip(&b.values)
                            .all(|(x, y)| x.to_bits() == y.to_bits()),
                        "{what}: values differ"
                    );
                    assert_eq!(a.policy, b.policy, "{what}");
                }
            }
        }
    }

    #[test]
    fn bad_stencils_are_refused() {
        let m = model(4, 4, 2);
        let mut st = m.stencils.clone();
        st[0][0].p = 0.2;
        let e = StencilModel::new(
            m.space.subspace(0).clone(),
            5,
            st,
            m.kinds.clone(),
            m.landing_reward.clone(),
            -1.0,
            0.9,
            0.0,
        )
        .unwrap_err();
        assert!(e.to_string().contains("sum to"), "{e}");
    }
}
