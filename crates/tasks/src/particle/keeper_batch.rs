//! The keeper's batched successor loop: particles in blocks of eight (structure of arrays
//! within a block), one pass per candidate action, eight particles at a time with AVX-512
//! (where the CPU and the compiler have it) and four at a time with AVX2: motion, rotation,
//! angle wrap, cell location, the ball's distance and bearing, the pose-cell table and V\*
//! gathered, and `R + γ V*(s')` — without a branch.
//!
//! Both passes do exactly the operations of [`KeeperTask`]'s
//! [`successor`](rtqmdp_decide::ParticleTask::successor) and [`ValueTable::value_of`] (`f64`, no fused
//! multiply-adds, branches turned into selects), so every value is the same bit for bit.
//! What they do not handle — an angle more than one turn out of range, a heading at exactly
//! +180° after rounding, NaN — is flagged and recomputed by `successor` itself, as are the
//! last `n mod 4` particles, and every particle on a CPU without AVX2. The AVX-512 pass (F, VL and
//! DQ, detected at run time) takes the whole blocks, the AVX2 pass the rest.

use super::keeper::{KeeperCtx, KeeperPrep};
use crate::KeeperTask;
use rtqmdp_decide::{FastAxis, MotionFactors, ParticleBatch, ParticleTask, ValueTable};
use rtqmdp_world::Motion;
use std::f64::consts::{PI, TAU};

/// Particles per [`Block`].
const L: usize = 8;

/// Eight particles in structure-of-arrays form (one cache line per field).
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Block {
    x: [f64; L],
    y: [f64; L],
    theta: [f64; L],
    cos_t: [f64; L],
    sin_t: [f64; L],
    bx: [f64; L],
    by: [f64; L],
    f: [[f64; L]; 6],
    /// All bits set when the particle sees the ball, else 0.
    ball_mask: [f64; L],
}

impl Default for Block {
    fn default() -> Self {
        Self {
            x: [0.0; L],
            y: [0.0; L],
            theta: [0.0; L],
            cos_t: [0.0; L],
            sin_t: [0.0; L],
            bx: [0.0; L],
            by: [0.0; L],
            f: [[0.0; L]; 6],
            ball_mask: [0.0; L],
        }
    }
}

/// Buffer of prepared keeper particles ([`ParticleBatch`] of [`KeeperTask`]) in blocks of
/// eight (structure of arrays within a block), with the scratch arrays of the successor loop.
/// Clearing keeps the blocks, so refilling does not allocate or zero anything.
#[derive(Debug, Clone, Default)]
pub struct KeeperBatch {
    /// Particle `j` is lane `j % 8` of block `j / 8`; lanes past `len` hold stale values.
    blocks: Vec<Block>,
    len: usize,
    /// Per four particles: the lanes the vector pass leaves to `successor`.
    flags: Vec<u8>,
    /// Per pose cell: reward (3) when free, NaN when not.
    pose_tab: Vec<f32>,
    /// Particles that see the ball.
    n_ball: usize,
    /// `cos_t` and `sin_t` hold the headings' trigonometry (computed by the batch, four
    /// particles at a time, before the first candidate).
    trig_ready: bool,
}

impl ParticleBatch<KeeperPrep> for KeeperBatch {
    fn clear(&mut self) {
        self.len = 0;
        self.n_ball = 0;
        self.trig_ready = false;
    }

    #[inline]
    fn push(&mut self, p: &KeeperPrep, m: &MotionFactors) {
        let (b, l) = (self.len / L, self.len % L);
        if b == self.blocks.len() {
            self.blocks.push(Block::default());
        }
        let blk = &mut self.blocks[b];
        blk.x[l] = p.x;
        blk.y[l] = p.y;
        blk.theta[l] = p.theta;
        // the trigonometry is the batch's own (`KeeperBatch::trig`); a prep from
        // `prepare_with` leaves it out
        let (bx, by) = p.ball.unwrap_or((0.0, 0.0));
        blk.bx[l] = bx;
        blk.by[l] = by;
        blk.ball_mask[l] = if p.ball.is_some() {
            f64::from_bits(u64::MAX)
        } else {
            0.0
        };
        for (v, &f) in blk.f.iter_mut().zip(&m.0) {
            v[l] = f;
        }
        self.n_ball += p.ball.is_some() as usize;
        self.len += 1;
        self.trig_ready = false;
    }

