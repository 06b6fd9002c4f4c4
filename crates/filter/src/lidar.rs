//! Monte Carlo localisation with a 2-D lidar on an occupancy-grid map.
//!
//! Two observation models over the same precomputed fields and the same beam subsampling:
//!
//! - [`LidarLikelihood`]: the **likelihood field** (Thrun, Burgard and Fox, *Probabilistic
//!   Robotics*, Table 6.3, as ROS AMCL and nav2 implement it): each used beam's endpoint is
//!   looked up in a field of `z_hit · exp(−d² / 2σ²) + z_rand / max_range` with `d` the distance
//!   to the nearest obstacle (capped at `max_distance`), and the factor is the product over the
//!   beams of that value divided by its best (`z_hit + z_rand / max_range`), so that a perfect
//!   match scores 1 whatever the number of beams.
//! - [`LidarGate`]: **uniform MCL's bounded-error elimination** with a lidar: a beam is
//!   consistent when its endpoint lies within `gate_sigmas` σ of the lidar's hit noise (plus the
//!   field's cell quantisation, √2 cells) of an obstacle; a pose is consistent (factor 1) when
//!   at most `q` of the used beams are not, `q` being the binomial quantile of the sensor's
//!   outlier rate (a *q-relaxed* intersection, Jaulin, "Robust set-membership state
//!   estimation", *Automatica* 2009), otherwise it is eliminated (factor 0).
//!
//! Both skip max-range readings (no return carries no endpoint) and use at most `max_beams`
//! readings, evenly spaced among the valid ones. Scans of the wrong length, with NaN or
//! infinite ranges, or with ranges outside `[0, max_range]` are refused and counted.
//!
//! **Recovery** ([`LidarFilter`] of kind `lidar`): augmented MCL (*Probabilistic Robotics*
//! Table 8.3, AMCL's `recovery_alpha_slow`/`recovery_alpha_fast`): short- and long-term
//! averages of the measurement likelihood, and when the short one falls below the long one,
//! each resampled particle is replaced with probability `1 − w_fast / w_slow`. Two choices
//! of ours:
//!
//! - The averages are taken of the likelihood **per beam** (the scan's mean factor to the
//!   power 1 / beams): the product over 60 beams swings by orders of magnitude from scan to
//!   scan with the number of outlier readings alone, which would trigger injections at random.
//! - The replacements are drawn from the poses **consistent with the scan** ([`LidarGate`]'s
//!   bounded-error set; `reset_tries` uniform free poses tried, then a uniform free pose), as
//!   sensor-resetting localisation does (Lenser and Veloso, 2000; *Probabilistic Robotics*
//!   §8.3.5 discusses both proposals), rather than uniformly: on the shipped map uniform
//!   replacements recovered from a kidnapping in 9 of 20 runs, consistent ones in 19 of 20
//!   (`examples/map_localise.rs`).
//!
//! The kind `lidar-uniform` recovers as the paper's uniform MCL does: when every particle is
//! eliminated it resets from the scan (uniform free poses tried until consistent, then a
//! uniform free pose).
//!
//! **On a map, both kinds** (issue #26; `docs/world.md`, "Recovery and global localisation on
//! a map, revised"; each rule has a switch in [`LidarFilterConfig`]):
//!
//! - *Contact* ([`ContactRule`], [`AtContact`]): a particle whose motion is blocked stops at
//!   the wall (its path checked at cell steps), and the bumper's reading
//!   ([`Localiser::sense_contact`]) drops the particles that disagree with it, unless all do;
//!   a recording's measured odometry counts as a reading "free".
//! - *Global localisation from the scan* ([`GlobalInit`]): a uniform belief is redrawn from
//!   the scan-consistent poses before the scan weighs it.
//! - *Injection only into a contradicted belief* ([`InjectWhen`], kind `lidar`): augmented MCL
//!   replaces particles only when no particle passes the bounded-error gate, and only after
//!   an expansion by emcl2's ±0.1 m / ±0.2 rad failed to make one pass.

use crate::adaptive::KldResampler;
use crate::core::{ParticleFilter, Predict, Rejection, Reweight, Screening, Support, Systematic};
use crate::fastmath::sin_cos;
use crate::odometry::OdometryMotion;
use crate::pose::{Jitter, PoseMotion};
use crate::settings::{ContactRule, FilterParams, GlobalInit, InjectWhen, LidarFilterConfig};
use crate::{FilterStats, Localiser};
use rand::RngExt;
use rtqmdp_world::{Detection, MapWorld, Odometry, Pose, Rng64, Scan, World};
use std::sync::Arc;

/// A field over the map's cells, padded by one cell of `far` on every side: a point's value
/// is that of its cell, points off the map read `far`.
#[derive(Debug, Clone)]
pub struct CellField {
    /// Padded cells along y (`height + 2`).
    stride: usize,
    /// Padded cells along x (`width + 2`).
    nx: usize,
    inv_res: f32,
    origin: [f32; 2],
    values: Vec<f32>,
}

impl CellField {
    fn new(world: &MapWorld, far: f32, value: impl Fn(f64) -> f32) -> Self {
        let g = world.space.grid();
        let (w, h) = (g.width(), g.height());
        let clearance = world.space.clearance();
        let (nx, stride) = (w + 2, h + 2);
        let mut values = vec![far; nx * stride];
        for ix in 0..w {
            for iy in 0..h {
                values[(ix + 1) * stride + iy + 1] = value(clearance[ix * h + iy]);
            }
        }
        let o = g.origin();
        Self {
            stride,
            nx,
            inv_res: (1.0 / g.resolution()) as f32,
            origin: [o[0] as f32, o[1] as f32],
            values,
        }
    }

    /// The padded index of the cell of point `(x, y)` \[m\] (the border for points off the map).
    #[inline(always)]
    fn index(&self, x: f32, y: f32) -> usize {
        let max_x = (self.nx - 1) as f32;
        let max_y = (self.stride - 1) as f32;
        let fx = ((x - self.origin[0]) * self.inv_res + 1.0).clamp(0.0, max_x);
        let fy = ((y - self.origin[1]) * self.inv_res + 1.0).clamp(0.0, max_y);
        fx as usize * self.stride + fy as usize
    }

    /// The value at point `(x, y)` \[m\].
    #[inline(always)]
    pub fn at(&self, x: f32, y: f32) -> f32 {
        let i = self.index(x, y);
        debug_assert!(i < self.values.len());
        // SAFETY: `index` clamps both coordinates into the padded grid.
        unsafe { *self.values.get_unchecked(i) }
    }
}

/// The used beams of the current scan as endpoints in the robot frame \[m\], padded to a
/// multiple of eight with masked-out entries (`m` is 1 for a beam, 0 for padding).
#[derive(Debug, Clone, Default)]
struct Endpoints {
    x: Vec<f32>,
    y: Vec<f32>,
    m: Vec<f32>,
    used: usize,
}

