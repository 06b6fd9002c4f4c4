//! The keeper's batched successor loop: particles in structure-of-arrays form, one pass per
//! candidate action that the compiler vectorises (motion, rotation, angle wrap, cell
//! location, the ball's distance and bearing), then a scalar pass for the table look-ups.
//!
//! The vectorised pass does exactly the operations of [`KeeperTask`]'s
//! [`successor`](crate::ParticleTask::successor) (`f64`, no fused multiply-adds, branches
//! turned into selects), so every result is the same bit for bit. What it does not handle —
//! an angle more than one turn out of range, a heading at exactly +180° after rounding, a
//! periodic axis left, NaN — is flagged and recomputed by `successor` itself.

use crate::fastmath::atan2_branchless;
use crate::task::{FastAxis, KeeperCtx, KeeperPrep, MotionFactors, NO_CELL, ParticleBatch};
use crate::ParticleTask;
use rtqmdp_tasks::KeeperTask;
use rtqmdp_world::Motion;
use std::f64::consts::{PI, TAU};

const RARE: u8 = 1;
const POSE_OUT: u8 = 2;
const TOUCHED: u8 = 4;
const LOST: u8 = 8;
const NO_BALL: u8 = 16;

/// Structure-of-arrays buffer of prepared keeper particles ([`ParticleBatch`] of
/// [`KeeperTask`]), with the scratch arrays of the successor loop.
#[derive(Debug, Clone, Default)]
pub struct KeeperBatch {
    x: Vec<f64>,
    y: Vec<f64>,
    theta: Vec<f64>,
    cos_t: Vec<f64>,
    sin_t: Vec<f64>,
    bx: Vec<f64>,
    by: Vec<f64>,
    has_ball: Vec<bool>,
    f: [Vec<f64>; 6],
    pc: Vec<u32>,
    bc: Vec<u32>,
    flags: Vec<u8>,
    /// Particles that see the ball.
    n_ball: usize,
}

impl ParticleBatch<KeeperPrep> for KeeperBatch {
    fn clear(&mut self) {
        for v in [&mut self.x, &mut self.y, &mut self.theta, &mut self.cos_t, &mut self.sin_t, &mut self.bx, &mut self.by] {
            v.clear();
        }
        self.has_ball.clear();
        self.n_ball = 0;
        for v in &mut self.f {
            v.clear();
        }
    }

    #[inline]
    fn push(&mut self, p: &KeeperPrep, m: &MotionFactors) {
        self.x.push(p.x);
        self.y.push(p.y);
        self.theta.push(p.theta);
        self.cos_t.push(p.cos_t);
        self.sin_t.push(p.sin_t);
        let (bx, by) = p.ball.unwrap_or((0.0, 0.0));
        self.bx.push(bx);
        self.by.push(by);
        self.has_ball.push(p.ball.is_some());
        self.n_ball += p.ball.is_some() as usize;
        for (v, &f) in self.f.iter_mut().zip(&m.0) {
            v.push(f);
        }
    }