    fn len(&self) -> usize {
        self.len
    }

    fn shrink_to(&mut self, particles: usize) {
        self.clear();
        // the pose-cell table depends on the task only: kept
        self.blocks.truncate(particles.div_ceil(L));
        self.blocks.shrink_to_fit();
        self.flags.truncate(particles.div_ceil(4));
        self.flags.shrink_to_fit();
    }

    fn capacity(&self) -> usize {
        self.blocks.capacity() * L
    }
}

impl KeeperBatch {
    /// Particle `j` as pushed (with the batch's trigonometry) and its motion factors.
    fn get(&self, j: usize) -> (KeeperPrep, MotionFactors) {
        let (b, l) = (&self.blocks[j / L], j % L);
        let prep = KeeperPrep {
            x: b.x[l],
            y: b.y[l],
            theta: b.theta[l],
            cos_t: b.cos_t[l],
            sin_t: b.sin_t[l],
            ball: if b.ball_mask[l].to_bits() != 0 {
                Some((b.bx[l], b.by[l]))
            } else {
                None
            },
        };
        (prep, MotionFactors(std::array::from_fn(|k| b.f[k][l])))
    }
}

/// Grid constants of the vectorised pass.
#[derive(Clone, Copy)]
struct Consts {
    nominal: Motion,
    x: FastAxis,
    y: FastAxis,
    t: FastAxis,
    r: FastAxis,
    phi: FastAxis,
    sx: u32,
    sy: u32,
    n_phi: u32,
    r_lo2: f64,
}