/// Beam subsampling and endpoints shared by both lidar models.
#[derive(Debug, Clone)]
struct BeamSelector {
    max_beams: usize,
    beams: usize,
    max_range: f64,
    /// Beam angles in the robot frame (beam angle + the laser's yaw).
    angles: Vec<f64>,
    offset: [f64; 2],
    valid: Vec<usize>,
    ends: Endpoints,
}

impl BeamSelector {
    fn new(world: &MapWorld, max_beams: usize) -> Self {
        let l = &world.lidar;
        let [ox, oy, ot] = l.config().offset;
        let n = max_beams;
        Self {
            max_beams: n,
            beams: l.beams(),
            max_range: l.max_range(),
            angles: l.angles().iter().map(|a| a + ot).collect(),
            offset: [ox, oy],
            valid: Vec::with_capacity(l.beams()),
            ends: Endpoints {
                x: Vec::with_capacity(n + 8),
                y: Vec::with_capacity(n + 8),
                m: Vec::with_capacity(n + 8),
                used: 0,
            },
        }
    }

    fn screen(&self, scan: &Scan) -> Screening {
        if scan.ranges.len() != self.beams {
            return Screening::Reject(Rejection::OutOfRange);
        }
        if scan.ranges.iter().any(|r| !r.is_finite()) {
            return Screening::Reject(Rejection::NonFinite);
        }
        let max = self.max_range * (1.0 + 1e-9);
        if scan.ranges.iter().any(|&r| !(0.0..=max).contains(&r)) {
            return Screening::Reject(Rejection::OutOfRange);
        }
        if scan.ranges.iter().all(|&r| r >= self.max_range) {
            // no return at all: nothing to weigh
            return Screening::Ignore;
        }
        Screening::Use
    }

    /// Chooses the beams of `scan` (evenly spaced among the readings below max range) and
    /// computes their endpoints in the robot frame.
    fn prepare(&mut self, scan: &Scan) {
        self.valid.clear();
        self.valid.extend(
            scan.ranges
                .iter()
                .enumerate()
                .filter(|(_, r)| r.is_finite() && **r >= 0.0 && **r < self.max_range)
                .map(|(i, _)| i),
        );
        let n = self.valid.len().min(self.max_beams);
        let e = &mut self.ends;
        e.x.clear();
        e.y.clear();
        e.m.clear();
        for k in 0..n {
            let i = self.valid[k * self.valid.len() / n];
            let r = scan.ranges[i];
            let (s, c) = self.angles[i].sin_cos();
            e.x.push((self.offset[0] + r * c) as f32);
            e.y.push((self.offset[1] + r * s) as f32);
            e.m.push(1.0);
        }
        e.used = n;
        while !e.x.len().is_multiple_of(8) {
            e.x.push(0.0);
            e.y.push(0.0);
            e.m.push(0.0);
        }
    }

    fn used(&self) -> usize {
        self.ends.used
    }
}

/// The sum over the used beams of `field` at each endpoint transformed to `pose`.
///
/// Eight lanes: beam `k` is added to lane `k mod 8` and the lanes are summed in order, with
/// the same operations (no fused multiply-add) in the AVX2 kernel and the portable one, so
/// both give the same bits.
#[inline]
fn sum_over_beams(field: &CellField, ends: &Endpoints, pose: &Pose) -> f32 {
    let Some(frame) = frame_of(field, pose) else {
        return field.at(f32::INFINITY, f32::INFINITY) * ends.used as f32;
    };
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 is present; `beam_lanes_avx2` clamps every index into the field.
        return unsafe { beam_lanes_avx2(field, ends, &frame) };
    }
    beam_lanes(field, ends, &frame)
}

/// `finish(sum over the beams)` for every particle, into `out`: [`sum_over_beams`] in one
/// kernel call for the whole batch (the same values).
fn beam_sums(
    field: &CellField,
    ends: &Endpoints,
    particles: &[Pose],
    out: &mut [f64],
    finish: impl Fn(f32) -> f64,
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 is present.
        unsafe { beam_sums_avx2(field, ends, particles, out, finish) };
        return;
    }
    for (o, p) in out.iter_mut().zip(particles) {
        *o = finish(sum_over_beams(field, ends, p));
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn beam_sums_avx2(
    field: &CellField,
    ends: &Endpoints,
    particles: &[Pose],
    out: &mut [f64],
    finish: impl Fn(f32) -> f64,
) {
    let far = field.at(f32::INFINITY, f32::INFINITY) * ends.used as f32;
    for (o, p) in out.iter_mut().zip(particles) {
        let sum = match frame_of(field, p) {
            // SAFETY: AVX2 is present (this function's feature); indices are clamped.
            Some(frame) => unsafe { beam_lanes_avx2(field, ends, &frame) },
            None => far,
        };
        *o = finish(sum);
    }
}

/// The pose in the kernels' terms, or `None` when it is not finite.
#[inline(always)]
fn frame_of(field: &CellField, pose: &Pose) -> Option<BeamFrame> {
    let (sn, cs) = sin_cos(pose.theta);
    let px = (pose.x / 1000.0) as f32 - field.origin[0];
    let py = (pose.y / 1000.0) as f32 - field.origin[1];
    (px.is_finite() && py.is_finite() && sn.is_finite()).then_some(BeamFrame {
        px,
        py,
        cs: cs as f32,
        sn: sn as f32,
    })
}

/// A particle's pose for the beam kernels: position relative to the field's origin \[m\].
struct BeamFrame {
    px: f32,
    py: f32,
    cs: f32,
    sn: f32,
}

#[inline(always)]
fn lane_index(field: &CellField, f: &BeamFrame, ex: f32, ey: f32) -> usize {
    let x = f.px + f.cs * ex - f.sn * ey;
    let y = f.py + f.sn * ex + f.cs * ey;
    let fx = (x * field.inv_res + 1.0)
        .max(0.0)
        .min((field.nx - 1) as f32);
    let fy = (y * field.inv_res + 1.0)
        .max(0.0)
        .min((field.stride - 1) as f32);
    fx as usize * field.stride + fy as usize
}

fn beam_lanes(field: &CellField, ends: &Endpoints, f: &BeamFrame) -> f32 {
    let mut lanes = [0.0f32; 8];
    for (k, ((&ex, &ey), &m)) in ends.x.iter().zip(&ends.y).zip(&ends.m).enumerate() {
        let i = lane_index(field, f, ex, ey);
        debug_assert!(i < field.values.len());
        // SAFETY: `lane_index` clamps both coordinates into the padded grid.
        lanes[k % 8] += unsafe { *field.values.get_unchecked(i) } * m;
    }
    lanes.iter().fold(0.0, |a, &b| a + b)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn beam_lanes_avx2(field: &CellField, ends: &Endpoints, f: &BeamFrame) -> f32 {
    use std::arch::x86_64::*;
    let n = ends.x.len();
    debug_assert!(n.is_multiple_of(8));
    let mut lanes = [0.0f32; 8];
    {
        let (vpx, vpy) = (_mm256_set1_ps(f.px), _mm256_set1_ps(f.py));
        let (vcs, vsn) = (_mm256_set1_ps(f.cs), _mm256_set1_ps(f.sn));
        let vinv = _mm256_set1_ps(field.inv_res);
        let one = _mm256_set1_ps(1.0);
        let zero = _mm256_setzero_ps();
        let max_x = _mm256_set1_ps((field.nx - 1) as f32);
        let max_y = _mm256_set1_ps((field.stride - 1) as f32);
        let stride = _mm256_set1_epi32(field.stride as i32);
        let mut acc = _mm256_setzero_ps();
        let mut k = 0;
        while k < n {
            // SAFETY: k + 8 <= n for the endpoint and mask arrays (padded to eights).
            let (bx, by, bm) = unsafe {
                (
                    _mm256_loadu_ps(ends.x.as_ptr().add(k)),
                    _mm256_loadu_ps(ends.y.as_ptr().add(k)),
                    _mm256_loadu_ps(ends.m.as_ptr().add(k)),
                )
            };
            let x = _mm256_sub_ps(
                _mm256_add_ps(vpx, _mm256_mul_ps(vcs, bx)),
                _mm256_mul_ps(vsn, by),
            );
            let y = _mm256_add_ps(
                _mm256_add_ps(vpy, _mm256_mul_ps(vsn, bx)),
                _mm256_mul_ps(vcs, by),
            );
            // max(v, 0) returns 0 for NaN, then min(.., max) keeps it in the grid
            let fx = _mm256_min_ps(
                _mm256_max_ps(_mm256_add_ps(_mm256_mul_ps(x, vinv), one), zero),
                max_x,
            );
            let fy = _mm256_min_ps(
                _mm256_max_ps(_mm256_add_ps(_mm256_mul_ps(y, vinv), one), zero),
                max_y,
            );
            let idx = _mm256_add_epi32(
                _mm256_mullo_epi32(_mm256_cvttps_epi32(fx), stride),
                _mm256_cvttps_epi32(fy),
            );
            // SAFETY: every index is clamped into the padded grid.
            let v = unsafe { _mm256_i32gather_ps::<4>(field.values.as_ptr(), idx) };
            acc = _mm256_add_ps(acc, _mm256_mul_ps(v, bm));
            k += 8;
        }
        // SAFETY: `lanes` holds eight f32.
        unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), acc) };
    }
    lanes.iter().fold(0.0, |a, &b| a + b)
}

