//! Monte Carlo localisation parts for robot poses on the keeper field.
//!
//! [`PoseMotion`] (predict), [`LandmarkGate`] (uniform MCL: eliminate inconsistent particles),
//! [`LandmarkGaussian`] (standard MCL: Gaussian likelihood), [`Systematic`] resampling,
//! [`Jitter`] (postprocess) and [`FreeSpace`] (support). [`uniform_mcl`] and [`standard_mcl`] assemble them
//! from a [`World`].

use crate::core::{
    ParticleFilter, Postprocess, Predict, Rejection, Reweight, Screening, Support, Systematic,
};
use crate::fastmath::{normals, sin_cos};
use crate::settings::{FilterParams, JitterParams};
use rand::RngExt;
use rtqmdp_world::{
    Detection, Field, Motion, MotionNoise, Odometry, Pose, Target, World, wrap_angle,
};
use std::f64::consts::PI;

/// The filter's motion model: the world's [`MotionNoise`] with σ multiplied by `inflation`,
/// spread over sub-steps.
///
/// Odometry is screened first: NaN/infinite numbers, a fraction outside (0, 1], a turn beyond
/// ±π or a displacement longer than `max_step` are refused (the particles do not move).
///
/// For a sub-step covering fraction `f` of an action, the multiplicative σ is
/// `inflation·scale_sigma/√f` and the additive σ is `inflation·add_sigma·√f`: independent
/// sub-steps then add up to the variance of one whole action. A zero delta does nothing
/// (standing still is noise-free). The Gaussian draws come from a 4096-quantile table
/// (unit variance, tails cut at ±3.7σ), five per random `u64`, for speed.
#[derive(Debug, Clone, Copy)]
pub struct PoseMotion {
    /// The world's motion noise.
    pub noise: MotionNoise,
    /// Factor on every σ (1 = the true model).
    pub inflation: f64,
    /// Longest displacement one odometry reading may report \[mm\] ([`uniform_mcl`], [`standard_mcl`]: the
    /// field's diagonal, goals included).
    pub max_step: f64,
}

impl Predict<Pose, Odometry> for PoseMotion {
    fn screen(&self, u: &Odometry) -> Screening {
        let m = &u.delta;
        if !(m.dx.is_finite() && m.dy.is_finite() && m.dtheta.is_finite() && u.fraction.is_finite())
        {
            return Screening::Reject(Rejection::NonFinite);
        }
        if !(u.fraction > 0.0 && u.fraction <= 1.0)
            || m.dtheta.abs() > PI
            || m.dx.hypot(m.dy) > self.max_step
        {
            return Screening::Reject(Rejection::OutOfRange);
        }
        Screening::Use
    }
    #[inline]
    fn predict<R: rand::Rng + ?Sized>(&self, s: &mut Pose, u: &Odometry, rng: &mut R) {
        let m = &u.delta;
        if m.is_zero() {
            return;
        }
        let f = u.fraction.clamp(1e-6, 1.0);
        let sf = f.sqrt();
        let k = self.inflation;
        let scale = k * self.noise.scale_sigma / sf;
        let axy = k * self.noise.add_sigma_xy * sf;
        let at = k * self.noise.add_sigma_theta * sf;
        let mut n = normals(rng);
        let dx = if m.dx != 0.0 {
            m.dx * (1.0 + scale * n.next())
        } else {
            0.0
        } + axy * n.next();
        let dy = if m.dy != 0.0 {
            m.dy * (1.0 + scale * n.next())
        } else {
            0.0
        } + axy * n.next();
        let dt = if m.dtheta != 0.0 {
            m.dtheta * (1.0 + scale * n.next())
        } else {
            0.0
        } + at * n.next();
        let (sn, cs) = sin_cos(s.theta);
        *s = s.compose_with(&Motion::new(dx, dy, dt), cs, sn);
    }
}