/// The values of the first `n − n mod 4` particles' successors, four at a time with AVX2
/// (the operations of `successor` and `value_of`, so the same bits; no fused
/// multiply-adds), and a flag per particle for the cases it leaves to `successor`. Needs
/// non-periodic x, y, r and φ axes (the keeper's).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn kernel_avx2<const BALL: bool>(
    b: &mut KeeperBatch,
    c: &Consts,
    v: &Values<'_>,
    q_out: &mut [f64],
    start: usize,
) {
    use std::arch::x86_64::*;
    let n = b.len;
    let n4 = n / 4 * 4;
    let m = c.nominal;
    let set = _mm256_set1_pd;
    let (ndx, ndy, ndt) = (set(m.dx), set(m.dy), set(m.dtheta));
    let (pi, tau, pi3, npi, npi3) = (set(PI), set(TAU), set(3.0 * PI), set(-PI), set(-3.0 * PI));
    let deg = set(1.0f64.to_degrees());
    let zero = _mm256_setzero_pd();
    let sign = set(-0.0);
    let (one, c066, pi4, pi2) = (
        set(1.0),
        set(0.66),
        set(std::f64::consts::FRAC_PI_4),
        set(std::f64::consts::FRAC_PI_2),
    );
    let r_lo2 = set(c.r_lo2);
    let (sx, sy, nphi) = (
        _mm_set1_epi32(c.sx as i32),
        _mm_set1_epi32(c.sy as i32),
        _mm_set1_epi32(c.n_phi as i32),
    );
    let (inv_base, n_ball) = (
        _mm_set1_epi32(v.inv_base as i32),
        _mm_set1_epi32(v.n_ball as i32),
    );
    let (step, lost, gamma, q_oob) = (set(v.step), set(v.lost), set(v.gamma), set(v.q_out));
    let all = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    // the low 32 bits of each 64-bit lane
    let lo32 = _mm256_setr_epi32(0, 2, 4, 6, 0, 0, 0, 0);
    let narrow = |m: __m256d| {
        _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(m), lo32))
    };
    // (ok mask, index) of one axis
    let axis = |a: &FastAxis, v: __m256d| -> (__m256d, __m128i) {
        let t = _mm256_mul_pd(_mm256_sub_pd(v, set(a.lo)), set(a.inv_width));
        let ok = _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_GE_OQ>(t, zero),
            _mm256_cmp_pd::<_CMP_LT_OQ>(t, set(a.count_f)),
        );
        (ok, _mm256_cvttpd_epi32(_mm256_and_pd(t, ok)))
    };
    use rtqmdp_filter::fastmath::{ATAN_P as P, ATAN_Q as Q};
    let (mul, add, sub, div) = (_mm256_mul_pd, _mm256_add_pd, _mm256_sub_pd, _mm256_div_pd);
    let tab = b.pose_tab.as_ptr();
    let values = v.values.as_ptr();
    let mut j = start;
    while j < n4 {
        // SAFETY: j + 4 <= n, so lanes j..j + 4 lie in block j / 8 (j % 8 is 0 or 4); `flags`
        // has n / 4 entries and `q_out` at least n.
        unsafe {
            let blk = &*b.blocks.as_ptr().add(j / L);
            let o = j % L;
            let ld = |v: &[f64; L]| _mm256_load_pd(v.as_ptr().add(o));
            let dx = add(mul(ndx, ld(&blk.f[0])), ld(&blk.f[1]));
            let dy = add(mul(ndy, ld(&blk.f[2])), ld(&blk.f[3]));
            let dth = add(mul(ndt, ld(&blk.f[4])), ld(&blk.f[5]));
            let (ct, st) = (ld(&blk.cos_t), ld(&blk.sin_t));
            let xx = sub(add(ld(&blk.x), mul(dx, ct)), mul(dy, st));
            let yy = add(add(ld(&blk.y), mul(dx, st)), mul(dy, ct));
            let a = add(ld(&blk.theta), dth);
            let w = _mm256_blendv_pd(a, sub(a, tau), _mm256_cmp_pd::<_CMP_GE_OQ>(a, pi));
            let w = _mm256_blendv_pd(w, add(a, tau), _mm256_cmp_pd::<_CMP_LT_OQ>(a, npi));
            let wrap_ok = _mm256_and_pd(
                _mm256_and_pd(
                    _mm256_cmp_pd::<_CMP_GE_OQ>(a, npi3),
                    _mm256_cmp_pd::<_CMP_LT_OQ>(a, pi3),
                ),
                _mm256_and_pd(
                    _mm256_cmp_pd::<_CMP_GE_OQ>(w, npi),
                    _mm256_cmp_pd::<_CMP_LT_OQ>(w, pi),
                ),
            );
            let (okx, ix) = axis(&c.x, xx);
            let (oky, iy) = axis(&c.y, yy);
            let (okt, it) = axis(&c.t, mul(w, deg));
            let pose_ok = _mm256_and_pd(_mm256_and_pd(okx, oky), okt);
            let rare = if c.t.periodic {
                _mm256_andnot_pd(_mm256_and_pd(wrap_ok, okt), all)
            } else {
                _mm256_andnot_pd(wrap_ok, all)
            };
            // (out-of-range axes have index 0, so pc is a pose cell in any case)
            let pc = _mm_add_epi32(
                _mm_add_epi32(_mm_mullo_epi32(ix, sx), _mm_mullo_epi32(iy, sy)),
                it,
            );
            // the pose-cell table: reward (3), NaN when the cell is not free
            let pt = _mm256_cvtps_pd(_mm_i32gather_ps::<4>(tab, pc));
            let free = _mm256_cmp_pd::<_CMP_ORD_Q>(pt, pt);
            let inv = _mm_add_epi32(inv_base, pc);
            let unseen_r = add(step, pt);
            let in_dom = _mm256_and_pd(pose_ok, free);
            if !BALL {
                // no particle of the batch sees the ball
                let vv = _mm256_cvtps_pd(_mm_mask_i32gather_ps::<4>(
                    _mm_setzero_ps(),
                    values,
                    inv,
                    _mm_castsi128_ps(narrow(in_dom)),
                ));
                let qv = _mm256_blendv_pd(q_oob, add(unseen_r, mul(gamma, vv)), in_dom);
                _mm256_storeu_pd(q_out.as_mut_ptr().add(j), qv);
                *b.flags.get_unchecked_mut(j / 4) = _mm256_movemask_pd(rare) as u8;
                j += 4;
                continue;
            }
            // the ball
            let px = sub(ld(&blk.bx), dx);
            let py = sub(ld(&blk.by), dy);
            let r2 = add(mul(px, px), mul(py, py));
            let (okr, ir) = axis(&c.r, _mm256_sqrt_pd(r2));
            // fastmath::atan2(py, px) without branches (as `atan2_branchless`)
            let (ax, ay) = (_mm256_andnot_pd(sign, px), _mm256_andnot_pd(sign, py));
            let swap = _mm256_cmp_pd::<_CMP_GT_OQ>(ay, ax);
            let num = _mm256_blendv_pd(ay, ax, swap);
            let den = _mm256_blendv_pd(ax, ay, swap);
            let z = _mm256_blendv_pd(div(num, den), zero, _mm256_cmp_pd::<_CMP_EQ_OQ>(den, zero));
            let big = _mm256_cmp_pd::<_CMP_GT_OQ>(z, c066);
            // the range reduction's division only when a lane needs it
            let wv = if _mm256_movemask_pd(big) != 0 {
                _mm256_blendv_pd(z, div(sub(z, one), add(z, one)), big)
            } else {
                z
            };
            let base = _mm256_and_pd(big, pi4);
            let ww = mul(wv, wv);
            let p = add(
                mul(
                    add(
                        mul(
                            add(mul(add(mul(set(P[0]), ww), set(P[1])), ww), set(P[2])),
                            ww,
                        ),
                        set(P[3]),
                    ),
                    ww,
                ),
                set(P[4]),
            );
            let q = add(
                mul(
                    add(
                        mul(
                            add(
                                mul(add(mul(add(ww, set(Q[0])), ww), set(Q[1])), ww),
                                set(Q[2]),
                            ),
                            ww,
                        ),
                        set(Q[3]),
                    ),
                    ww,
                ),
                set(Q[4]),
            );
            let at = add(base, add(wv, div(mul(mul(wv, ww), p), q)));
            let at = _mm256_blendv_pd(at, sub(pi2, at), swap);
            let at = _mm256_blendv_pd(at, sub(pi, at), px);
            let at = _mm256_xor_pd(at, _mm256_and_pd(py, sign));
            let (okp, ip) = axis(&c.phi, mul(sub(at, dth), deg));
            let bc = _mm_add_epi32(_mm_mullo_epi32(ir, nphi), ip);
            let vis = _mm_add_epi32(_mm_mullo_epi32(pc, n_ball), bc);
            let has = ld(&blk.ball_mask);
            let touched = _mm256_and_pd(has, _mm256_cmp_pd::<_CMP_LT_OQ>(r2, r_lo2));
            let in_dom = _mm256_andnot_pd(touched, in_dom);
            let seen = _mm256_and_pd(has, _mm256_and_pd(okr, okp));
            // seen: (step, vis); lost: (step + ball_lost + (3), inv); no ball: (step + (3), inv)
            let reward =
                _mm256_blendv_pd(_mm256_blendv_pd(unseen_r, add(lost, pt), has), step, seen);
            let cell = _mm_blendv_epi8(inv, vis, narrow(seen));
            let vv = _mm256_cvtps_pd(_mm_mask_i32gather_ps::<4>(
                _mm_setzero_ps(),
                values,
                cell,
                _mm_castsi128_ps(narrow(in_dom)),
            ));
            let qv = _mm256_blendv_pd(q_oob, add(reward, mul(gamma, vv)), in_dom);
            _mm256_storeu_pd(q_out.as_mut_ptr().add(j), qv);
            *b.flags.get_unchecked_mut(j / 4) = _mm256_movemask_pd(rare) as u8;
        }
        j += 4;
    }
}

