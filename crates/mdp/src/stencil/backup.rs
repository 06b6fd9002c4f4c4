//! [`StencilBackup`]: the compiled Bellman operator of a [`StencilModel`] (see the
//! [`stencil`](super) module docs): the padded value array, the scalar Gauss–Seidel kernel and
//! the [`Backup`] impl. The vectorised Jacobi kernel is in [`simd`](super::simd).

use super::model::{Collision, StencilModel};
use super::simd::{Lanes, Simd};
use crate::model::{CellKind, FINAL_CODE, OUT_OF_DOMAIN_CODE};
use crate::{Backup, MdpError, SweepMode};
use rayon::prelude::*;
use std::sync::Mutex;

/// The compiled Bellman operator of a [`StencilModel`] (see the [module docs](super)).
pub struct StencilBackup {
    pub(super) model: StencilModel,
    /// Padding in x-y cells on every border.
    pub(super) pad: usize,
    /// Padded y count `ny + 2 pad`.
    pny: usize,
    /// `starts[k]..starts[k + 1]`: the entries of stencil `k = it * m + a`.
    pub(super) starts: Vec<usize>,
    offsets: Vec<isize>,
    pub(super) probs: Vec<f64>,
    /// 0 regular, 1 final, 2 out of the domain.
    pub(super) kinds: Vec<u8>,
    pub(super) fixed: Vec<f32>,
    /// `r + γ V` of any out-of-domain landing with [`Collision::Terminal`]; with
    /// [`Collision::Stay`] the sentinel NaN, which the kernels replace by the source state's
    /// own [`u_stay`](Self::u_stay) (no `u` of a state is NaN: rewards and values are finite).
    pub(super) u_out: f64,
    /// Whether a landing out of the domain stays in the source state ([`Collision::Stay`]).
    pub(super) stay: bool,
    /// The previous sweep's padded `u`, and the Gauss–Seidel blocks' working copies.
    buffers: Mutex<(Vec<f64>, GsBlocks)>,
    /// The heading-major layout of the Jacobi kernel (see [`Lanes`]).
    pub(super) lanes: Lanes,
    /// Which instruction set the Jacobi kernel runs with.
    pub(super) simd: Simd,
}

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
        let stay = model.collision == Collision::Stay;
        let u_out = if stay {
            f64::NAN
        } else {
            model.out_reward as f64 + model.discount * model.out_value as f64
        };
        let lanes = Lanes::new(&model, &kinds, pad, u_out)?;
        Ok(Self {
            pad,
            pny,
            starts,
            offsets,
            probs,
            kinds,
            fixed,
            u_out,
            stay,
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
    pub(super) fn u_of(&self, s: usize, xy: usize, v: f32) -> f64 {
        if self.kinds[s] == 2 {
            self.u_out
        } else {
            self.model.landing_reward[xy] as f64 + self.model.discount * v as f64
        }
    }

    /// `u` of a landing out of the domain from state `s` whose value is `v` with
    /// [`Collision::Stay`]: the collision's reward, then the state's own value (the term
    /// [`ExplicitBackup`](crate::ExplicitBackup) computes for the self-transition).
    #[inline(always)]
    pub(super) fn u_stay(&self, v: f32) -> f64 {
        self.model.out_reward as f64 + self.model.discount * v as f64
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
    fn run_block<const STAY: bool>(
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
            let stay = self.u_stay(v[s]);
            let (val, a) = self.best(it, base, |j| {
                debug_assert!(j < c.len());
                // SAFETY: `base` is the state's x-y cell in the copy, which spans the block's
                // slices and `pad` slices either side; every stencil offset moves at most `pad`
                // cells in x and y (the padding) to a heading cell < nt, so `j` lies inside it.
                let u = unsafe { *c.get_unchecked(j) };
                if STAY && u.is_nan() { stay } else { u }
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
                        if self.stay {
                            self.run_block::<true>(c * slices, v, copy, lo, vn, pn)
                        } else {
                            self.run_block::<false>(c * slices, v, copy, lo, vn, pn)
                        }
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
                    None if self.stay => self.u_stay(v[s]),
                    None => self.u_out,
                };
                q += e.p as f64 * u;
            }
            *o = q as f32;
        }
    }
}