/// Landmark positions and the detection noise shared by both observation models.
#[derive(Debug, Clone)]
pub struct LandmarkSensor {
    /// Landmark positions \[mm\], indexed like [`World::landmarks`].
    pub landmarks: Vec<(f64, f64)>,
    /// σ of the bearing \[rad\].
    pub bearing_sigma: f64,
    /// σ of the distance as a fraction of the (predicted, i.e. true) distance.
    pub distance_sigma_ratio: f64,
    /// Longest distance a detection may report \[mm\]; beyond it the detection is refused as
    /// out of range ([`from_world`](Self::from_world): the camera's far range plus the gate,
    /// `far_range · (1 + gate_sigmas · distance_sigma_ratio)`).
    pub max_distance: f64,
}

impl LandmarkSensor {
    /// From the world's landmarks and camera, gated at `gate_sigmas` (the filter's
    /// `filter.gate_sigmas`).
    pub fn from_world(world: &World, gate_sigmas: f64) -> Self {
        LandmarkSensor {
            landmarks: world.landmarks.iter().map(|l| (l.x, l.y)).collect(),
            bearing_sigma: world.camera.bearing_sigma,
            distance_sigma_ratio: world.camera.distance_sigma_ratio,
            max_distance: world.camera.far_range
                * (1.0 + gate_sigmas * world.camera.distance_sigma_ratio),
        }
    }

    /// Screens a detection: a landmark detection with finite numbers, a distance in
    /// `(0, max_distance]`, a bearing in `[-π, π]` and a known index is used; the ball is not
    /// the pose filter's ([`Screening::Ignore`]); anything else is rejected with its reason.
    pub fn screen(&self, o: &Detection) -> Screening {
        if !(o.bearing.is_finite() && o.distance.is_finite()) {
            return Screening::Reject(Rejection::NonFinite);
        }
        if !(o.distance > 0.0 && o.distance <= self.max_distance && o.bearing.abs() <= PI) {
            return Screening::Reject(Rejection::OutOfRange);
        }
        match o.target {
            Target::Ball => Screening::Ignore,
            Target::Landmark(i) if i < self.landmarks.len() => Screening::Use,
            Target::Landmark(_) => Screening::Reject(Rejection::UnknownTarget),
        }
    }

    /// The landmark position of a detection with finite numbers and a known index. The
    /// filter has already [`screen`](Self::screen)ed every detection it passes on, so the
    /// per-particle factors only guard against direct calls.
    #[inline]
    fn landmark_of(&self, o: &Detection) -> Option<(f64, f64)> {
        match o.target {
            Target::Landmark(i) if o.bearing.is_finite() && o.distance.is_finite() => {
                self.landmarks.get(i).copied()
            }
            _ => None,
        }
    }

    /// Normalised errors `(z_bearing, z_distance)` and the predicted distance of a detection for a particle at `s`.
    #[inline]
    fn z(&self, s: &Pose, lm: (f64, f64), o: &Detection) -> (f64, f64, f64) {
        let (ex, ey) = (lm.0 - s.x, lm.1 - s.y);
        let d = (ex * ex + ey * ey).sqrt().max(1.0);
        let b = crate::fastmath::atan2(ey, ex) - s.theta;
        let zb = wrap_angle(o.bearing - b) / self.bearing_sigma;
        let zd = (o.distance - d) / (self.distance_sigma_ratio * d);
        (zb, zd, d)
    }

    /// A pose uniformly distributed over the poses whose predicted bearing and distance lie
    /// within `gate` σ of the detection (free or not; the caller checks), or `None` when the
    /// gate admits no distance.
    fn sample_gated<R: rand::Rng + ?Sized>(
        &self,
        lm: (f64, f64),
        o: &Detection,
        gate: f64,
        rng: &mut R,
    ) -> Option<Pose> {
        // |d_obs − d| ≤ g·ρ·d  ⇔  d_obs/(1+gρ) ≤ d ≤ d_obs/(1−gρ)
        let gr = gate * self.distance_sigma_ratio;
        let dmin = (o.distance / (1.0 + gr)).max(0.0);
        let dmax = if gr < 1.0 {
            o.distance / (1.0 - gr)
        } else {
            o.distance.max(0.0) * 10.0 + 1.0
        };
        if !(dmax > dmin && dmax.is_finite()) {
            return None;
        }
        // area-uniform in the annulus
        let u: f64 = rng.random();
        let d = (dmin * dmin + u * (dmax * dmax - dmin * dmin)).sqrt();
        let alpha = rng.random_range(-PI..PI);
        let (sa, ca) = sin_cos(alpha);
        let (x, y) = (lm.0 + d * ca, lm.1 + d * sa);
        let bg = (gate * self.bearing_sigma).min(PI);
        let beta = o.bearing + rng.random_range(-bg..=bg);
        // the landmark is at field angle alpha + π from the particle
        Some(Pose::new(x, y, alpha + PI - beta))
    }
}