/// [`kernel_avx2`] eight particles (one block) at a time with AVX-512: the same operations
/// lane by lane (selects by mask registers instead of sign-bit masks), so the same bits, for
/// the first `n − n mod 8` particles.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2")]
#[clippy::msrv = "1.89"]
fn kernel_avx512<const BALL: bool>(
    b: &mut KeeperBatch,
    c: &Consts,
    v: &Values<'_>,
    q_out: &mut [f64],
) {
    use std::arch::x86_64::*;
    let n8 = b.len / L;
    let m = c.nominal;
    let set = _mm512_set1_pd;
    let (ndx, ndy, ndt) = (set(m.dx), set(m.dy), set(m.dtheta));
    let (pi, tau, pi3, npi, npi3) = (set(PI), set(TAU), set(3.0 * PI), set(-PI), set(-3.0 * PI));
    let deg = set(1.0f64.to_degrees());
    let zero = _mm512_setzero_pd();
    let sign = _mm512_set1_epi64(i64::MIN);
    let (one, c066, pi4, pi2) = (
        set(1.0),
        set(0.66),
        set(std::f64::consts::FRAC_PI_4),
        set(std::f64::consts::FRAC_PI_2),
    );
    let r_lo2 = set(c.r_lo2);
    let (sx, sy, nphi) = (
        _mm256_set1_epi32(c.sx as i32),
        _mm256_set1_epi32(c.sy as i32),
        _mm256_set1_epi32(c.n_phi as i32),
    );
    let (inv_base, n_ball) = (
        _mm256_set1_epi32(v.inv_base as i32),
        _mm256_set1_epi32(v.n_ball as i32),
    );
    let (step, lost, gamma, q_oob) = (set(v.step), set(v.lost), set(v.gamma), set(v.q_out));
    // (ok mask, index) of one axis
    let axis = |a: &FastAxis, v: __m512d| -> (__mmask8, __m256i) {
        let t = _mm512_mul_pd(_mm512_sub_pd(v, set(a.lo)), set(a.inv_width));
        let ok = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(
            _mm512_cmp_pd_mask::<_CMP_GE_OQ>(t, zero),
            t,
            set(a.count_f),
        );
        (ok, _mm512_cvttpd_epi32(_mm512_maskz_mov_pd(ok, t)))
    };
    use rtqmdp_filter::fastmath::{ATAN_P as P, ATAN_Q as Q};
    let (mul, add, sub, div) = (_mm512_mul_pd, _mm512_add_pd, _mm512_sub_pd, _mm512_div_pd);
    let sign_of = |v: __m512d| _mm512_movepi64_mask(_mm512_castpd_si512(v));
    let tab = b.pose_tab.as_ptr();
    let values = v.values.as_ptr();
    for k in 0..n8 {
        // SAFETY: block k is full (k < n / 8); `flags` has n / 4 entries and `q_out` at least n.
        unsafe {
            let blk = &*b.blocks.as_ptr().add(k);
            let ld = |v: &[f64; L]| _mm512_load_pd(v.as_ptr());
            let dx = add(mul(ndx, ld(&blk.f[0])), ld(&blk.f[1]));
            let dy = add(mul(ndy, ld(&blk.f[2])), ld(&blk.f[3]));
            let dth = add(mul(ndt, ld(&blk.f[4])), ld(&blk.f[5]));
            let (ct, st) = (ld(&blk.cos_t), ld(&blk.sin_t));
            let xx = sub(add(ld(&blk.x), mul(dx, ct)), mul(dy, st));
            let yy = add(add(ld(&blk.y), mul(dx, st)), mul(dy, ct));
            let a = add(ld(&blk.theta), dth);
            let w = _mm512_mask_blend_pd(_mm512_cmp_pd_mask::<_CMP_GE_OQ>(a, pi), a, sub(a, tau));
            let w = _mm512_mask_blend_pd(_mm512_cmp_pd_mask::<_CMP_LT_OQ>(a, npi), w, add(a, tau));
            let wrap_ok = _mm512_cmp_pd_mask::<_CMP_GE_OQ>(a, npi3)
                & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(a, pi3)
                & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(w, npi)
                & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(w, pi);
            let (okx, ix) = axis(&c.x, xx);
            let (oky, iy) = axis(&c.y, yy);
            let (okt, it) = axis(&c.t, mul(w, deg));
            let pose_ok = okx & oky & okt;
            let rare = if c.t.periodic {
                !(wrap_ok & okt)
            } else {
                !wrap_ok
            };
            let pc = _mm256_add_epi32(
                _mm256_add_epi32(_mm256_mullo_epi32(ix, sx), _mm256_mullo_epi32(iy, sy)),
                it,
            );
            let pt = _mm512_cvtps_pd(_mm256_i32gather_ps::<4>(tab, pc));
            let free = _mm512_cmp_pd_mask::<_CMP_ORD_Q>(pt, pt);
            let inv = _mm256_add_epi32(inv_base, pc);
            let unseen_r = add(step, pt);
            let in_dom = pose_ok & free;
            let (cell, reward, in_dom) = if !BALL {
                (inv, unseen_r, in_dom)
            } else {
                let px = sub(ld(&blk.bx), dx);
                let py = sub(ld(&blk.by), dy);
                let r2 = add(mul(px, px), mul(py, py));
                let (okr, ir) = axis(&c.r, _mm512_sqrt_pd(r2));
                let (ax, ay) = (_mm512_abs_pd(px), _mm512_abs_pd(py));
                let swap = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(ay, ax);
                let num = _mm512_mask_blend_pd(swap, ay, ax);
                let den = _mm512_mask_blend_pd(swap, ax, ay);
                let z = _mm512_mask_blend_pd(
                    _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(den, zero),
                    div(num, den),
                    zero,
                );
                let big = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(z, c066);
                let wv = if big != 0 {
                    _mm512_mask_blend_pd(big, z, div(sub(z, one), add(z, one)))
                } else {
                    z
                };
                let base = _mm512_maskz_mov_pd(big, pi4);
                let ww = mul(wv, wv);
                let p = add(
                    mul(
                        add(
                            mul(
                                add(mul(add(mul(set(P[0]), ww), set(P[1])), ww), set(P[2])),
                                ww,
                            ),
                            set(P[3]),
                        ),
                        ww,
                    ),
                    set(P[4]),
                );
                let q = add(
                    mul(
                        add(
                            mul(
                                add(
                                    mul(add(mul(add(ww, set(Q[0])), ww), set(Q[1])), ww),
                                    set(Q[2]),
                                ),
                                ww,
                            ),
                            set(Q[3]),
                        ),
                        ww,
                    ),
                    set(Q[4]),
                );
                let at = add(base, add(wv, div(mul(mul(wv, ww), p), q)));
                let at = _mm512_mask_blend_pd(swap, at, sub(pi2, at));
                let at = _mm512_mask_blend_pd(sign_of(px), at, sub(pi, at));
                let at = _mm512_castsi512_pd(_mm512_xor_si512(
                    _mm512_castpd_si512(at),
                    _mm512_and_si512(_mm512_castpd_si512(py), sign),
                ));
                let (okp, ip) = axis(&c.phi, mul(sub(at, dth), deg));
                let bc = _mm256_add_epi32(_mm256_mullo_epi32(ir, nphi), ip);
                let vis = _mm256_add_epi32(_mm256_mullo_epi32(pc, n_ball), bc);
                let has = sign_of(ld(&blk.ball_mask));
                let touched = has & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(r2, r_lo2);
                let in_dom = !touched & in_dom;
                let seen = has & okr & okp;
                let reward = _mm512_mask_blend_pd(
                    seen,
                    _mm512_mask_blend_pd(has, unseen_r, add(lost, pt)),
                    step,
                );
                (_mm256_mask_blend_epi32(seen, inv, vis), reward, in_dom)
            };
            let vv = _mm512_cvtps_pd(_mm256_mmask_i32gather_ps::<4>(
                _mm256_setzero_ps(),
                in_dom,
                cell,
                values,
            ));
            let qv = _mm512_mask_blend_pd(in_dom, q_oob, add(reward, mul(gamma, vv)));
            _mm512_storeu_pd(q_out.as_mut_ptr().add(k * L), qv);
            *b.flags.get_unchecked_mut(2 * k) = rare & 0xf;
            *b.flags.get_unchecked_mut(2 * k + 1) = rare >> 4;
        }
    }
}