/// The likelihood-field observation model (see the module documentation).
#[derive(Debug, Clone)]
pub struct LidarLikelihood {
    beams: BeamSelector,
    /// ln(p(d) / p(0)) per cell.
    log_ratio: CellField,
}

impl LidarLikelihood {
    /// The model of `world`'s lidar with the lidar localisers' parameters `p`.
    pub fn new(world: &MapWorld, p: &LidarFilterConfig) -> Self {
        let floor = p.z_rand / world.lidar.max_range();
        let best = p.z_hit + floor;
        let value = |d: f64| {
            let d = d.min(p.max_distance);
            ((p.z_hit * (-d * d / (2.0 * p.sigma_hit * p.sigma_hit)).exp() + floor) / best).ln()
                as f32
        };
        Self {
            beams: BeamSelector::new(world, p.max_beams),
            log_ratio: CellField::new(world, value(p.max_distance), value),
        }
    }
    /// Beams used from the last prepared scan.
    pub fn used_beams(&self) -> usize {
        self.beams.used()
    }
    /// ln(likelihood ratio) of a beam ending at `(x, y)` \[m\] (0 on an obstacle cell).
    pub fn log_ratio_at(&self, x: f64, y: f64) -> f64 {
        self.log_ratio.at(x as f32, y as f32) as f64
    }
}

impl Reweight<Pose, Scan> for LidarLikelihood {
    fn screen(&self, o: &Scan) -> Screening {
        self.beams.screen(o)
    }
    fn prepare(&mut self, o: &Scan) {
        self.beams.prepare(o);
    }
    #[inline]
    fn factor(&self, s: &Pose, _o: &Scan) -> f64 {
        // every log ratio is ≤ 0
        crate::fastmath::exp_neg(sum_over_beams(&self.log_ratio, &self.beams.ends, s) as f64)
    }
    fn factors(&self, particles: &[Pose], _o: &Scan, out: &mut [f64]) {
        beam_sums(&self.log_ratio, &self.beams.ends, particles, out, |v| {
            crate::fastmath::exp_neg(v as f64)
        });
    }
    fn sample_consistent<R: rand::Rng + ?Sized, P: Support<Pose>>(
        &self,
        _o: &Scan,
        _support: &P,
        _rng: &mut R,
    ) -> Option<Pose> {
        None
    }
}

/// Uniform MCL's bounded-error model with a lidar (see the module documentation).
#[derive(Debug, Clone)]
pub struct LidarGate {
    beams: BeamSelector,
    /// 1 where an endpoint is beyond the gate from every obstacle, else 0.
    outside: CellField,
    outlier_rate: f64,
    tail: f64,
    tolerated: usize,
    reset_tries: usize,
    /// The gate \[m\].
    gate: f64,
}

/// The smallest `k` with P(Binomial(n, p) > k) ≤ `tail`.
fn binomial_quantile(n: usize, p: f64, tail: f64) -> usize {
    let q = 1.0 - p;
    let mut pmf = q.powi(n as i32);
    let mut cdf = pmf;
    for k in 0..n {
        if 1.0 - cdf <= tail {
            return k;
        }
        pmf *= (n - k) as f64 / (k + 1) as f64 * p / q;
        cdf += pmf;
    }
    n
}

impl LidarGate {
    /// The model of `world`'s lidar: the gate is `gate_sigmas` × the lidar's `sigma_hit` + √2
    /// cells; the outlier rate of a reading below max range is
    /// `(z_short + z_rand) / (z_hit + z_short + z_rand)` of the lidar's mixture.
    pub fn new(world: &MapWorld, p: &LidarFilterConfig) -> Self {
        let l = world.lidar.config();
        let gate = p.gate_sigmas * l.sigma_hit + std::f64::consts::SQRT_2 * world.map.resolution();
        let [hit, short, _max, rand] = world.lidar.weights();
        Self {
            beams: BeamSelector::new(world, p.max_beams),
            outside: CellField::new(world, 1.0, |d| if d > gate { 1.0 } else { 0.0 }),
            outlier_rate: (short + rand) / (hit + short + rand).max(f64::MIN_POSITIVE),
            tail: p.outlier_tail,
            tolerated: 0,
            reset_tries: p.reset_tries,
            gate,
        }
    }
    /// The gate \[m\].
    pub fn gate(&self) -> f64 {
        self.gate
    }
    /// Inconsistent beams tolerated for the last prepared scan.
    pub fn tolerated(&self) -> usize {
        self.tolerated
    }
    /// Beams used from the last prepared scan.
    pub fn used_beams(&self) -> usize {
        self.beams.used()
    }
}