/// Uniform MCL's observation model: a particle is consistent with a detection when its
/// predicted bearing is within ±`gate`·σ and its predicted distance within ±`gate`·σ of the
/// detection (σ of the distance = ratio × predicted distance). Factor 1 or 0.
#[derive(Debug, Clone)]
pub struct LandmarkGate {
    sensor: LandmarkSensor,
    gate: f64,
    reset_tries: usize,
    /// `tan(gate · σ_b)`, cached.
    tan_gate: f64,
}

impl LandmarkGate {
    /// A gate of `gate` σ (3 in the spec) on `sensor`'s noise; `reset_tries` tries per reset
    /// particle before the filter falls back to a uniform pose.
    pub fn new(sensor: LandmarkSensor, gate: f64, reset_tries: usize) -> Self {
        let tan_gate = (gate * sensor.bearing_sigma).tan();
        LandmarkGate {
            sensor,
            gate,
            reset_tries,
            tan_gate,
        }
    }
    /// Landmarks and noise.
    pub fn sensor(&self) -> &LandmarkSensor {
        &self.sensor
    }
    /// Gate half-width in σ.
    pub fn gate(&self) -> f64 {
        self.gate
    }
}

/// Standard MCL's observation model: Gaussian likelihood in bearing and distance,
/// `exp(−(z_b² + z_d²)/2) · d_obs/d` (the last factor is the distance σ's normalisation).
#[derive(Debug, Clone)]
pub struct LandmarkGaussian {
    /// Landmarks and noise.
    pub sensor: LandmarkSensor,
    /// Gate (in σ) of the region reset particles are drawn from.
    pub reset_gate: f64,
    /// Tries per reset particle.
    pub reset_tries: usize,
}

fn sample_free<R: rand::Rng + ?Sized, P: Support<Pose>>(
    sensor: &LandmarkSensor,
    o: &Detection,
    gate: f64,
    tries: usize,
    support: &P,
    rng: &mut R,
) -> Option<Pose> {
    let lm = sensor.landmark_of(o)?;
    for _ in 0..tries {
        let p = sensor.sample_gated(lm, o, gate, rng)?;
        if support.is_valid(&p) {
            return Some(p);
        }
    }
    None
}

impl Reweight<Pose, Detection> for LandmarkGate {
    fn screen(&self, o: &Detection) -> Screening {
        self.sensor.screen(o)
    }
    #[inline]
    fn factor(&self, s: &Pose, o: &Detection) -> f64 {
        let Some(lm) = self.sensor.landmark_of(o) else {
            return 1.0;
        };
        // distance first, without sqrt or division: |d_obs − d| ≤ g·ρ·d ⇔
        // d_obs ≤ (1+gρ)·d and (1−gρ)·d ≤ d_obs (the predicted distance is clamped to ≥ 1 mm)
        let (ex, ey) = (lm.0 - s.x, lm.1 - s.y);
        let d2 = (ex * ex + ey * ey).max(1.0);
        let gr = self.gate * self.sensor.distance_sigma_ratio;
        let (lo, hi) = (1.0 - gr, 1.0 + gr);
        let dobs = o.distance;
        let far_ok = dobs <= 0.0 || dobs * dobs <= hi * hi * d2;
        let near_ok = if lo > 0.0 {
            dobs >= 0.0 && lo * lo * d2 <= dobs * dobs
        } else {
            dobs >= lo * d2.sqrt()
        };
        if !(far_ok && near_ok) {
            return 0.0;
        }
        // bearing: the angle between e and the detection's field-frame direction θ + b_obs is at
        // most g·σ_b (< 90°) ⇔ dot > 0 and |cross| ≤ tan(g·σ_b)·dot
        let gb = self.gate * self.sensor.bearing_sigma;
        if gb >= std::f64::consts::FRAC_PI_2 {
            let b = crate::fastmath::atan2(ey, ex) - s.theta;
            return if wrap_angle(o.bearing - b).abs() <= gb {
                1.0
            } else {
                0.0
            };
        }
        let (su, cu) = sin_cos(s.theta + o.bearing);
        let dot = cu * ex + su * ey;
        let cross = cu * ey - su * ex;
        if dot > 0.0 && cross.abs() <= self.tan_gate * dot {
            1.0
        } else {
            0.0
        }
    }
    fn sample_consistent<R: rand::Rng + ?Sized, P: Support<Pose>>(
        &self,
        o: &Detection,
        support: &P,
        rng: &mut R,
    ) -> Option<Pose> {
        sample_free(&self.sensor, o, self.gate, self.reset_tries, support, rng)
    }
}

