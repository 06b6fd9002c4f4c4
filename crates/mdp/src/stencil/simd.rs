//! The vectorised Jacobi kernel of [`StencilBackup`]: the heading-major padded layout
//! ([`Lanes`]), the instruction set detected at run time ([`Simd`]) and the kernel that backs
//! up runs of consecutive y cells of one heading at a time (see the [`stencil`](super) module
//! docs; every instruction set gives the scalar kernel's values bit for bit).

use super::backup::StencilBackup;
use super::model::StencilModel;
use crate::MdpError;
use crate::model::FINAL_CODE;
use rayon::prelude::*;
use std::sync::Mutex;

/// y cells per vector run of the Jacobi kernel (one AVX-512 register of `f64`).
const LANE: usize = 8;

/// y cells backed up together by the Jacobi kernel: four runs of [`LANE`] (four independent
/// dependency chains per action and entry), and the length of a segment of the sparse layout.
const WIDE: usize = 4 * LANE;

/// y cells per segment of [`Lanes`].
pub(super) const SEG: usize = WIDE;

/// The sparse heading-major layout of the vectorised Jacobi kernel: the padded x-y plane of
/// each heading cell cut into **segments** of [`SEG`] consecutive y cells of one (heading, x)
/// row, each stored with a halo of `pad` cells on both sides in y (`SEG + 2 pad` cells of `u`),
/// and only the segments whose cells and halo hold a state in the domain. A dense table gives
/// the stored segment of every (heading, padded x, segment index); the others share segment 0,
/// which holds the read of a cell out of the domain everywhere (see
/// [`StencilBackup::u_at`]). A stencil entry `(dix, diy, itheta)` read for a run of y cells
/// of segment `c` of row `(it, ix)` is then one contiguous load from segment `(itheta, ix +
/// dix, c)` at offset `pad + diy` from the run's own place in it.
///
/// Memory is proportional to the stored segments (about the states in the domain and their
/// neighbours in y), not to the bounding box: 4 bytes per (heading, x, segment) for the table
/// and `8 (SEG + 2 pad)` bytes per stored segment.
pub(super) struct Lanes {
    /// Cells of a stored segment, `SEG + 2 pad`.
    seg_len: usize,
    /// Segments per row, `ceil(ny / SEG)`.
    nseg: usize,
    /// Padded x count `nx + 2 pad`.
    pnx: usize,
    /// `table[(it · pnx + ix + pad) · nseg + c]`: the stored segment of y cells `c · SEG ..` of
    /// x-row `ix` (padded: `-pad ..= nx + pad - 1`) of heading `it`, 0 when none is stored.
    table: Vec<u32>,
    /// The stored segments (index 0: the shared constant segment).
    segs: Vec<Segment>,
    /// Per entry (the order of `StencilBackup::probs`): its table offset `(itheta · pnx + dix)
    /// · nseg`.
    entry_row: Vec<isize>,
    /// Per entry: its y offset `diy`.
    entry_dy: Vec<isize>,
    /// The `u` of the previous sweep, `seg_len` cells per stored segment (allocated by the
    /// first Jacobi sweep).
    u: Mutex<Vec<f64>>,
}

/// One stored segment of [`Lanes`]: where it lies and which of its own [`SEG`] cells hold
/// states in the domain and regular states (bit `l`: y cell `c · SEG + l`).
#[derive(Debug, Clone, Copy, Default)]
struct Segment {
    it: u32,
    ix: u32,
    c: u32,
    domain: u32,
    regular: u32,
}

