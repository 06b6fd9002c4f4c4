//! The vectorised Jacobi kernel of [`StencilBackup`]: the heading-major padded layout
//! ([`Lanes`]), the instruction set detected at run time ([`Simd`]) and the kernel that backs
//! up runs of consecutive y cells of one heading at a time (see the [`stencil`](super) module
//! docs; every instruction set gives the scalar kernel's values bit for bit).

use super::backup::StencilBackup;
use super::model::StencilModel;
use crate::MdpError;
use crate::model::{FINAL_CODE, OUT_OF_DOMAIN_CODE};
use rayon::prelude::*;
use std::sync::Mutex;

/// The heading-major padded layout of the vectorised Jacobi kernel: one padded x-y plane per
/// heading cell, y fastest, each padded row `ny` rounded up to [`LANE`] plus `2 pad` long, so
/// that a stencil entry read for a run of consecutive y cells of one heading is one contiguous
/// load, and every lane of a run ending past `ny` still reads inside its row.
pub(super) struct Lanes {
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

impl Lanes {
    /// The layout of `model` padded by `pad` cells, `kinds` its states' codes (0 regular), every
    /// cell holding `u_out` until the first fill.
    pub(super) fn new(
        model: &StencilModel,
        kinds: &[u8],
        pad: usize,
        u_out: f64,
    ) -> Result<Self, MdpError> {
        let [nx, ny, nt] = model.dims;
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
        Ok(Lanes {
            pny: lpny,
            plane,
            offsets: lane_offsets,
            live,
            ny_runs,
            u: Mutex::new(vec![u_out; lanes_len]),
        })
    }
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
pub(super) enum Simd {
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
    pub(super) fn detect() -> Self {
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
    pub(super) fn supported() -> Vec<Self> {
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
    if b.stay {
        b.jacobi_lanes::<LANE, true>(ix0, lu, v, vn, pn)
    } else {
        b.jacobi_lanes::<LANE, false>(ix0, lu, v, vn, pn)
    }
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
    if b.stay {
        b.jacobi_lanes::<WIDE, true>(ix0, lu, v, vn, pn)
    } else {
        b.jacobi_lanes::<WIDE, false>(ix0, lu, v, vn, pn)
    }
}

impl StencilBackup {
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
    fn jacobi_lanes<const WIDE: usize, const STAY: bool>(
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
                        self.lane_run::<LANE, STAY>(ix, iy, it, lu, &mut out);
                        run += 1;
                    } else if run + wide <= runs {
                        self.lane_run::<WIDE, STAY>(ix, iy, it, lu, &mut out);
                        run += wide;
                    } else if runs >= wide {
                        // The row's last wide run, moved back to end at the row's end: it
                        // backs up some states a second time, to the same values.
                        self.lane_run::<WIDE, STAY>(ix, (runs - wide) * LANE, it, lu, &mut out);
                        run = runs;
                    } else {
                        self.lane_run::<LANE, STAY>(ix, iy, it, lu, &mut out);
                        run += 1;
                    }
                }
            }
        }
        max_change
    }

    /// `q[l] += p_e · u[base + offset_e + l]` for every lane `l` of entry `e`; with `STAY`, a
    /// lane reading the out-of-domain sentinel (NaN) adds `p_e · stay[l]` instead (the
    /// collision keeps the robot in its own state; one compare and select per lane).
    #[inline(always)]
    fn add_entry<const W: usize, const STAY: bool>(
        &self,
        q: &mut [f64; W],
        e: usize,
        base: usize,
        lu: &[f64],
        stay: &[f64; W],
    ) {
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
            let u = src[l];
            q[l] += p * if STAY && u.is_nan() { stay[l] } else { u };
        }
    }

    /// Backs up the `W` states `(ix, iy + l, it)`, `l < W` (those with `iy + l < ny`), all
    /// actions, reading the heading-major `lu`.
    #[inline(always)]
    fn lane_run<const W: usize, const STAY: bool>(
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
            // The collision's `u` of each lane's own state (lanes past `ny` are never written).
            let mut stay = [0.0f64; W];
            if STAY {
                for (l, u) in stay.iter_mut().enumerate().take(ny - iy) {
                    *u = self.u_stay(out.v[(ix * ny + iy + l) * nt + it]);
                }
            }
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
                    self.add_entry::<W, STAY>(&mut q0, st[0] + e, base, lu, &stay);
                    self.add_entry::<W, STAY>(&mut q1, st[1] + e, base, lu, &stay);
                }
                for e in st[0] + common..st[1] {
                    self.add_entry::<W, STAY>(&mut q0, e, base, lu, &stay);
                }
                for e in st[1] + common..st[2] {
                    self.add_entry::<W, STAY>(&mut q1, e, base, lu, &stay);
                }
                keep_best(&mut best, &mut best_a, &q0, a);
                keep_best(&mut best, &mut best_a, &q1, a + 1);
                a += 2;
            }
            if a < m {
                let mut q = [0.0f64; W];
                for e in self.starts[k0 + a]..self.starts[k0 + a + 1] {
                    self.add_entry::<W, STAY>(&mut q, e, base, lu, &stay);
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
    pub(super) fn sweep_jacobi(
        &self,
        simd: Simd,
        v: &[f32],
        v_next: &mut [f32],
        policy: &mut [u8],
    ) -> f32 {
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
            Simd::Portable if self.stay => self.jacobi_lanes::<LANE, true>(ix0, lu, v, vn, pn),
            Simd::Portable => self.jacobi_lanes::<LANE, false>(ix0, lu, v, vn, pn),
            // SAFETY: `Simd::detect` chose these only where the CPU has the feature.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { jacobi_avx2(self, ix0, lu, v, vn, pn) },
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { jacobi_avx512(self, ix0, lu, v, vn, pn) },
        }
    }
}