impl Reweight<Pose, Scan> for LidarGate {
    fn screen(&self, o: &Scan) -> Screening {
        self.beams.screen(o)
    }
    fn prepare(&mut self, o: &Scan) {
        self.beams.prepare(o);
        self.tolerated = binomial_quantile(self.beams.used(), self.outlier_rate, self.tail);
    }
    #[inline]
    fn factor(&self, s: &Pose, _o: &Scan) -> f64 {
        let outside = sum_over_beams(&self.outside, &self.beams.ends, s);
        if outside <= self.tolerated as f32 {
            1.0
        } else {
            0.0
        }
    }
    fn factors(&self, particles: &[Pose], _o: &Scan, out: &mut [f64]) {
        let q = self.tolerated as f32;
        beam_sums(&self.outside, &self.beams.ends, particles, out, |v| {
            if v <= q { 1.0 } else { 0.0 }
        });
    }
    fn sample_consistent<R: rand::Rng + ?Sized, P: Support<Pose>>(
        &self,
        o: &Scan,
        support: &P,
        rng: &mut R,
    ) -> Option<Pose> {
        (0..self.reset_tries)
            .map(|_| support.sample_uniform(rng))
            .find(|s| self.factor(s, o) > 0.0)
    }
}

/// Either lidar model.
#[derive(Debug, Clone)]
pub enum LidarModel {
    /// The likelihood field.
    Likelihood(LidarLikelihood),
    /// Bounded-error elimination.
    Gate(LidarGate),
}

impl LidarModel {
    fn used_beams(&self) -> usize {
        match self {
            LidarModel::Likelihood(m) => m.used_beams(),
            LidarModel::Gate(m) => m.used_beams(),
        }
    }
}

impl Reweight<Pose, Scan> for LidarModel {
    fn screen(&self, o: &Scan) -> Screening {
        match self {
            LidarModel::Likelihood(m) => m.screen(o),
            LidarModel::Gate(m) => m.screen(o),
        }
    }
    fn prepare(&mut self, o: &Scan) {
        match self {
            LidarModel::Likelihood(m) => m.prepare(o),
            LidarModel::Gate(m) => m.prepare(o),
        }
    }
    #[inline]
    fn factor(&self, s: &Pose, o: &Scan) -> f64 {
        match self {
            LidarModel::Likelihood(m) => m.factor(s, o),
            LidarModel::Gate(m) => m.factor(s, o),
        }
    }
    fn factors(&self, particles: &[Pose], o: &Scan, out: &mut [f64]) {
        match self {
            LidarModel::Likelihood(m) => m.factors(particles, o, out),
            LidarModel::Gate(m) => m.factors(particles, o, out),
        }
    }
    fn sample_consistent<R: rand::Rng + ?Sized, P: Support<Pose>>(
        &self,
        o: &Scan,
        support: &P,
        rng: &mut R,
    ) -> Option<Pose> {
        match self {
            LidarModel::Likelihood(m) => m.sample_consistent(o, support, rng),
            LidarModel::Gate(m) => m.sample_consistent(o, support, rng),
        }
    }
}

/// The free poses of a map world.
#[derive(Debug, Clone)]
pub struct MapSupport(pub Arc<MapWorld>);

impl Support<Pose> for MapSupport {
    #[inline]
    fn is_valid(&self, s: &Pose) -> bool {
        self.0.is_pose_free(s)
    }
    fn sample_uniform<R: rand::Rng + ?Sized>(&self, rng: &mut R) -> Pose {
        self.0
            .sample_free_pose(rng)
            .unwrap_or(Pose::new(0.0, 0.0, 0.0))
    }
}

/// Bisection steps when looking for the last free point of a blocked particle's path (the
/// simulator's count).
const CONTACT_BISECTION_STEPS: usize = 20;

/// What [`AtContact`] does with a particle whose sampled motion would end where its footprint
/// is not free (a *blocked* particle).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactMode {
    /// It is left where its motion ended, for the filter to drop when that is not free (the
    /// path is not checked: the rule before issue #26).
    Drop,
    /// It moves to the last free point of its straight path and stays there.
    Stop,
}

/// A motion model on a map with a contact rule ([`ContactMode`]): a blocked particle moves to
/// the last free point of the straight path from where it was (bisection on the fraction of
/// the sampled motion, as the simulator's `collision = "stop"` does), or is left for the filter
/// to drop. With `record` it notes which particles were blocked, for [`LidarFilter`] to weigh
/// them against the bumper's reading ([`ContactRule::Sensed`]).
#[derive(Debug, Clone)]
pub struct AtContact<M> {
    /// The motion model.
    pub inner: M,
    /// The map whose free poses bound the motion.
    pub map: Arc<MapWorld>,
    /// The contact rule of the next motion update.
    pub mode: ContactMode,
    /// With `record`, whether each predicted particle's path was blocked, in the order of
    /// the calls (cleared by the caller before a motion update).
    pub contacts: std::cell::RefCell<Vec<bool>>,
    /// Record the contacts.
    pub record: bool,
}

/// Where the straight path from the free pose `from` to `to` first stops being free, as the
/// simulator finds it: the path is checked at steps of at most one map cell (so that no wall is
/// passed through), and the last free point before the first pose that is not free is found
/// by bisection. `None` when the whole path is free.
pub fn contact_on_path(map: &MapWorld, from: &Pose, to: &Pose) -> Option<Pose> {
    first_contact(map, from, to, true)
}

/// Whether the straight path from the free pose `from` to `to` is free at every step of
/// [`contact_on_path`] (the same test, without locating the contact).
pub fn path_is_free(map: &MapWorld, from: &Pose, to: &Pose) -> bool {
    first_contact(map, from, to, false).is_none()
}