impl Reweight<Pose, Detection> for LandmarkGaussian {
    fn screen(&self, o: &Detection) -> Screening {
        self.sensor.screen(o)
    }
    #[inline]
    fn factor(&self, s: &Pose, o: &Detection) -> f64 {
        let Some(lm) = self.sensor.landmark_of(o) else {
            return 1.0;
        };
        let (zb, zd, dp) = self.sensor.z(s, lm, o);
        // N(d_obs; d, (ρ d)²) ∝ exp(−z²/2)/d; the constant d_obs keeps the factor near 1
        crate::fastmath::exp_neg(-0.5 * (zb * zb + zd * zd)) * (o.distance.max(1.0) / dp)
    }
    fn sample_consistent<R: rand::Rng + ?Sized, P: Support<Pose>>(
        &self,
        o: &Detection,
        support: &P,
        rng: &mut R,
    ) -> Option<Pose> {
        sample_free(
            &self.sensor,
            o,
            self.reset_gate,
            self.reset_tries,
            support,
            rng,
        )
    }
}

/// Either observation model of the paper's two filter kinds.
#[derive(Debug, Clone)]
pub enum LandmarkModel {
    /// Uniform MCL.
    Gate(LandmarkGate),
    /// Standard MCL.
    Gaussian(LandmarkGaussian),
}

impl Reweight<Pose, Detection> for LandmarkModel {
    fn screen(&self, o: &Detection) -> Screening {
        match self {
            LandmarkModel::Gate(m) => m.sensor.screen(o),
            LandmarkModel::Gaussian(m) => m.sensor.screen(o),
        }
    }
    #[inline]
    fn factor(&self, s: &Pose, o: &Detection) -> f64 {
        match self {
            LandmarkModel::Gate(m) => m.factor(s, o),
            LandmarkModel::Gaussian(m) => m.factor(s, o),
        }
    }
    fn sample_consistent<R: rand::Rng + ?Sized, P: Support<Pose>>(
        &self,
        o: &Detection,
        support: &P,
        rng: &mut R,
    ) -> Option<Pose> {
        match self {
            LandmarkModel::Gate(m) => m.sample_consistent(o, support, rng),
            LandmarkModel::Gaussian(m) => m.sample_consistent(o, support, rng),
        }
    }
}

/// Support of poses: finite, and free for the robot disc on the field.
#[derive(Debug, Clone)]
pub struct FreeSpace {
    /// The field.
    pub field: Field,
}

impl Support<Pose> for FreeSpace {
    #[inline]
    fn is_valid(&self, s: &Pose) -> bool {
        s.theta.is_finite() && self.field.is_free(s.x, s.y)
    }
    fn sample_uniform<R: rand::Rng + ?Sized>(&self, rng: &mut R) -> Pose {
        self.field.sample_free_pose(rng)
    }
}