impl Lanes {
    /// The layout of `model` padded by `pad` cells.
    pub(super) fn new(model: &StencilModel, pad: usize) -> Result<Self, MdpError> {
        let [nx, ny, nt] = model.dims;
        let kinds = &model.kinds;
        let nseg = ny.div_ceil(SEG);
        let pnx = nx + 2 * pad;
        let too_big = || MdpError::BadParameter {
            field: "grid",
            expected: "a padded grid that fits in memory",
            got: format!("{nx} x {ny} x {nt} with padding {pad}"),
        };
        let table_len = nt
            .checked_mul(pnx)
            .and_then(|c| c.checked_mul(nseg))
            .ok_or_else(too_big)?;
        let mut table = vec![0u32; table_len];
        let mut segs = vec![Segment::default()];
        // Per row: the states in the domain below each y cell (for the window test).
        let mut below = vec![0u32; ny + 1];
        for it in 0..nt {
            for ix in 0..nx {
                for iy in 0..ny {
                    let inside = kinds.is_in_domain((ix * ny + iy) * nt + it);
                    below[iy + 1] = below[iy] + inside as u32;
                }
                for c in 0..nseg {
                    let lo = (c * SEG).saturating_sub(pad);
                    let hi = (c * SEG + SEG + pad).min(ny);
                    if below[hi] == below[lo] {
                        continue;
                    }
                    let mut domain = 0u32;
                    for l in 0..SEG.min(ny - c * SEG) {
                        let iy = c * SEG + l;
                        if below[iy + 1] > below[iy] {
                            domain |= 1 << l;
                        }
                    }
                    let id = u32::try_from(segs.len()).map_err(|_| too_big())?;
                    table[(it * pnx + ix + pad) * nseg + c] = id;
                    segs.push(Segment {
                        it: it as u32,
                        ix: ix as u32,
                        c: c as u32,
                        domain,
                        regular: domain,
                    });
                }
            }
        }
        for &(i, _) in kinds.finals() {
            let s = kinds.dense(i);
            let (ix, iy, it) = (s / (ny * nt), (s / nt) % ny, s % nt);
            let id = table[(it * pnx + ix + pad) * nseg + iy / SEG] as usize;
            segs[id].regular &= !(1 << (iy % SEG));
        }
        let (entry_row, entry_dy) = model
            .stencils
            .iter()
            .flatten()
            .map(|e| {
                (
                    (e.itheta as isize * pnx as isize + e.dix as isize) * nseg as isize,
                    e.diy as isize,
                )
            })
            .unzip();
        Ok(Lanes {
            seg_len: SEG + 2 * pad,
            nseg,
            pnx,
            table,
            segs,
            entry_row,
            entry_dy,
            u: Mutex::new(Vec::new()),
        })
    }

    /// Stored segments (the constant one included) and heap bytes of the layout with its `u`.
    pub(super) fn size(&self) -> (usize, usize) {
        let u = self.segs.len() * self.seg_len * 8;
        (
            self.segs.len(),
            self.table.len() * 4 + self.segs.len() * 20 + self.entry_row.len() * 16 + u,
        )
    }
}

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

/// Where a run of the Jacobi kernel writes: the chunk's values and codes (compact index
/// `first` at index 0), the previous values (compact) and the running max change.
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

/// The Jacobi kernel compiled for AVX2 (runs of [`LANE`] y cells: two registers).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn jacobi_avx2(
    b: &StencilBackup,
    ix0: usize,
    ix1: usize,
    lu: &[f64],
    out: &mut LaneOut<'_>,
) {
    b.jacobi_lanes::<LANE>(ix0, ix1, lu, out)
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
    ix1: usize,
    lu: &[f64],
    out: &mut LaneOut<'_>,
) {
    b.jacobi_lanes::<WIDE>(ix0, ix1, lu, out)
}

impl StencilBackup {
    /// Writes `u` of every cell of every stored segment (its own cells and its halo) into
    /// `lu` from the compact `v` (segment 0, the constant one, is left as it is).
    fn fill_lanes(&self, v: &[f32], lu: &mut [f64]) {
        let [_, ny, nt] = self.model.dims;
        let kinds = &self.model.kinds;
        let (pad, lanes) = (self.pad as isize, &self.lanes);
        lu.par_chunks_mut(lanes.seg_len)
            .zip(lanes.segs.par_iter())
            .skip(1)
            .for_each(|(cells, seg)| {
                let (it, ix) = (seg.it as usize, seg.ix as usize);
                let y0 = (seg.c as usize * SEG) as isize - pad;
                for (k, cell) in cells.iter_mut().enumerate() {
                    let iy = y0 + k as isize;
                    *cell = if iy < 0 || iy >= ny as isize {
                        self.u_at(0, None)
                    } else {
                        let xy = ix * ny + iy as usize;
                        self.u_at(xy, kinds.compact(xy * nt + it).map(|i| v[i]))
                    };
                }
            });
    }