/// [`contact_on_path`]; with `locate` false the first pose found not free is returned as it
/// is (no bisection).
fn first_contact(map: &MapWorld, from: &Pose, to: &Pose, locate: bool) -> Option<Pose> {
    // `from` composed with a fraction f of the motion to `to`: the translation is applied in
    // `from`'s frame, so the position moves linearly in f and the heading turns by f·dθ
    let (ex, ey) = (to.x - from.x, to.y - from.y);
    let turn = rtqmdp_world::wrap_angle(to.theta - from.theta);
    let along = |f: f64| Pose {
        x: from.x + f * ex,
        y: from.y + f * ey,
        theta: rtqmdp_world::wrap_angle(from.theta + f * turn),
    };
    // far from every obstacle the whole path is free: no step needs checking
    let reach = ex.hypot(ey) / 1000.0 + map.space.largest_offset() * turn.abs();
    if map
        .space
        .free_margin(from.x / 1000.0, from.y / 1000.0, from.theta)
        >= reach
    {
        return None;
    }
    let cell = map.map.resolution() * 1000.0;
    let steps = ((ex.hypot(ey) / cell).ceil() as usize).clamp(1, 10_000);
    let mut lo = 0.0;
    for i in 1..=steps {
        let hi_f = i as f64 / steps as f64;
        if map.is_pose_free(&along(hi_f)) {
            lo = hi_f;
            continue;
        }
        if !locate {
            return Some(along(hi_f));
        }
        let mut hi = hi_f;
        for _ in 0..CONTACT_BISECTION_STEPS {
            let mid = 0.5 * (lo + hi);
            if map.is_pose_free(&along(mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        return Some(if lo > 0.0 { along(lo) } else { *from });
    }
    None
}

impl<U: ?Sized, M: Predict<Pose, U>> Predict<Pose, U> for AtContact<M> {
    fn screen(&self, u: &U) -> Screening {
        self.inner.screen(u)
    }
    #[inline]
    fn predict<R: rand::Rng + ?Sized>(&self, s: &mut Pose, u: &U, rng: &mut R) {
        let from = *s;
        self.inner.predict(s, u, rng);
        let contact = if self.mode == ContactMode::Drop || !self.map.is_pose_free(&from) {
            None
        } else {
            contact_on_path(&self.map, &from, s)
        };
        if self.record {
            // one flag per call, so that flag i is particle i's
            self.contacts.borrow_mut().push(contact.is_some());
        }
        if let Some(at_wall) = contact {
            *s = at_wall;
        }
    }
}

/// The motion mode of a contact rule (the bumper's reading is applied after the motion).
fn contact_mode(rule: ContactRule) -> ContactMode {
    match rule {
        ContactRule::Drop => ContactMode::Drop,
        ContactRule::Stop | ContactRule::Sensed => ContactMode::Stop,
    }
}

/// After a motion update that recorded one contact flag per particle: keeps the particles
/// whose flag agrees with the bumper's reading `blocked`, unless none does
/// ([`ParticleFilter::keep_only`]).
fn keep_agreeing(filter: &mut LidarParticles, contacts: &[bool], blocked: bool) {
    if contacts.len() == filter.particles().len() {
        filter.keep_only(|i| contacts[i] == blocked);
    }
}

/// The particle filter inside a [`LidarFilter`].
pub type LidarParticles =
    ParticleFilter<Pose, AtContact<PoseMotion>, LidarModel, Systematic, Jitter, MapSupport>;

/// A lidar localiser on a map world: the filter kinds `lidar` (likelihood field, resampling
/// below the ESS threshold, augmented MCL's recovery) and `lidar-uniform` (bounded-error
/// elimination, resampling after any elimination, resets from the scan).
#[derive(Debug, Clone)]
pub struct LidarFilter {
    /// The particle filter. Give it a belief through [`Localiser::set_particles`], which also
    /// tells the filter that its belief is no longer uniform ([`GlobalInit::Scan`]).
    pub filter: LidarParticles,
    /// Proposes poses consistent with the scan: the injected ones (kind `lidar`), the global
    /// localisation's ([`GlobalInit::Scan`]), and the consistency test of
    /// [`InjectWhen::Inconsistent`].
    proposal: LidarGate,
    /// Whether this filter injects (kind `lidar`).
    injects: bool,
    contact: ContactRule,
    global_init: GlobalInit,
    inject_when: InjectWhen,
    reset_tries: usize,
    /// Expansion before injection (\[mm\], \[rad\]).
    expansion: (f64, f64),
    /// The belief is uniform (built so, or reset) and no scan has weighed it yet.
    uniform_belief: bool,
    /// The filter's uniform resets already seen (a reset since makes the belief uniform).
    uniform_resets_seen: u64,
    /// Weights before the last scan (for [`InjectWhen::Inconsistent`]).
    prior_weights: Vec<f64>,
    /// The bumper's reading for the next frame ([`Localiser::sense_contact`]).
    sensed_blocked: Option<bool>,
    /// Expansions before injection.
    expansions: u64,
    alpha_slow: f64,
    alpha_fast: f64,
    w_slow: f64,
    w_fast: f64,
    injections: u64,
    scratch: Vec<Pose>,
    factors: Vec<f64>,
}

impl LidarFilter {
    /// The kind `lidar`: likelihood-field MCL of `n` particles uniform over the free poses of
    /// `map` (the world's motion noise ×`motion_noise_inflation`), resampling below the ESS
    /// threshold, augmented MCL's recovery with poses consistent with the scan.
    pub fn likelihood_field(
        world: &World,
        map: &Arc<MapWorld>,
        params: &FilterParams,
        n: usize,
        rng: &mut Rng64,
    ) -> Self {
        let p = &params.lidar;
        Self::assemble(
            world,
            map,
            params,
            LidarModel::Likelihood(LidarLikelihood::new(map, p)),
            p.ess_threshold,
            p.alpha_slow,
            true,
            n,
            rng,
        )
    }

    /// The kind `lidar-uniform`: uniform MCL of `n` particles uniform over the free poses of
    /// `map` (the world's motion noise ×`motion_noise_inflation`), bounded-error elimination,
    /// resampling after any elimination, resets from the scan.
    pub fn uniform_gate(
        world: &World,
        map: &Arc<MapWorld>,
        params: &FilterParams,
        n: usize,
        rng: &mut Rng64,
    ) -> Self {
        let gate = LidarModel::Gate(LidarGate::new(map, &params.lidar));
        Self::assemble(world, map, params, gate, 1.0, 0.0, false, n, rng)
    }

    #[allow(clippy::too_many_arguments)]
    fn assemble(
        world: &World,
        map: &Arc<MapWorld>,
        params: &FilterParams,
        model: LidarModel,
        threshold: f64,
        alpha_slow: f64,
        injects: bool,
        n: usize,
        rng: &mut Rng64,
    ) -> Self {
        let p = &params.lidar;
        let m = &map.map;
        let diagonal =
            (m.width() as f64 * m.resolution()).hypot(m.height() as f64 * m.resolution());
        let motion = PoseMotion {
            noise: world.noise,
            inflation: params.motion_noise_inflation,
            max_step: diagonal * 1000.0,
        };
        let filter = ParticleFilter::new(
            n,
            AtContact {
                inner: motion,
                map: map.clone(),
                mode: ContactMode::Stop,
                contacts: std::cell::RefCell::new(Vec::with_capacity(n)),
                record: false,
            },
            model,
            Systematic { threshold },
            Jitter::fixed(p.jitter_xy * 1000.0, p.jitter_theta, true),
            MapSupport(map.clone()),
            rng,
        );
        let uniform_resets_seen = filter.stats().uniform_resets;
        Self {
            filter,
            proposal: LidarGate::new(map, p),
            injects,
            contact: p.contact,
            global_init: p.global_init,
            inject_when: p.inject_when,
            reset_tries: p.reset_tries,
            expansion: (p.expansion_xy * 1000.0, p.expansion_theta),
            uniform_belief: true,
            uniform_resets_seen,
            prior_weights: Vec::with_capacity(n),
            sensed_blocked: None,
            expansions: 0,
            alpha_slow,
            alpha_fast: p.alpha_fast,
            w_slow: 0.0,
            w_fast: 0.0,
            injections: 0,
            scratch: Vec::with_capacity(n),
            factors: Vec::with_capacity(n),
        }
    }
    /// The short- and long-term averages of the per-beam likelihood (0 before the first scan
    /// and after each injection).
    pub fn averages(&self) -> (f64, f64) {
        (self.w_fast, self.w_slow)
    }
    /// Resamplings that injected uniform poses.
    pub fn injections(&self) -> u64 {
        self.injections
    }

    /// The motion update of a recording: every particle moved by the motion from odometry
    /// pose `prev` to `now` (mm, rad, in the odometry frame) under the odometry motion model
    /// ([`OdometryMotion`]: *Probabilistic Robotics* Table 5.6 as nav2 samples it), instead of
    /// the simulator's action model that [`Localiser::update_frame`] uses; particles leaving
    /// the free space are dropped as there. Counts no update (the caller's replay does, with
    /// [`ParticleFilter::count_update`]). Returns whether the step was used (not refused as
    /// NaN or infinite). Allocates nothing.
    pub fn predict_odometry(
        &mut self,
        motion: &OdometryMotion,
        prev: &Pose,
        now: &Pose,
        rng: &mut Rng64,
    ) -> bool {
        let step = motion.step(prev, now);
        // a recording's odometry is measured: with `Sensed` it says the robot moved freely
        let sensed = self.contact == ContactRule::Sensed;
        let mut contacts = std::mem::take(&mut *self.filter.motion.contacts.borrow_mut());
        contacts.clear();
        let motion = AtContact {
            inner: *motion,
            map: self.filter.motion.map.clone(),
            mode: contact_mode(self.contact),
            contacts: std::cell::RefCell::new(contacts),
            record: sensed,
        };
        let used = self.filter.predict_with(&motion, &step, rng);
        let contacts = motion.contacts.into_inner();
        if sensed && used {
            keep_agreeing(&mut self.filter, &contacts, false);
        }
        *self.filter.motion.contacts.borrow_mut() = contacts;
        used
    }

    /// Resamples now by KLD-sampling ([`KldResampler`]): the particle count becomes Fox's
    /// bound for the bins the drawn particles occupy, within `[min_particles, max_particles]`,
    /// and the duplicates are jittered as after any resampling. The buffers are reserved to
    /// `max_particles` (once), so later calls allocate nothing. Returns whether it resampled
    /// (false when no weight is positive). The fixed-count path of
    /// [`Localiser::update_frame`] is not changed by this: a replay that opts in calls this
    /// instead of the filter's own resampling (whose rule would resample back to N).
    pub fn resample_adaptive(&mut self, kld: &mut KldResampler, rng: &mut Rng64) -> bool {
        let max = kld.params().max_particles;
        self.filter.reserve(max);
        self.factors.reserve(max.saturating_sub(self.factors.len()));
        self.scratch.reserve(max.saturating_sub(self.scratch.len()));
        self.filter
            .resample_with(rng, |p, w, out, rng| kld.resample(p, w, out, rng))
    }

    /// One scan of a recording after its motion update ([`predict_odometry`](Self::predict_odometry)):
    /// the scan weighs the particles, then the kind's recovery and resampling as in
    /// [`Localiser::update_frame`], except that with `kld` every update resamples by
    /// KLD-sampling ([`resample_adaptive`](Self::resample_adaptive): AMCL's
    /// `resample_interval` = 1 and adaptive count) instead of the kind's fixed-N rule. Counts
    /// one update.
    pub fn update_scan(&mut self, scan: &Scan, kld: Option<&mut KldResampler>, rng: &mut Rng64) {
        self.filter.count_update();
        self.weigh_and_resample(Some(scan), kld, rng);
    }

    /// The scan's weights, the recovery's injection and the resampling (fixed N without
    /// `kld`, KLD-sampling with it) — the common part of [`Localiser::update_frame`] and
    /// [`update_scan`](Self::update_scan).
    fn weigh_and_resample(
        &mut self,
        scan: Option<&Scan>,
        mut kld: Option<&mut KldResampler>,
        rng: &mut Rng64,
    ) {
        let gated = self.injects && self.inject_when == InjectWhen::Inconsistent;
        // the predicted belief's consistent share, when the expansion test already measured it
        let mut share = None;
        if let Some(scan) = scan {
            self.global_from_scan(scan, rng);
            if gated {
                self.prior_weights.clear();
                self.prior_weights.extend_from_slice(self.filter.weights());
                share = self.expand_if_inconsistent(scan, rng);
            }
        }
        let f = &mut self.filter;
        let resets = f.stats().resets;
        let mut inject = 0.0;
        if let Some(scan) = scan
            && f.observe_parallel(scan, &mut self.factors, rng)
            && self.alpha_slow > 0.0
        {
            let n = f.measurement.used_beams().max(1) as f64;
            let mean = f.last_likelihood();
            if mean > 0.0 && mean.is_finite() {
                let w = (mean.ln() / n).exp();
                if self.w_slow == 0.0 {
                    self.w_slow = w;
                    self.w_fast = w;
                } else {
                    self.w_slow += self.alpha_slow * (w - self.w_slow);
                    self.w_fast += self.alpha_fast * (w - self.w_fast);
                }
                inject = (1.0 - self.w_fast / self.w_slow).max(0.0);
            }
        }
        if self.filter.stats().resets != resets {
            share = None; // the scan reset the particles: measure them anew
        }
        if inject > 0.0
            && gated
            && let Some(scan) = scan
            && share.unwrap_or_else(|| self.consistent_share(scan)) > 0.0
        {
            inject = 0.0;
        }
        if inject > 0.0 {
            match kld.as_deref_mut() {
                None => self.filter.resample_now(rng),
                Some(k) => {
                    self.resample_adaptive(k, rng);
                }
            }
            let f = &mut self.filter;
            self.injections += 1;
            // The injected poses: each resampled particle is replaced with probability
            // `inject` by a pose consistent with the scan (sensor resetting), or a uniform
            // free pose when `reset_tries` draws find none.
            if let (true, Some(scan)) = (self.injects, scan) {
                let gate = &mut self.proposal;
                gate.prepare(scan);
                let mut replaced = std::mem::take(&mut self.scratch);
                replaced.clear();
                replaced.extend_from_slice(f.particles());
                for p in replaced.iter_mut() {
                    if rng.random::<f64>() < inject {
                        *p = gate
                            .sample_consistent(scan, &f.support, rng)
                            .unwrap_or_else(|| f.support.sample_uniform(rng));
                    }
                }
                f.set_particles(&replaced, rng);
                self.scratch = replaced;
            }
        } else {
            match kld {
                None => {
                    self.filter.resample(rng);
                }
                Some(k) => {
                    self.resample_adaptive(k, rng);
                }
            }
        }
    }
}

impl LidarFilter {
    /// [`GlobalInit::Scan`]: while the belief is uniform (built so, reset by
    /// [`Localiser::reset_uniform`], or reset because every particle left the free poses), the
    /// particles are redrawn from the free poses consistent with `scan` before it weighs them:
    /// up to `reset_tries × N` uniform free poses tested by the bounded-error gate, the N
    /// drawn with repetition from those that pass; nothing changes when none does. A scan the
    /// gate refuses leaves the belief uniform for the next one.
    fn global_from_scan(&mut self, scan: &Scan, rng: &mut Rng64) {
        let resets = self.filter.stats().uniform_resets;
        if resets != self.uniform_resets_seen {
            self.uniform_resets_seen = resets;
            self.uniform_belief = true;
        }
        if !self.uniform_belief {
            return;
        }
        if self.global_init != GlobalInit::Scan {
            self.uniform_belief = false;
            return;
        }
        if self.proposal.screen(scan) != Screening::Use {
            return;
        }
        self.uniform_belief = false;
        let gate = &mut self.proposal;
        gate.prepare(scan);
        let n = self.filter.particles().len().max(1);
        let mut found = std::mem::take(&mut self.scratch);
        found.clear();
        let support = &self.filter.support;
        for _ in 0..self.reset_tries.saturating_mul(n) {
            if found.len() == n {
                break;
            }
            let s = support.sample_uniform(rng);
            if gate.factor(&s, scan) > 0.0 {
                found.push(s);
            }
        }
        let k = found.len();
        if k > 0 {
            for _ in k..n {
                let i = rng.random_range(0..k);
                found.push(found[i]);
            }
            self.filter.set_particles(&found, rng);
        }
        self.scratch = found;
    }

    /// Expansion resetting before any injection: when no particle is consistent with `scan`
    /// (and the scan is usable), every particle is displaced by a length uniform in
    /// ±`expansion.0` in a uniform direction and a turn uniform in ±`expansion.1`, kept only
    /// where it lands free (else it stays), and `prior_weights` follow the kept weights. The
    /// scan then weighs the expanded cloud. Returns the consistent share when it measured it
    /// and left the cloud as it was (`None` when it did not measure, or expanded). Allocates
    /// nothing once the buffers have grown.
    fn expand_if_inconsistent(&mut self, scan: &Scan, rng: &mut Rng64) -> Option<f64> {
        let (xy, th) = self.expansion;
        if (xy <= 0.0 && th <= 0.0) || self.proposal.screen(scan) != Screening::Use {
            return None;
        }
        let share = self.consistent_share(scan);
        if share > 0.0 {
            return Some(share);
        }
        let mut moved = std::mem::take(&mut self.scratch);
        moved.clear();
        moved.extend_from_slice(self.filter.particles());
        let support = &self.filter.support;
        for p in moved.iter_mut() {
            let r = rng.random_range(-xy..=xy);
            let dir = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let q = Pose::new(
                p.x + r * dir.cos(),
                p.y + r * dir.sin(),
                rtqmdp_world::wrap_angle(p.theta + rng.random_range(-th..=th)),
            );
            if support.is_valid(&q) {
                *p = q;
            }
        }
        let weights = std::mem::take(&mut self.prior_weights);
        self.filter.set_weighted_particles(&moved, &weights, rng);
        self.prior_weights = weights;
        self.prior_weights.clear();
        self.prior_weights.extend_from_slice(self.filter.weights());
        self.expansions += 1;
        self.scratch = moved;
        None
    }

    /// Expansions before injection so far (a belief no particle of which passed the gate,
    /// displaced by the expansion radii before the scan weighed it).
    pub fn expansions(&self) -> u64 {
        self.expansions
    }

    /// The share of the weight before the last scan (`prior_weights`) on particles the
    /// bounded-error gate finds consistent with `scan`; 0 when the particle set changed size
    /// since (a reset), so that a changed belief counts as contradicted.
    fn consistent_share(&mut self, scan: &Scan) -> f64 {
        let particles = self.filter.particles();
        if particles.len() != self.prior_weights.len() {
            return 0.0;
        }
        self.proposal.prepare(scan);
        // the gate's batch kernel (one thread: waking the pool costs more than the sums)
        let consistent = &mut self.factors;
        consistent.clear();
        consistent.resize(particles.len(), 0.0);
        self.proposal.factors(particles, scan, consistent);
        consistent
            .iter()
            .zip(&self.prior_weights)
            .filter(|(c, _)| **c > 0.0)
            .map(|(_, w)| w)
            .sum()
    }
}

impl Localiser for LidarFilter {
    fn update(&mut self, odometry: Option<&Odometry>, detections: &[Detection], rng: &mut Rng64) {
        self.update_frame(odometry, detections, None, rng)
    }
    fn update_frame(
        &mut self,
        odometry: Option<&Odometry>,
        _detections: &[Detection],
        scan: Option<&Scan>,
        rng: &mut Rng64,
    ) {
        let sensed = self.sensed_blocked.take();
        let f = &mut self.filter;
        f.count_update();
        if let Some(u) = odometry {
            f.motion.mode = contact_mode(self.contact);
            let reading = sensed.filter(|_| self.contact == ContactRule::Sensed);
            f.motion.record = reading.is_some();
            f.motion.contacts.borrow_mut().clear();
            let used = f.predict(u, rng);
            if let (Some(blocked), true) = (reading, used) {
                // the particles that agree with the bumper, unless none does
                let contacts = std::mem::take(&mut *f.motion.contacts.borrow_mut());
                keep_agreeing(f, &contacts, blocked);
                *f.motion.contacts.borrow_mut() = contacts;
            }
            f.motion.record = false;
        }
        self.weigh_and_resample(scan, None, rng);
    }
    fn particles(&self) -> &[Pose] {
        self.filter.particles()
    }
    fn weights(&self) -> &[f64] {
        self.filter.weights()
    }
    fn set_particles(&mut self, poses: &[Pose], rng: &mut Rng64) -> usize {
        let kept = self.filter.set_particles(poses, rng);
        // a set of given poses is a belief, unless none was valid and the set went uniform
        self.uniform_belief = kept == 0;
        self.uniform_resets_seen = self.filter.stats().uniform_resets;
        kept
    }
    fn sense_contact(&mut self, blocked: bool) {
        self.sensed_blocked = Some(blocked);
    }
    fn reset_uniform(&mut self, rng: &mut Rng64) {
        self.filter.reset_uniform(rng);
        self.uniform_belief = true;
        self.w_slow = 0.0;
        self.w_fast = 0.0;
    }
    fn stats(&self) -> FilterStats {
        self.filter.stats()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rtqmdp_world::{Occupancy, OccupancyMap};

    /// A 60 × 40 map at 0.1 m with one occupied column at ix = 10 (x ∈ [1.0, 1.1)).
    fn wall_world() -> MapWorld {
        let map = OccupancyMap::from_fn(60, 40, 0.1, [0.0, 0.0], |ix, _| {
            if ix == 10 {
                Occupancy::Occupied
            } else {
                Occupancy::Free
            }
        });
        let obstacle = |o: Occupancy| o == Occupancy::Occupied;
        let space = rtqmdp_map::FreeSpaceMap::new(&map, obstacle, vec![(0.0, 0.2)]);
        let lidar = rtqmdp_map::LidarConfig::default().check("lidar").unwrap();
        MapWorld::new(map, space, lidar)
    }

    #[test]
    fn the_likelihood_field_holds_the_model_at_known_distances() {
        let w = wall_world();
        let p = &LidarFilterConfig::default();
        let m = LidarLikelihood::new(&w, p);
        let floor = p.z_rand / w.lidar.max_range();
        let expect = |d: f64| {
            let d = d.min(p.max_distance);
            ((p.z_hit * (-d * d / (2.0 * p.sigma_hit * p.sigma_hit)).exp() + floor)
                / (p.z_hit + floor))
                .ln()
        };
        // cell centres k cells right of the wall's centre (x = 1.05): distance k · 0.1 m
        for k in 0..30 {
            let x = 1.05 + k as f64 * 0.1;
            let got = m.log_ratio_at(x, 2.0);
            let want = expect(k as f64 * 0.1);
            assert!((got - want).abs() < 1e-5, "k = {k}: {got} vs {want}");
        }
        assert_eq!(m.log_ratio_at(1.05, 2.0), 0.0);
        // off the map: the value at max_distance
        assert!((m.log_ratio_at(-5.0, 2.0) - expect(p.max_distance)).abs() < 1e-5);
        assert!((m.log_ratio_at(2.0, 99.0) - expect(p.max_distance)).abs() < 1e-5);
    }

    #[test]
    fn the_avx2_and_portable_kernels_agree_bit_for_bit() {
        let w = wall_world();
        let mut m = LidarLikelihood::new(&w, &LidarFilterConfig::default());
        let n = w.lidar.beams();
        let ranges: Vec<f64> = (0..n).map(|k| 0.3 + (k % 37) as f64 * 0.11).collect();
        m.prepare(&Scan { ranges });
        assert_eq!(m.used_beams(), 60);
        for i in 0..500 {
            let a = i as f64 * 0.37;
            let pose = Pose::new(
                500.0 + (i % 40) as f64 * 110.0,
                300.0 + (i % 30) as f64 * 100.0,
                a,
            );
            let (sn, cs) = sin_cos(pose.theta);
            let f = BeamFrame {
                px: (pose.x / 1000.0) as f32 - m.log_ratio.origin[0],
                py: (pose.y / 1000.0) as f32 - m.log_ratio.origin[1],
                cs: cs as f32,
                sn: sn as f32,
            };
            let portable = beam_lanes(&m.log_ratio, &m.beams.ends, &f);
            assert_eq!(sum_over_beams(&m.log_ratio, &m.beams.ends, &pose), portable);
            let mut batch = [0.0];
            m.factors(std::slice::from_ref(&pose), &Scan::default(), &mut batch);
            assert_eq!(batch[0], m.factor(&pose, &Scan::default()));
            assert_eq!(batch[0], crate::fastmath::exp_neg(portable as f64));
        }
    }

    #[test]
    fn the_gate_tolerates_the_binomial_outlier_count() {
        let w = wall_world();
        let mut g = LidarGate::new(&w, &LidarFilterConfig::default());
        // a robot at x = 2.05 facing −x (θ = π): the wall's near face is at x = 1.1
        let lidar = &w.lidar;
        let mut ranges: Vec<f64> = lidar
            .angles()
            .iter()
            .map(|a| {
                let c = (std::f64::consts::PI + a).cos();
                if c < -0.5 {
                    (1.1 - 2.05) / c
                } else {
                    lidar.max_range()
                }
            })
            .collect();
        let truth = Pose::new(2050.0, 2000.0, std::f64::consts::PI);
        g.prepare(&Scan {
            ranges: ranges.clone(),
        });
        let used = g.used_beams();
        assert!(used > 10);
        assert_eq!(g.factor(&truth, &Scan::default()), 1.0);
        // a pose 0.5 m off is inconsistent
        assert_eq!(
            g.factor(
                &Pose::new(2550.0, 2000.0, std::f64::consts::PI),
                &Scan::default()
            ),
            0.0
        );
        // spoil exactly `tolerated` of the used readings: still consistent; one more: not
        let q = g.tolerated();
        assert!(q >= 1 && q < used, "{q} of {used}");
        let valid: Vec<usize> = (0..ranges.len())
            .filter(|&i| ranges[i] < lidar.max_range())
            .collect();
        let used_idx: Vec<usize> = (0..used).map(|k| valid[k * valid.len() / used]).collect();
        for &i in &used_idx[..q] {
            ranges[i] *= 0.5;
        }
        g.prepare(&Scan {
            ranges: ranges.clone(),
        });
        assert_eq!(g.factor(&truth, &Scan::default()), 1.0);
        ranges[used_idx[q]] *= 0.5;
        g.prepare(&Scan { ranges });
        assert_eq!(g.factor(&truth, &Scan::default()), 0.0);
    }

    #[test]
    fn binomial_quantiles() {
        assert_eq!(binomial_quantile(10, 0.0, 1e-3), 0);
        assert_eq!(binomial_quantile(10, 1.0 - 1e-12, 1e-3), 10);
        // n = 60, p = 0.072: P(X > 12) ≈ 6e-4 ≤ 1e-3 < P(X > 11) ≈ 2e-3
        let q = binomial_quantile(60, 0.072, 1e-3);
        assert!((11..=13).contains(&q), "{q}");
    }
}