/// Gaussian jitter after resampling (keeps duplicates apart so the cloud can spread over the
/// consistent region); a jittered pose that is not valid is retried, then left unchanged.
/// Draws come from the same quantile table as [`PoseMotion`]'s.
///
/// With `spread_factor > 0` it is a regularised particle filter's kernel: before each
/// resampling ([`Postprocess::prepare`]) σ is set per axis to `spread_factor` × the cloud's
/// weighted standard deviation in x, y and θ (circular), and the fixed σ are not used.
#[derive(Debug, Clone, Copy)]
pub struct Jitter {
    /// σ in x and y \[mm\].
    pub sigma_xy: f64,
    /// σ in θ \[rad\].
    pub sigma_theta: f64,
    /// Jitter only duplicates (further copies of a resampled particle), leaving first copies.
    pub duplicates_only: bool,
    /// When > 0: σ per axis = this factor × the cloud's standard deviation.
    pub spread_factor: f64,
    /// Expansion resetting's radii (mm, rad; zero: off): see [`Jitter::with_expansion`].
    pub expansion: crate::settings::Expansion,
    /// The σ in force (x mm, y mm, θ rad): the fixed ones, or the last prepared kernel.
    current: [f64; 3],
}

impl Jitter {
    /// A fixed jitter of σ `sigma_xy` \[mm\] and `sigma_theta` \[rad\].
    pub fn fixed(sigma_xy: f64, sigma_theta: f64, duplicates_only: bool) -> Self {
        Jitter {
            sigma_xy,
            sigma_theta,
            duplicates_only,
            spread_factor: 0.0,
            expansion: crate::settings::Expansion::default(),
            current: [sigma_xy, sigma_xy, sigma_theta],
        }
    }

    /// A kernel of `factor` × the cloud's standard deviation per axis.
    pub fn scaled_to_spread(factor: f64, duplicates_only: bool) -> Self {
        Jitter {
            sigma_xy: 0.0,
            sigma_theta: 0.0,
            duplicates_only,
            spread_factor: factor,
            expansion: crate::settings::Expansion::default(),
            current: [0.0; 3],
        }
    }

    /// The same jitter with expansion resetting (`docs/world.md`): when an observation leaves
    /// no particle consistent, each particle is moved by a length uniform in ±`expansion.xy`
    /// \[mm\] in a uniform direction and turned by a uniform ±`expansion.theta` \[rad\]
    /// (a displaced pose that is not valid is drawn again, up to 8 times, then left where it
    /// was), and the observation is applied again.
    pub fn with_expansion(mut self, expansion: crate::settings::Expansion) -> Self {
        self.expansion = expansion;
        self
    }

    /// The σ in force (x mm, y mm, θ rad).
    pub fn current_sigmas(&self) -> [f64; 3] {
        self.current
    }
}

impl From<JitterParams> for Jitter {
    fn from(j: JitterParams) -> Self {
        if j.spread_factor > 0.0 {
            Jitter::scaled_to_spread(j.spread_factor, j.duplicates_only)
        } else {
            Jitter::fixed(j.sigma_xy, j.sigma_theta, j.duplicates_only)
        }
    }
}

impl Postprocess<Pose> for Jitter {
    fn expands(&self) -> bool {
        self.expansion.is_on()
    }

    fn expand<R: rand::Rng + ?Sized, P: Support<Pose>>(
        &self,
        s: &mut Pose,
        support: &P,
        rng: &mut R,
    ) {
        use rand::RngExt;
        let e = self.expansion;
        for _ in 0..8 {
            let length = (2.0 * rng.random::<f64>() - 1.0) * e.xy;
            let direction = (2.0 * rng.random::<f64>() - 1.0) * std::f64::consts::PI;
            let turn = (2.0 * rng.random::<f64>() - 1.0) * e.theta;
            let moved = Pose::new(
                s.x + length * direction.cos(),
                s.y + length * direction.sin(),
                wrap_angle(s.theta + turn),
            );
            if support.is_valid(&moved) {
                *s = moved;
                return;
            }
        }
    }

    fn prepare(&mut self, particles: &[Pose], weights: &[f64]) {
        if self.spread_factor > 0.0 {
            self.current = PoseEstimate::from_particles(particles, weights).map_or([0.0; 3], |e| {
                [
                    self.spread_factor * e.std_x,
                    self.spread_factor * e.std_y,
                    self.spread_factor * e.std_theta,
                ]
            });
        }
    }