    /// Backs up the states of x-slices `ix0..ix1` in Jacobi mode with the vectorised kernel,
    /// reading the sparse layout's `lu`: for each x-slice, heading and stored segment with a
    /// state in the domain, runs of `W` consecutive y cells (the whole segment, or its runs
    /// of [`LANE`] with a state in the domain), each lane summing its own Q in the entry order
    /// of the scalar kernel (so bit for bit the same values).
    #[inline(always)]
    fn jacobi_lanes<const W: usize>(
        &self,
        ix0: usize,
        ix1: usize,
        lu: &[f64],
        out: &mut LaneOut<'_>,
    ) {
        let nt = self.model.dims[2];
        let lanes = &self.lanes;
        let low = if W >= 32 { u32::MAX } else { (1u32 << W) - 1 };
        for ix in ix0..ix1 {
            for it in 0..nt {
                let row = (it * lanes.pnx + ix + self.pad) * lanes.nseg;
                for c in 0..lanes.nseg {
                    let seg = lanes.segs[lanes.table[row + c] as usize];
                    if seg.domain == 0 {
                        continue;
                    }
                    for r in (0..SEG).step_by(W) {
                        if (seg.domain >> r) & low != 0 {
                            self.lane_run::<W>(ix, c, r, &seg, lu, out);
                        }
                    }
                }
            }
        }
    }

    /// `q[l] += p_e · u[j_e + l]` for every lane `l` of entry `e`, `j_e` the place of the
    /// run's lane 0 moved by the entry: in the stored segment the table gives for `row + the
    /// entry's row offset`, at `yoff + diy`.
    #[inline(always)]
    fn add_entry<const W: usize>(
        &self,
        q: &mut [f64; W],
        e: usize,
        row: usize,
        yoff: usize,
        lu: &[f64],
    ) {
        let lanes = &self.lanes;
        debug_assert!(e < self.probs.len() && e < lanes.entry_row.len());
        // SAFETY: every entry index comes from `starts`, built with `probs`, `entry_row` and
        // `entry_dy` from the same stencils (so `e` < every length); `row` is the table index
        // of the run's (heading 0, padded x, segment), and an entry moves at most `pad` cells
        // in x to a heading plane < nt, so `row + entry_row[e]` lies inside the table.
        let (p, seg, dy) = unsafe {
            let t = row.wrapping_add_signed(*lanes.entry_row.get_unchecked(e));
            debug_assert!(t < lanes.table.len());
            (
                *self.probs.get_unchecked(e),
                *lanes.table.get_unchecked(t) as usize,
                *lanes.entry_dy.get_unchecked(e),
            )
        };
        let j = (seg * lanes.seg_len + yoff).wrapping_add_signed(dy);
        debug_assert!(j + W <= lu.len());
        // SAFETY: `yoff = pad + r` with `r + W <= SEG`, `|diy| <= pad`, so `j .. j + W` lies in
        // the `SEG + 2 pad` cells of stored segment `seg < segs.len()`, inside `lu`.
        let src = unsafe { &*(lu.as_ptr().add(j) as *const [f64; W]) };
        for l in 0..W {
            q[l] += p * src[l];
        }
    }