/// The CPU has what [`kernel_avx512`] needs (AVX-512 F, VL and DQ).
#[cfg(target_arch = "x86_64")]
#[clippy::msrv = "1.89"]
fn has_avx512() -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512vl")
        && std::arch::is_x86_feature_detected!("avx512dq")
}

/// What the value pass needs besides the grid.
struct Values<'v> {
    values: &'v [f32],
    gamma: f64,
    /// `R + γ V*` of an out-of-domain successor.
    q_out: f64,
    step: f64,
    /// step + ball lost.
    lost: f64,
    inv_base: usize,
    n_ball: usize,
}

impl KeeperBatch {
    /// [`ParticleTask::batch_values`] of the keeper.
    pub(crate) fn values(
        &mut self,
        task: &KeeperTask,
        solved: &ValueTable<'_>,
        ctx: &KeeperCtx,
        nominal: &Motion,
        q: &mut [f64],
    ) {
        let n = self.len;
        let q = &mut q[..n];
        let n_pose = task.pose_grid().len();
        if self.pose_tab.len() != n_pose {
            // built once per buffer (a buffer serves one task)
            self.pose_tab.clear();
            self.pose_tab.extend((0..n_pose).map(|p| {
                if task.pose_cell_free(p) {
                    task.unseen_reward(p)
                } else {
                    f32::NAN
                }
            }));
        }
        let consts = Consts {
            nominal: *nominal,
            x: ctx.pose.x,
            y: ctx.pose.y,
            t: ctx.pose.theta,
            r: ctx.r,
            phi: ctx.phi,
            sx: ctx.pose.sx as u32,
            sy: ctx.pose.sy as u32,
            n_phi: ctx.n_phi as u32,
            r_lo2: ctx.r_lo2,
        };
        let v = Values {
            values: solved.values(),
            gamma: solved.discount(),
            q_out: (ctx.step + ctx.out) + solved.discount() * solved.out_value(),
            step: ctx.step,
            lost: ctx.step + ctx.ball_lost,
            inv_base: ctx.inv_base,
            n_ball: ctx.n_ball,
        };
        let scalar = |b: &KeeperBatch, j: usize| {
            let (prep, factors) = b.get(j);
            solved.value_of(&task.successor(&prep, ctx, &factors.realise(nominal)))
        };
        if !self.trig_ready {
            self.trig();
        }
        let mut done = 0;
        #[cfg(target_arch = "x86_64")]
        if !(consts.x.periodic || consts.y.periodic || consts.r.periodic || consts.phi.periodic)
            && v.values.len() < i32::MAX as usize
            && std::arch::is_x86_feature_detected!("avx2")
        {
            self.flags.resize(n / 4, 0);
            // whole blocks of eight with AVX-512 where the CPU has it, the rest with AVX2
            let mut start = 0;
            if has_avx512() {
                // SAFETY: the CPU supports AVX-512 F, VL and DQ (checked above).
                unsafe {
                    if self.n_ball > 0 {
                        kernel_avx512::<true>(self, &consts, &v, q)
                    } else {
                        kernel_avx512::<false>(self, &consts, &v, q)
                    }
                };
                start = n / L * L;
            }
            // SAFETY: the CPU supports AVX2 (checked above).
            unsafe {
                if self.n_ball > 0 {
                    kernel_avx2::<true>(self, &consts, &v, q, start)
                } else {
                    kernel_avx2::<false>(self, &consts, &v, q, start)
                }
            };
            done = n / 4 * 4;
            for g in 0..n / 4 {
                let f = self.flags[g];
                if f != 0 {
                    for l in 0..4 {
                        if f & (1 << l) != 0 {
                            q[4 * g + l] = scalar(self, 4 * g + l);
                        }
                    }
                }
            }
        }
        for (j, qj) in q.iter_mut().enumerate().skip(done) {
            *qj = scalar(self, j);
        }
    }
}