    fn len(&self) -> usize {
        self.x.len()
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

/// In-range test and truncated index of one axis (the index is 0 when out of range).
#[inline(always)]
fn axis(a: &FastAxis, v: f64) -> (bool, u32) {
    let t = (v - a.lo) * a.inv_width;
    let ok = (t >= 0.0) & (t < a.count_f);
    let tc = if ok { t } else { 0.0 };
    // SAFETY: 0 ≤ tc < count, which fits in an i32 (grids have far fewer cells per axis).
    (ok, unsafe { tc.to_int_unchecked::<i32>() } as u32)
}

/// The vectorisable pass: pose cell, ball cell and flags of particles `from..`.
#[inline(always)]
fn kernel_range(b: &mut KeeperBatch, c: &Consts, from: usize) {
    let n = b.x.len();
    let (x, y, th, ct, st) = (&b.x[..n], &b.y[..n], &b.theta[..n], &b.cos_t[..n], &b.sin_t[..n]);
    let (bxs, bys, hb) = (&b.bx[..n], &b.by[..n], &b.has_ball[..n]);
    let [f0, f1, f2, f3, f4, f5] = &b.f;
    let (f0, f1, f2, f3, f4, f5) = (&f0[..n], &f1[..n], &f2[..n], &f3[..n], &f4[..n], &f5[..n]);
    let (pc, bc, flags) = (&mut b.pc[..n], &mut b.bc[..n], &mut b.flags[..n]);
    let m = c.nominal;
    for j in from..n {
        // realise_motion with the per-particle factors
        let dx = m.dx * f0[j] + f1[j];
        let dy = m.dy * f2[j] + f3[j];
        let dth = m.dtheta * f4[j] + f5[j];
        let xx = x[j] + dx * ct[j] - dy * st[j];
        let yy = y[j] + dx * st[j] + dy * ct[j];
        // wrap_angle's fast paths; anything else is recomputed
        let a = th[j] + dth;
        let w = if a >= PI { a - TAU } else { a };
        let w = if a < -PI { a + TAU } else { w };
        let wrap_ok = (a >= -3.0 * PI) & (a < 3.0 * PI) & (w >= -PI) & (w < PI);
        let (okx, ix) = axis(&c.x, xx);
        let (oky, iy) = axis(&c.y, yy);
        let (okt, it) = axis(&c.t, w.to_degrees());
        let pose_ok = okx & oky & okt;
        let rare_pose = !wrap_ok | (!okx & c.x.periodic) | (!oky & c.y.periodic) | (!okt & c.t.periodic);
        pc[j] = ix * c.sx + iy * c.sy + it;
        // the ball: `ball_after_motion`'s distance and bearing
        let px = bxs[j] - dx;
        let py = bys[j] - dy;
        let r2 = px * px + py * py;
        let (okr, ir) = axis(&c.r, r2.sqrt());
        let (okp, ip) = axis(&c.phi, (atan2_branchless(py, px) - dth).to_degrees());
        let rare_ball = hb[j] & ((!okr & c.r.periodic) | (!okp & c.phi.periodic));
        bc[j] = ir * c.n_phi + ip;
        flags[j] = ((rare_pose | rare_ball) as u8)
            | ((!pose_ok) as u8) << 1
            | ((r2 < c.r_lo2) as u8) << 2
            | ((!(okr & okp)) as u8) << 3
            | ((!hb[j]) as u8) << 4;
    }
}

/// [`kernel_range`] four particles at a time with AVX2 (the same operations, so the same bits;
/// no fused multiply-adds). Needs non-periodic x, y, r and φ axes (the keeper's); the
/// remainder of the batch goes through [`kernel_range`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn kernel_avx2<const BALL: bool>(b: &mut KeeperBatch, c: &Consts) {
    use std::arch::x86_64::*;
    let n = b.x.len();
    let n4 = n / 4 * 4;
    let m = c.nominal;
    let set = _mm256_set1_pd;
    let (ndx, ndy, ndt) = (set(m.dx), set(m.dy), set(m.dtheta));
    let (pi, tau, pi3, npi, npi3) = (set(PI), set(TAU), set(3.0 * PI), set(-PI), set(-3.0 * PI));
    let deg = set(1.0f64.to_degrees());
    let zero = _mm256_setzero_pd();
    let sign = set(-0.0);
    let (one, c066, pi4, pi2) = (set(1.0), set(0.66), set(std::f64::consts::FRAC_PI_4), set(std::f64::consts::FRAC_PI_2));
    let r_lo2 = set(c.r_lo2);
    let (sx, sy, nphi) = (_mm_set1_epi32(c.sx as i32), _mm_set1_epi32(c.sy as i32), _mm_set1_epi32(c.n_phi as i32));
    // (ok mask, index) of one axis
    let axis = |a: &FastAxis, v: __m256d| -> (__m256d, __m128i) {
        let t = _mm256_mul_pd(_mm256_sub_pd(v, set(a.lo)), set(a.inv_width));
        let ok = _mm256_and_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(t, zero), _mm256_cmp_pd::<_CMP_LT_OQ>(t, set(a.count_f)));
        (ok, _mm256_cvttpd_epi32(_mm256_and_pd(t, ok)))
    };
    const P: [f64; 5] = [
        -8.750_608_600_031_904e-1,
        -1.615_753_718_733_365e1,
        -7.500_855_792_314_705e1,
        -1.228_866_684_490_136e2,
        -6.485_021_904_942_025e1,
    ];
    const Q: [f64; 5] = [
        2.485_846_490_142_306e1,
        1.650_270_098_316_988e2,
        4.328_810_604_912_903e2,
        4.853_903_996_359_137e2,
        1.945_506_571_482_614e2,
    ];
    let (mul, add, sub, div) = (_mm256_mul_pd, _mm256_add_pd, _mm256_sub_pd, _mm256_div_pd);
    let mut j = 0;
    while j < n4 {
        // SAFETY: j + 4 <= n for every array of the batch (all have n entries; the scratch
        // arrays were resized to n).
        unsafe {
            let ld = |v: &Vec<f64>| _mm256_loadu_pd(v.as_ptr().add(j));
            let dx = add(mul(ndx, ld(&b.f[0])), ld(&b.f[1]));
            let dy = add(mul(ndy, ld(&b.f[2])), ld(&b.f[3]));
            let dth = add(mul(ndt, ld(&b.f[4])), ld(&b.f[5]));
            let (ct, st) = (ld(&b.cos_t), ld(&b.sin_t));
            let xx = sub(add(ld(&b.x), mul(dx, ct)), mul(dy, st));
            let yy = add(add(ld(&b.y), mul(dx, st)), mul(dy, ct));
            let a = add(ld(&b.theta), dth);
            let w = _mm256_blendv_pd(a, sub(a, tau), _mm256_cmp_pd::<_CMP_GE_OQ>(a, pi));
            let w = _mm256_blendv_pd(w, add(a, tau), _mm256_cmp_pd::<_CMP_LT_OQ>(a, npi));
            let wrap_ok = _mm256_and_pd(
                _mm256_and_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(a, npi3), _mm256_cmp_pd::<_CMP_LT_OQ>(a, pi3)),
                _mm256_and_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(w, npi), _mm256_cmp_pd::<_CMP_LT_OQ>(w, pi)),
            );
            let (okx, ix) = axis(&c.x, xx);
            let (oky, iy) = axis(&c.y, yy);
            let (okt, it) = axis(&c.t, mul(w, deg));
            let pose_ok = _mm256_and_pd(_mm256_and_pd(okx, oky), okt);
            let rare = if c.t.periodic { _mm256_andnot_pd(_mm256_and_pd(wrap_ok, okt), _mm256_castsi256_pd(_mm256_set1_epi64x(-1))) } else { _mm256_andnot_pd(wrap_ok, _mm256_castsi256_pd(_mm256_set1_epi64x(-1))) };
            let pc = _mm_add_epi32(_mm_add_epi32(_mm_mullo_epi32(ix, sx), _mm_mullo_epi32(iy, sy)), it);
            _mm_storeu_si128(b.pc.as_mut_ptr().add(j) as *mut __m128i, pc);
            let m_rare = _mm256_movemask_pd(rare);
            let m_out = !_mm256_movemask_pd(pose_ok);
            if !BALL {
                // no particle of the batch sees the ball: the ball cell and flags are unused
                for l in 0..4 {
                    let bit = |m: i32, k: u8| (((m >> l) & 1) as u8) << k;
                    *b.flags.get_unchecked_mut(j + l) = bit(m_rare, 0) | bit(m_out, 1) | NO_BALL;
                }
                j += 4;
                continue;
            }
            // the ball
            let px = sub(ld(&b.bx), dx);
            let py = sub(ld(&b.by), dy);
            let r2 = add(mul(px, px), mul(py, py));
            let (okr, ir) = axis(&c.r, _mm256_sqrt_pd(r2));
            // atan2_branchless(py, px)
            let (ax, ay) = (_mm256_andnot_pd(sign, px), _mm256_andnot_pd(sign, py));
            let swap = _mm256_cmp_pd::<_CMP_GT_OQ>(ay, ax);
            let num = _mm256_blendv_pd(ay, ax, swap);
            let den = _mm256_blendv_pd(ax, ay, swap);
            let z = _mm256_blendv_pd(div(num, den), zero, _mm256_cmp_pd::<_CMP_EQ_OQ>(den, zero));
            let big = _mm256_cmp_pd::<_CMP_GT_OQ>(z, c066);
            // the range reduction's division only when a lane needs it
            let wv = if _mm256_movemask_pd(big) != 0 { _mm256_blendv_pd(z, div(sub(z, one), add(z, one)), big) } else { z };
            let base = _mm256_and_pd(big, pi4);
            let ww = mul(wv, wv);
            let p = add(mul(add(mul(add(mul(add(mul(set(P[0]), ww), set(P[1])), ww), set(P[2])), ww), set(P[3])), ww), set(P[4]));
            let q = add(mul(add(mul(add(mul(add(mul(add(ww, set(Q[0])), ww), set(Q[1])), ww), set(Q[2])), ww), set(Q[3])), ww), set(Q[4]));
            let at = add(base, add(wv, div(mul(mul(wv, ww), p), q)));
            let at = _mm256_blendv_pd(at, sub(pi2, at), swap);
            let at = _mm256_blendv_pd(at, sub(pi, at), px);
            let at = _mm256_xor_pd(at, _mm256_and_pd(py, sign));
            let (okp, ip) = axis(&c.phi, mul(sub(at, dth), deg));
            let bc = _mm_add_epi32(_mm_mullo_epi32(ir, nphi), ip);
            _mm_storeu_si128(b.bc.as_mut_ptr().add(j) as *mut __m128i, bc);
            let m_touch = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(r2, r_lo2));
            let m_lost = !_mm256_movemask_pd(_mm256_and_pd(okr, okp));
            for l in 0..4 {
                let bit = |m: i32, k: u8| (((m >> l) & 1) as u8) << k;
                *b.flags.get_unchecked_mut(j + l) =
                    bit(m_rare, 0) | bit(m_out, 1) | bit(m_touch, 2) | bit(m_lost, 3) | ((!*b.has_ball.get_unchecked(j + l)) as u8) << 4;
            }
        }
        j += 4;
    }
    kernel_range(b, c, n4);
}