    #[inline]
    fn postprocess<R: rand::Rng + ?Sized, P: Support<Pose>>(
        &self,
        s: &mut Pose,
        duplicate: bool,
        support: &P,
        rng: &mut R,
    ) {
        let [sx, sy, st] = self.current;
        if (self.duplicates_only && !duplicate) || (sx == 0.0 && sy == 0.0 && st == 0.0) {
            return;
        }
        for _ in 0..3 {
            let mut n = normals(&mut *rng);
            let (a, b, c) = (n.next(), n.next(), n.next());
            let p = Pose::new(s.x + sx * a, s.y + sy * b, s.theta + st * c);
            if support.is_valid(&p) {
                *s = p;
                return;
            }
        }
    }
}

/// The pose filter of the paper's two kinds (uniform and standard MCL, [`uniform_mcl`] and
/// [`standard_mcl`]); as a [`Localiser`](crate::Localiser) it is what
/// [`FilterKind::UNIFORM`](crate::FilterKind::UNIFORM) and
/// [`FilterKind::STANDARD`](crate::FilterKind::STANDARD) build.
pub type PoseFilter =
    ParticleFilter<Pose, PoseMotion, LandmarkModel, Systematic, Jitter, FreeSpace>;

/// Uniform MCL of `n` particles (uniform over the free poses) with the filter
/// parameters `p` ([`FilterParams::of`] the world): [`LandmarkGate`] with `filter.gate_sigmas`, resampling after any elimination
/// (ESS threshold 1), motion noise ×`filter.motion_noise_inflation`, `filter.uniform_jitter`
/// after resampling; when a detection eliminates every particle, expansion resetting with
/// `filter.uniform_expansion` and, if that finds no consistent pose either, a reset from the
/// detection.
pub fn uniform_mcl<R: rand::Rng + ?Sized>(
    world: &World,
    p: &FilterParams,
    n: usize,
    rng: &mut R,
) -> PoseFilter {
    let gate = LandmarkGate::new(
        LandmarkSensor::from_world(world, p.gate_sigmas),
        p.gate_sigmas,
        p.reset_tries,
    );
    let mut f = assemble(
        world,
        p,
        LandmarkModel::Gate(gate),
        1.0,
        p.uniform_jitter,
        n,
        rng,
    );
    f.postprocess = f.postprocess.with_expansion(p.uniform_expansion);
    f
}

/// Standard MCL of `n` particles (uniform over the free poses) with the filter
/// parameters `p` ([`FilterParams::of`] the world): [`LandmarkGaussian`] weights, resampling below `filter.ess_threshold × N`,
/// motion noise ×`filter.motion_noise_inflation`, `filter.standard_jitter` after resampling,
/// resets (gated at `filter.gate_sigmas`) from the detection that left no weight.
pub fn standard_mcl<R: rand::Rng + ?Sized>(
    world: &World,
    p: &FilterParams,
    n: usize,
    rng: &mut R,
) -> PoseFilter {
    let gaussian = LandmarkGaussian {
        sensor: LandmarkSensor::from_world(world, p.gate_sigmas),
        reset_gate: p.gate_sigmas,
        reset_tries: p.reset_tries,
    };
    let model = LandmarkModel::Gaussian(gaussian);
    assemble(world, p, model, p.ess_threshold, p.standard_jitter, n, rng)
}

fn assemble<R: rand::Rng + ?Sized>(
    world: &World,
    p: &FilterParams,
    measurement: LandmarkModel,
    ess_threshold: f64,
    jitter: JitterParams,
    n: usize,
    rng: &mut R,
) -> PoseFilter {
    ParticleFilter::new(
        n,
        PoseMotion {
            noise: world.noise,
            inflation: p.motion_noise_inflation,
            max_step: 2.0
                * (world.field.half_length() + world.field.goal_depth())
                    .hypot(world.field.half_width()),
        },
        measurement,
        Systematic {
            threshold: ess_threshold,
        },
        Jitter::from(jitter),
        FreeSpace {
            field: world.field.clone(),
        },
        rng,
    )
}