impl KeeperBatch {
    /// `fastmath::sin_cos` of every heading into `sin_t`, `cos_t` (bit for bit; four at a
    /// time with AVX2).
    fn trig(&mut self) {
        let n = self.len;
        let nb = n.div_ceil(L);
        #[cfg(target_arch = "x86_64")]
        let avx2 = std::arch::is_x86_feature_detected!("avx2");
        for (k, b) in self.blocks[..nb].iter_mut().enumerate() {
            let lanes = (n - k * L).min(L);
            let mut done = 0;
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                // SAFETY: the CPU supports AVX2 (checked above).
                done = unsafe { trig_avx2(&b.theta[..lanes], &mut b.sin_t, &mut b.cos_t) };
            }
            for l in done..lanes {
                (b.sin_t[l], b.cos_t[l]) = rtqmdp_filter::fastmath::sin_cos(b.theta[l]);
            }
        }
        self.trig_ready = true;
    }
}

/// `fastmath::sin_cos` four headings at a time (the same operations, selects for the
/// quadrant); a group with a NaN or |θ| > 8π goes to the scalar function. Returns how many
/// headings it did (a multiple of 4).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn trig_avx2(theta: &[f64], sin: &mut [f64], cos: &mut [f64]) -> usize {
    use std::arch::x86_64::*;
    use std::f64::consts::FRAC_PI_2;
    let n4 = theta.len() / 4 * 4;
    let (sin, cos) = (&mut sin[..n4], &mut cos[..n4]);
    let set = _mm256_set1_pd;
    let (mul, add, sub) = (_mm256_mul_pd, _mm256_add_pd, _mm256_sub_pd);
    let sign = set(-0.0);
    let (limit, two_pi) = (set(8.0 * PI), set(2.0 / PI));
    let (half, nhalf, one, zero) = (set(0.5), set(-0.5), set(1.0), _mm256_setzero_pd());
    let (one_i, three_i) = (_mm_set1_epi32(1), _mm_set1_epi32(3));
    let two = set(2.0);
    for j in (0..n4).step_by(4) {
        // SAFETY: j + 4 <= n4 <= every slice's length.
        unsafe {
            let a = _mm256_loadu_pd(theta.as_ptr().add(j));
            let bad = _mm256_or_pd(
                _mm256_cmp_pd::<_CMP_UNORD_Q>(a, a),
                _mm256_cmp_pd::<_CMP_GT_OQ>(_mm256_andnot_pd(sign, a), limit),
            );
            if _mm256_movemask_pd(bad) != 0 {
                for l in j..j + 4 {
                    (sin[l], cos[l]) = rtqmdp_filter::fastmath::sin_cos(theta[l]);
                }
                continue;
            }
            let x = mul(a, two_pi);
            let k = _mm256_cvttpd_epi32(add(
                x,
                _mm256_blendv_pd(nhalf, half, _mm256_cmp_pd::<_CMP_GE_OQ>(x, zero)),
            ));
            let r = sub(a, mul(_mm256_cvtepi32_pd(k), set(FRAC_PI_2)));
            let r2 = mul(r, r);
            let s = mul(
                r,
                add(
                    one,
                    mul(
                        r2,
                        add(
                            set(-1.0 / 6.0),
                            mul(
                                r2,
                                add(
                                    set(1.0 / 120.0),
                                    mul(r2, add(set(-1.0 / 5040.0), mul(r2, set(1.0 / 362_880.0)))),
                                ),
                            ),
                        ),
                    ),
                ),
            );
            let c = add(
                one,
                mul(
                    r2,
                    add(
                        set(-0.5),
                        mul(
                            r2,
                            add(
                                set(1.0 / 24.0),
                                mul(
                                    r2,
                                    add(
                                        set(-1.0 / 720.0),
                                        mul(
                                            r2,
                                            add(
                                                set(1.0 / 40_320.0),
                                                mul(r2, set(-1.0 / 3_628_800.0)),
                                            ),
                                        ),
                                    ),
                                ),
                            ),
                        ),
                    ),
                ),
            );
            // quadrant q = k mod 4 (two's complement: k & 3 is rem_euclid)
            let q = _mm256_cvtepi32_pd(_mm_and_si128(k, three_i));
            let odd = _mm256_cmp_pd::<_CMP_EQ_OQ>(_mm256_cvtepi32_pd(_mm_and_si128(k, one_i)), one);
            let neg_a = _mm256_cmp_pd::<_CMP_GE_OQ>(q, two);
            let neg_b = _mm256_or_pd(
                _mm256_cmp_pd::<_CMP_EQ_OQ>(q, one),
                _mm256_cmp_pd::<_CMP_EQ_OQ>(q, two),
            );
            let va = _mm256_blendv_pd(s, c, odd);
            let vb = _mm256_blendv_pd(c, s, odd);
            _mm256_storeu_pd(
                sin.as_mut_ptr().add(j),
                _mm256_xor_pd(va, _mm256_and_pd(neg_a, sign)),
            );
            _mm256_storeu_pd(
                cos.as_mut_ptr().add(j),
                _mm256_xor_pd(vb, _mm256_and_pd(neg_b, sign)),
            );
        }
    }
    n4
}