fn kernel_dispatch(b: &mut KeeperBatch, c: &Consts) {
    #[cfg(target_arch = "x86_64")]
    if !(c.x.periodic || c.y.periodic || c.r.periodic || c.phi.periodic) && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked above).
        return unsafe {
            if b.n_ball > 0 {
                kernel_avx2::<true>(b, c)
            } else {
                kernel_avx2::<false>(b, c)
            }
        };
    }
    kernel_range(b, c, 0)
}

impl KeeperBatch {
    /// [`ParticleTask::batch_successors`] of the keeper.
    pub(crate) fn successors(&mut self, task: &KeeperTask, ctx: &KeeperCtx, nominal: &Motion, reward: &mut [f64], cell: &mut [u32]) {
        let n = self.x.len();
        self.pc.resize(n, 0);
        self.bc.resize(n, 0);
        self.flags.resize(n, 0);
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
        kernel_dispatch(self, &consts);
        let out = ctx.step + ctx.out;
        let lost = ctx.step + ctx.ball_lost;
        let (inv_base, n_ball) = (ctx.inv_base as u32, ctx.n_ball as u32);
        for j in 0..n {
            let f = self.flags[j];
            let (r, c) = if f & RARE != 0 {
                let prep = KeeperPrep {
                    x: self.x[j],
                    y: self.y[j],
                    theta: self.theta[j],
                    cos_t: self.cos_t[j],
                    sin_t: self.sin_t[j],
                    ball: if self.has_ball[j] { Some((self.bx[j], self.by[j])) } else { None },
                };
                let factors = MotionFactors(std::array::from_fn(|k| self.f[k][j]));
                let l = task.successor(&prep, ctx, &factors.realise(nominal));
                (l.reward, l.cell.map_or(NO_CELL, |c| c as u32))
            } else if f & POSE_OUT != 0 {
                (out, NO_CELL)
            } else {
                let pc = self.pc[j];
                if !task.pose_cell_free(pc as usize) {
                    (out, NO_CELL)
                } else {
                    let unseen = task.unseen_reward(pc as usize) as f64;
                    let inv = inv_base + pc;
                    if f & NO_BALL != 0 {
                        (ctx.step + unseen, inv)
                    } else if f & TOUCHED != 0 {
                        (out, NO_CELL)
                    } else if f & LOST != 0 {
                        (lost + unseen, inv)
                    } else {
                        (ctx.step, pc * n_ball + self.bc[j])
                    }
                }
            };
            reward[j] = r;
            cell[j] = c;
        }
    }
}