    /// Backs up the `W` states `(ix, c · SEG + r + l, seg.it)`, `l < W`, of stored segment
    /// `seg` (those in the domain: regular ones by all actions, final ones keep their values),
    /// reading the sparse layout's `lu`.
    #[inline(always)]
    fn lane_run<const W: usize>(
        &self,
        ix: usize,
        c: usize,
        r: usize,
        seg: &Segment,
        lu: &[f64],
        out: &mut LaneOut<'_>,
    ) {
        let [_, ny, nt] = self.model.dims;
        let m = self.model.n_actions;
        let it = seg.it as usize;
        let low = if W >= 32 { u32::MAX } else { (1u32 << W) - 1 };
        let regular = (seg.regular >> r) & low;
        let mut best = [f64::NEG_INFINITY; W];
        // The best action as a float lane (a select, like `best`), converted once at the end.
        let mut best_a = [0.0f64; W];
        if regular != 0 {
            let row = (ix + self.pad) * self.lanes.nseg + c;
            let yoff = self.pad + r;
            let k0 = it * m;
            // Two actions in lockstep over their common entries (twice the independent
            // dependency chains); each Q is still summed in its own entry order.
            let mut a = 0;
            while a + 2 <= m {
                let st = &self.starts[k0 + a..k0 + a + 3];
                let common = (st[1] - st[0]).min(st[2] - st[1]);
                let (mut q0, mut q1) = ([0.0f64; W], [0.0f64; W]);
                for e in 0..common {
                    self.add_entry(&mut q0, st[0] + e, row, yoff, lu);
                    self.add_entry(&mut q1, st[1] + e, row, yoff, lu);
                }
                for e in st[0] + common..st[1] {
                    self.add_entry(&mut q0, e, row, yoff, lu);
                }
                for e in st[1] + common..st[2] {
                    self.add_entry(&mut q1, e, row, yoff, lu);
                }
                keep_best(&mut best, &mut best_a, &q0, a);
                keep_best(&mut best, &mut best_a, &q1, a + 1);
                a += 2;
            }
            if a < m {
                let mut q = [0.0f64; W];
                for e in self.starts[k0 + a]..self.starts[k0 + a + 1] {
                    self.add_entry(&mut q, e, row, yoff, lu);
                }
                keep_best(&mut best, &mut best_a, &q, a);
            }
        }
        let kinds = &self.model.kinds;
        let domain = (seg.domain >> r) & low;
        let iy0 = c * SEG + r;
        for l in 0..W.min(ny - iy0) {
            if domain >> l & 1 == 0 {
                continue;
            }
            let ci = kinds.compact_from((ix * ny + iy0 + l) * nt + it);
            let i = ci - out.first;
            if regular >> l & 1 == 1 {
                let val = best[l] as f32;
                out.vn[i] = val;
                out.pn[i] = best_a[l] as u8;
                *out.max_change = out.max_change.max((val - out.v[ci]).abs());
            } else {
                out.vn[i] = kinds.final_value(ci).unwrap_or(self.model.out_value);
                out.pn[i] = FINAL_CODE;
            }
        }
    }

    /// One Jacobi sweep with the vectorised kernel on `simd` (compact vectors).
    pub(super) fn sweep_jacobi(
        &self,
        simd: Simd,
        v: &[f32],
        v_next: &mut [f32],
        policy: &mut [u8],
    ) -> f32 {
        let nx = self.model.dims[0];
        let mut lu = self
            .lanes
            .u
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if lu.is_empty() {
            // Once, on the first Jacobi sweep.
            *lu = vec![self.out_read(); self.lanes.segs.len() * self.lanes.seg_len];
        }
        self.fill_lanes(v, &mut lu);
        let lu: &[f64] = &lu;
        let slices = JACOBI_SLICES.min(nx.div_ceil(8)).max(1);
        // one unit per chunk (a zero-sized vector does not allocate)
        let mut units = vec![(); nx.div_ceil(slices)];
        self.par_blocks(0, slices, v_next, policy, &mut units, &|c, vn, pn, _| {
            let ix0 = c * slices;
            let mut max_change = 0.0f32;
            let mut out = LaneOut {
                first: self.slice_start[ix0],
                v,
                vn,
                pn,
                max_change: &mut max_change,
            };
            self.jacobi_chunk(simd, ix0, (ix0 + slices).min(nx), lu, &mut out);
            max_change
        })
    }

    /// [`jacobi_lanes`](Self::jacobi_lanes) with the instruction set `simd`.
    fn jacobi_chunk(&self, simd: Simd, ix0: usize, ix1: usize, lu: &[f64], out: &mut LaneOut<'_>) {
        match simd {
            Simd::Portable => self.jacobi_lanes::<LANE>(ix0, ix1, lu, out),
            // SAFETY: `Simd::detect` chose these only where the CPU has the feature.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { jacobi_avx2(self, ix0, ix1, lu, out) },
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { jacobi_avx512(self, ix0, ix1, lu, out) },
        }
    }
}