/// Fills `out` with `n` poses drawn uniformly from the square of half-width `half_width` \[mm\]
/// about `(center.x, center.y)`, all with heading `center.theta`, keeping only free poses (so
/// `out` may hold fewer than `n`; with `half_width = 0` it holds `n` copies of a free centre or
/// nothing). This is the belief of the paper's Fig. 6 protocol; pass it to
/// [`ParticleFilter::set_particles`].
pub fn scatter_square<R: rand::Rng + ?Sized>(
    center: &Pose,
    half_width: f64,
    n: usize,
    field: &Field,
    rng: &mut R,
    out: &mut Vec<Pose>,
) {
    out.clear();
    let h = half_width.abs();
    for _ in 0..n {
        let (dx, dy) = if h > 0.0 {
            (rng.random_range(-h..=h), rng.random_range(-h..=h))
        } else {
            (0.0, 0.0)
        };
        let p = Pose {
            x: center.x + dx,
            y: center.y + dy,
            theta: center.theta,
        };
        if field.is_pose_free(&p) {
            out.push(p);
        }
    }
}

/// Weighted mean pose (circular mean for θ), standard deviations and covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseEstimate {
    /// Weighted mean; θ is the circular mean.
    pub mean: Pose,
    /// Standard deviation in x \[mm\].
    pub std_x: f64,
    /// Standard deviation in y \[mm\].
    pub std_y: f64,
    /// Standard deviation of θ about the circular mean, deviations wrapped to `[-π, π)` \[rad\].
    pub std_theta: f64,
    /// Covariance of (x, y, θ) with wrapped θ deviations (mm², mm·rad, rad²).
    pub cov: [[f64; 3]; 3],
    /// Mean resultant length of θ in `[0, 1]` (1 = all headings equal).
    pub theta_concentration: f64,
}

impl PoseEstimate {
    /// From particles and weights (normalised or not; non-finite and negative weights count 0).
    /// Returns `None` when there is no positive finite weight.
    pub fn from_particles(particles: &[Pose], weights: &[f64]) -> Option<PoseEstimate> {
        let (mut sw, mut mx, mut my, mut sc, mut ss) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (p, &w) in particles.iter().zip(weights) {
            if !(w.is_finite() && w > 0.0) {
                continue;
            }
            sw += w;
            mx += w * p.x;
            my += w * p.y;
            sc += w * p.theta.cos();
            ss += w * p.theta.sin();
        }
        if !(sw > 0.0 && sw.is_finite()) {
            return None;
        }
        let (mx, my) = (mx / sw, my / sw);
        let mt = if sc == 0.0 && ss == 0.0 {
            0.0
        } else {
            ss.atan2(sc)
        };
        let mut c = [[0.0; 3]; 3];
        for (p, &w) in particles.iter().zip(weights) {
            if !(w.is_finite() && w > 0.0) {
                continue;
            }
            let d = [p.x - mx, p.y - my, wrap_angle(p.theta - mt)];
            for i in 0..3 {
                for j in 0..3 {
                    c[i][j] += w * d[i] * d[j];
                }
            }
        }
        for row in &mut c {
            for v in row.iter_mut() {
                *v /= sw;
            }
        }
        Some(PoseEstimate {
            mean: Pose::new(mx, my, mt),
            std_x: c[0][0].sqrt(),
            std_y: c[1][1].sqrt(),
            std_theta: c[2][2].sqrt(),
            cov: c,
            theta_concentration: (sc * sc + ss * ss).sqrt() / sw,
        })
    }
}

impl<M, W, Rs, Pp, Sp> ParticleFilter<Pose, M, W, Rs, Pp, Sp>
where
    Rs: crate::core::Resample,
    Pp: Postprocess<Pose>,
    Sp: Support<Pose>,
{
    /// The weighted mean, standard deviations and covariance of the particles.
    pub fn estimate(&self) -> PoseEstimate {
        PoseEstimate::from_particles(self.particles(), self.weights())
            .expect("the particle set is never empty and its weights are normalised")
    }
}
