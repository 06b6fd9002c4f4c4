//! The generic particle filter: a state type and five replaceable parts.
//!
//! One update ([`ParticleFilter::update`]) runs, in order:
//!
//! 1. **predict** ([`Predict`]): move every particle by the control, then drop particles the
//!    [`Support`] rejects (e.g. poses inside walls);
//! 2. **reweight / eliminate** ([`Reweight`]): multiply each weight by the observation's factor
//!    (0 eliminates); when no particle keeps a positive weight, **reset** from that observation
//!    ([`Reweight::sample_consistent`], falling back to [`Support::sample_uniform`]);
//! 3. **resample** ([`Resample`]) when the resampler asks for it, back to the target count;
//! 4. **postprocess** ([`Postprocess`]) every particle drawn by the resampler (e.g. jitter),
//!    told whether it is the first copy of its source particle or a duplicate.
//!
//! The filter owns its buffers: after the first update at a given particle count no update
//! allocates.

/// Why an input (a control or an observation) was refused before reaching the particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Rejection {
    /// A NaN or infinite number.
    NonFinite,
    /// A finite number outside what the sensor or the robot can produce (e.g. a negative
    /// distance, a bearing beyond ±π, a displacement longer than the field).
    OutOfRange,
    /// An identity the model does not know (e.g. a landmark index past the list).
    UnknownTarget,
}

/// What the filter does with an input: use it, pass it by (it is for another estimator, e.g.
/// a ball detection reaching the pose filter), or refuse and count it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Screening {
    /// Feed it to the particles.
    Use,
    /// Not this model's business; skipped and counted as ignored, not as an error.
    Ignore,
    /// Malformed; skipped and counted under its reason.
    Reject(Rejection),
}

/// Counts of refused inputs by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RejectionCounts {
    /// NaN or infinite numbers.
    pub non_finite: u64,
    /// Finite but out of range.
    pub out_of_range: u64,
    /// Unknown identity.
    pub unknown_target: u64,
}

impl RejectionCounts {
    /// All refused inputs.
    pub fn total(&self) -> u64 {
        self.non_finite + self.out_of_range + self.unknown_target
    }
    fn count(&mut self, why: Rejection) {
        match why {
            Rejection::NonFinite => self.non_finite += 1,
            Rejection::OutOfRange => self.out_of_range += 1,
            Rejection::UnknownTarget => self.unknown_target += 1,
        }
    }
}

/// Moves one particle by a control (the motion model).
pub trait Predict<S, U: ?Sized> {
    /// Whether control `u` may move the particles. A control that is not
    /// [`Screening::Use`] leaves every particle where it is. Default: every control.
    fn screen(&self, _u: &U) -> Screening {
        Screening::Use
    }
    /// Replaces `s` by a draw from the motion model given control `u`.
    fn predict<R: rand::Rng + ?Sized>(&self, s: &mut S, u: &U, rng: &mut R);
}

/// The observation model: reweighting factors and the states consistent with an observation.
pub trait Reweight<S, O: ?Sized> {
    /// Whether `o` can be used at all (e.g. finite numbers in range, a known identity).
    /// Observations that are not [`Screening::Use`] are skipped and counted. Default: every
    /// observation.
    fn screen(&self, _o: &O) -> Screening {
        Screening::Use
    }
    /// Called once per used observation before the particles are reweighted (e.g. to choose a
    /// scan's beams and compute their endpoints once, not per particle). Does nothing by default.
    fn prepare(&mut self, _o: &O) {}
    /// The factor (≥ 0; 0 eliminates) by which a particle at `s` is reweighted after `o`.
    /// Negative or non-finite factors are treated as 0 by the filter.
    fn factor(&self, s: &S, o: &O) -> f64;
    /// The factors of `particles` into `out` (the same length), in order: by default
    /// [`factor`](Self::factor) of each. A model may compute them in a batch (one kernel
    /// call for many particles); it must give the same values.
    fn factors(&self, particles: &[S], o: &O, out: &mut [f64]) {
        for (f, s) in out.iter_mut().zip(particles) {
            *f = self.factor(s, o);
        }
    }
    /// Draws a state consistent with `o` for a reset, or `None` when it cannot (the filter
    /// then draws from [`Support::sample_uniform`]). `support` tells valid states.
    fn sample_consistent<R: rand::Rng + ?Sized, P: Support<S>>(
        &self,
        o: &O,
        support: &P,
        rng: &mut R,
    ) -> Option<S>;
}

/// The set of valid states and the initial (uninformed) distribution.
pub trait Support<S> {
    /// True when `s` is a valid state (e.g. a pose in free space with finite numbers).
    fn is_valid(&self, s: &S) -> bool;
    /// Draws a state uniformly over the valid states.
    fn sample_uniform<R: rand::Rng + ?Sized>(&self, rng: &mut R) -> S;
}

/// Resampling: when, and how.
pub trait Resample {
    /// Whether to resample now. `weights` are normalised (sum 1), `target` is the particle
    /// count the filter keeps.
    fn should_resample(&self, weights: &[f64], target: usize) -> bool;
    /// Writes `target` indices into `out` (cleared first), drawn in proportion to `weights`
    /// (normalised). Must not allocate when `out` has capacity `target`.
    fn resample<R: rand::Rng + ?Sized>(
        &self,
        weights: &[f64],
        target: usize,
        out: &mut Vec<usize>,
        rng: &mut R,
    );
}

/// Changes a particle after resampling (jitter, roughening, reinvigoration).
pub trait Postprocess<S> {
    /// Postprocesses one freshly resampled particle; must leave it valid for `support`.
    /// `duplicate` is false for the first copy of each source particle, true for further copies.
    fn postprocess<R: rand::Rng + ?Sized, P: Support<S>>(
        &self,
        s: &mut S,
        duplicate: bool,
        support: &P,
        rng: &mut R,
    );

    /// Called once before the particles drawn by a resampling are postprocessed, with the
    /// weighted particles they are drawn from (e.g. to scale a kernel to the cloud's spread).
    /// Does nothing by default.
    fn prepare(&mut self, _particles: &[S], _weights: &[f64]) {}

    /// Whether [`expand`](Self::expand) does anything (expansion resetting is on).
    fn expands(&self) -> bool {
        false
    }

    /// Expansion resetting (Ueda et al., IROS 2004): displaces `s` so that an observation that
    /// left no particle consistent can be tried again on a wider cloud about the same place;
    /// must leave it valid for `support`. Does nothing by default.
    fn expand<R: rand::Rng + ?Sized, P: Support<S>>(&self, _s: &mut S, _support: &P, _rng: &mut R) {
    }
}

/// A postprocess that does nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoPostprocess;

impl<S> Postprocess<S> for NoPostprocess {
    fn postprocess<R: rand::Rng + ?Sized, P: Support<S>>(
        &self,
        _s: &mut S,
        _duplicate: bool,
        _support: &P,
        _rng: &mut R,
    ) {
    }
}

/// Effective sample size `1 / Σ wᵢ²` of normalised weights.
pub fn effective_sample_size(weights: &[f64]) -> f64 {
    let s2: f64 = weights.iter().map(|w| w * w).sum();
    if s2 > 0.0 { 1.0 / s2 } else { 0.0 }
}

/// A weight `w` times a measurement factor `f`; 0 for a factor that is not finite and
/// positive (the particle is inconsistent with the observation).
#[inline]
fn weighed(w: f64, f: f64) -> f64 {
    if f.is_finite() && f > 0.0 { w * f } else { 0.0 }
}

/// Divides `weights` by their `sum` (finite, > 0) so that they sum to 1: multiplies by
/// `1 / sum`, or divides when the sum is so small (subnormal) that `1 / sum` overflows — a
/// product with an infinite factor would turn every weight into ∞ or NaN.
fn scale_to_unit_sum(weights: &mut [f64], sum: f64) {
    let inv = 1.0 / sum;
    if inv.is_finite() {
        for w in weights {
            *w *= inv;
        }
    } else {
        for w in weights {
            *w /= sum;
        }
    }
}

/// Systematic (low-variance) resampling, triggered when the effective sample size falls below
/// `threshold × target`, or when the particle count differs from the target.
///
/// `threshold = 1.0` resamples whenever any weight differs from uniform (uniform MCL: after any
/// elimination); `0.5` is standard MCL's `N/2` rule.
#[derive(Debug, Clone, Copy)]
pub struct Systematic {
    /// ESS threshold as a fraction of the target count, in `[0, 1]`.
    pub threshold: f64,
}

impl Resample for Systematic {
    fn should_resample(&self, weights: &[f64], target: usize) -> bool {
        if weights.len() != target {
            return true;
        }
        let ess = effective_sample_size(weights);
        ess < self.threshold * target as f64 - 1e-6
    }

    fn resample<R: rand::Rng + ?Sized>(
        &self,
        weights: &[f64],
        target: usize,
        out: &mut Vec<usize>,
        rng: &mut R,
    ) {
        use rand::RngExt;
        out.clear();
        if weights.is_empty() || target == 0 {
            return;
        }
        let step = 1.0 / target as f64;
        let mut u = rng.random::<f64>() * step;
        let mut c = weights[0];
        let mut i = 0;
        let last = weights.len() - 1;
        for _ in 0..target {
            while u > c && i < last {
                i += 1;
                c += weights[i];
            }
            out.push(i);
            u += step;
        }
    }
}

/// Counters of what the filter did (for diagnostics and tests).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FilterStats {
    /// Calls to [`ParticleFilter::update`].
    pub updates: u64,
    /// Observations used.
    pub observations: u64,
    /// Observations passed by as not this model's ([`Screening::Ignore`], e.g. the ball).
    pub ignored_observations: u64,
    /// Observations refused as malformed, by reason.
    pub rejected_observations: RejectionCounts,
    /// Controls used.
    pub controls: u64,
    /// Controls refused as malformed, by reason (the particles did not move).
    pub rejected_controls: RejectionCounts,
    /// Resets from an observation (every particle inconsistent, also after an expansion).
    pub resets: u64,
    /// Expansion resets that found particles consistent with the observation (no reset
    /// followed).
    pub expansions: u64,
    /// Resets to the uniform distribution (every particle invalid after predict).
    pub uniform_resets: u64,
    /// Resampling steps.
    pub resamples: u64,
}

/// A particle filter over states `S` with the parts `M` (predict), `W` (reweight), `Rs`
/// (resample), `Pp` (postprocess) and `Sp` (support).
#[derive(Debug, Clone)]
pub struct ParticleFilter<S, M, W, Rs, Pp, Sp> {
    /// Motion model.
    pub motion: M,
    /// Observation model.
    pub measurement: W,
    /// Resampler.
    pub resampler: Rs,
    /// Postprocess after resampling.
    pub postprocess: Pp,
    /// Valid states and the uninformed distribution.
    pub support: Sp,
    target: usize,
    particles: Vec<S>,
    weights: Vec<f64>,
    scratch: Vec<S>,
    indices: Vec<usize>,
    seen: Vec<bool>,
    stats: FilterStats,
    last_likelihood: f64,
}

impl<S, M, W, Rs, Pp, Sp> ParticleFilter<S, M, W, Rs, Pp, Sp>
where
    S: Clone,
    Rs: Resample,
    Pp: Postprocess<S>,
    Sp: Support<S>,
{
    /// A filter keeping `target` particles (≥ 1), initialised uniformly over the support.
    pub fn new<R: rand::Rng + ?Sized>(
        target: usize,
        motion: M,
        measurement: W,
        resampler: Rs,
        postprocess: Pp,
        support: Sp,
        rng: &mut R,
    ) -> Self {
        let target = target.max(1);
        let mut f = ParticleFilter {
            motion,
            measurement,
            resampler,
            postprocess,
            support,
            target,
            particles: Vec::with_capacity(target),
            weights: Vec::with_capacity(target),
            scratch: Vec::with_capacity(target),
            indices: Vec::with_capacity(target),
            seen: Vec::with_capacity(target),
            stats: FilterStats::default(),
            last_likelihood: 0.0,
        };
        f.reset_uniform(rng);
        f
    }

    /// The particles (their count may differ from [`Self::target`] after
    /// [`Self::set_particles`]; it is never zero).
    pub fn particles(&self) -> &[S] {
        &self.particles
    }
    /// The normalised weights (sum 1), one per particle.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }
    /// The particle count N the filter resamples to.
    pub fn target(&self) -> usize {
        self.target
    }
    /// Changes N (used from the next resampling on). `n` is clamped to ≥ 1.
    pub fn set_target(&mut self, n: usize) {
        self.target = n.max(1);
    }
    /// What the filter has done so far.
    pub fn stats(&self) -> FilterStats {
        self.stats
    }
    /// Counts one update (for a caller composing its own update from [`Self::predict`],
    /// [`Self::observe`] and [`Self::resample`], as [`update`](Self::update) does).
    pub fn count_update(&mut self) {
        self.stats.updates += 1;
    }
    /// The weighted mean factor of the last used observation, `Σ wᵢ fᵢ` with the weights
    /// before it (normalised): the observation's likelihood under the belief, which augmented
    /// MCL averages (0 before any observation and when it left no weight).
    pub fn last_likelihood(&self) -> f64 {
        self.last_likelihood
    }

    /// Replaces the particle set by `particles` with equal weights. Invalid particles are
    /// dropped; if none is valid the set is drawn uniformly from the support instead.
    /// Returns the number of particles kept from the input.
    pub fn set_particles<R: rand::Rng + ?Sized>(&mut self, particles: &[S], rng: &mut R) -> usize {
        self.particles.clear();
        self.particles.extend(
            particles
                .iter()
                .filter(|s| self.support.is_valid(s))
                .cloned(),
        );
        let kept = self.particles.len();
        if kept == 0 {
            self.reset_uniform(rng);
        } else {
            let w = 1.0 / kept as f64;
            self.weights.clear();
            self.weights.resize(kept, w);
        }
        kept
    }

    /// Replaces the particle set by weighted particles. Invalid particles and non-finite or
    /// negative weights are dropped; weights are normalised; if nothing remains the set is drawn
    /// uniformly. Returns the number kept.
    pub fn set_weighted_particles<R: rand::Rng + ?Sized>(
        &mut self,
        particles: &[S],
        weights: &[f64],
        rng: &mut R,
    ) -> usize {
        self.particles.clear();
        self.weights.clear();
        for (s, &w) in particles.iter().zip(weights) {
            if w.is_finite() && w > 0.0 && self.support.is_valid(s) {
                self.particles.push(s.clone());
                self.weights.push(w);
            }
        }
        let kept = self.particles.len();
        if kept == 0 || !self.normalise() {
            self.reset_uniform(rng);
            return 0;
        }
        kept
    }

    /// Draws `target` particles uniformly over the support, equal weights.
    pub fn reset_uniform<R: rand::Rng + ?Sized>(&mut self, rng: &mut R) {
        self.particles.clear();
        for _ in 0..self.target {
            self.particles.push(self.support.sample_uniform(rng));
        }
        self.weights.clear();
        self.weights.resize(self.target, 1.0 / self.target as f64);
    }

    /// Gives weight 0 to every particle `keep` refuses (called with each particle's index)
    /// and normalises the rest — unless that would leave no weight, in which case nothing
    /// changes. Returns whether it reweighted. Allocates nothing.
    pub fn keep_only(&mut self, keep: impl Fn(usize) -> bool) -> bool {
        let kept: f64 = (0..self.weights.len())
            .filter(|&i| keep(i))
            .map(|i| self.weights[i])
            .sum();
        if !(kept.is_finite() && kept > 0.0) {
            return false;
        }
        for (i, w) in self.weights.iter_mut().enumerate() {
            if !keep(i) {
                *w = 0.0;
            }
        }
        self.normalise()
    }

    /// Normalises the weights; false when their sum is zero or not finite.
    fn normalise(&mut self) -> bool {
        let sum: f64 = self.weights.iter().sum();
        if !(sum.is_finite() && sum > 0.0) {
            return false;
        }
        scale_to_unit_sum(&mut self.weights, sum);
        true
    }

    /// Motion update: every particle moves by `u`; particles the support rejects get weight 0.
    /// If none remains valid the set is reset uniformly. Weights stay normalised. A control
    /// the motion model screens out moves nothing and is counted; returns whether `u` was used.
    pub fn predict<U: ?Sized, R: rand::Rng + ?Sized>(&mut self, u: &U, rng: &mut R) -> bool
    where
        M: Predict<S, U>,
    {
        match self.motion.screen(u) {
            Screening::Use => self.stats.controls += 1,
            Screening::Ignore => return false,
            Screening::Reject(why) => {
                self.stats.rejected_controls.count(why);
                return false;
            }
        }
        let mut any_invalid = false;
        for (s, w) in self.particles.iter_mut().zip(self.weights.iter_mut()) {
            self.motion.predict(s, u, rng);
            if !self.support.is_valid(s) {
                *w = 0.0;
                any_invalid = true;
            }
        }
        if any_invalid && !self.normalise() {
            self.stats.uniform_resets += 1;
            self.reset_uniform(rng);
        }
        true
    }

    /// Measurement update with one observation: reweight (or eliminate), and reset from the
    /// observation when no particle keeps a positive weight. Returns false when the model
    /// screened the observation out (nothing changed; it is counted as ignored or rejected).
    pub fn observe<O: ?Sized, R: rand::Rng + ?Sized>(&mut self, o: &O, rng: &mut R) -> bool
    where
        W: Reweight<S, O>,
    {
        if !self.admit(o) {
            return false;
        }
        let mut sum = 0.0;
        for (s, w) in self.particles.iter().zip(self.weights.iter_mut()) {
            *w = weighed(*w, self.measurement.factor(s, o));
            sum += *w;
        }
        self.normalise_or_reset(sum, o, rng);
        true
    }

    /// As [`observe`](Self::observe), with the factors computed in parallel (rayon, chunks of
    /// 128 particles) into `factors` (resized to the particle count; keep it to avoid
    /// reallocating). The same result as `observe`, bit for bit, whatever the thread count:
    /// each factor depends on its particle alone, and the weights are updated in order.
    pub fn observe_parallel<O: ?Sized + Sync, R: rand::Rng + ?Sized>(
        &mut self,
        o: &O,
        factors: &mut Vec<f64>,
        rng: &mut R,
    ) -> bool
    where
        S: Sync,
        W: Reweight<S, O> + Sync,
    {
        use rayon::prelude::*;
        if !self.admit(o) {
            return false;
        }
        factors.clear();
        factors.resize(self.particles.len(), 0.0);
        let m = &self.measurement;
        factors
            .par_chunks_mut(128)
            .zip(self.particles.par_chunks(128))
            .for_each(|(f, p)| m.factors(p, o, f));
        let mut sum = 0.0;
        for (&f, w) in factors.iter().zip(self.weights.iter_mut()) {
            *w = weighed(*w, f);
            sum += *w;
        }
        self.normalise_or_reset(sum, o, rng);
        true
    }

    /// Screens `o` (counting what is not used) and prepares the model for it; true when it
    /// is to be used.
    fn admit<O: ?Sized>(&mut self, o: &O) -> bool
    where
        W: Reweight<S, O>,
    {
        match self.measurement.screen(o) {
            Screening::Use => {}
            Screening::Ignore => {
                self.stats.ignored_observations += 1;
                return false;
            }
            Screening::Reject(why) => {
                self.stats.rejected_observations.count(why);
                return false;
            }
        }
        self.stats.observations += 1;
        self.measurement.prepare(o);
        true
    }

    /// After reweighting to weights summing to `sum`: records the likelihood and normalises,
    /// or resets from `o` when no weight is left.
    fn normalise_or_reset<O: ?Sized, R: rand::Rng + ?Sized>(&mut self, sum: f64, o: &O, rng: &mut R)
    where
        W: Reweight<S, O>,
    {
        self.last_likelihood = if sum.is_finite() { sum } else { 0.0 };
        if sum.is_finite() && sum > 0.0 {
            if sum != 1.0 {
                scale_to_unit_sum(&mut self.weights, sum);
            }
        } else if self.postprocess.expands() && self.expand_for(o, rng) {
            self.stats.expansions += 1;
        } else {
            self.stats.resets += 1;
            self.reset_from(o, rng);
        }
    }

    /// Expansion resetting: every particle displaced by the postprocess's expansion, equal
    /// weights, `o` applied again. True (weights normalised) when some particle is consistent
    /// with `o` now; false otherwise (the caller resets).
    fn expand_for<O: ?Sized, R: rand::Rng + ?Sized>(&mut self, o: &O, rng: &mut R) -> bool
    where
        W: Reweight<S, O>,
    {
        let w0 = 1.0 / self.particles.len() as f64;
        let mut sum = 0.0;
        for (s, w) in self.particles.iter_mut().zip(self.weights.iter_mut()) {
            self.postprocess.expand(s, &self.support, rng);
            *w = weighed(w0, self.measurement.factor(s, o));
            sum += *w;
        }
        if sum.is_finite() && sum > 0.0 {
            scale_to_unit_sum(&mut self.weights, sum);
            true
        } else {
            false
        }
    }

    /// Draws `target` particles consistent with `o` (uniform fallback per particle), equal weights.
    pub fn reset_from<O: ?Sized, R: rand::Rng + ?Sized>(&mut self, o: &O, rng: &mut R)
    where
        W: Reweight<S, O>,
    {
        self.particles.clear();
        for _ in 0..self.target {
            let s = match self.measurement.sample_consistent(o, &self.support, rng) {
                Some(s) if self.support.is_valid(&s) => s,
                _ => self.support.sample_uniform(rng),
            };
            self.particles.push(s);
        }
        self.weights.clear();
        self.weights.resize(self.target, 1.0 / self.target as f64);
    }

    /// Resamples if the resampler asks for it, then postprocesses the drawn particles.
    /// Returns whether it resampled.
    pub fn resample<R: rand::Rng + ?Sized>(&mut self, rng: &mut R) -> bool {
        if !self.resampler.should_resample(&self.weights, self.target) {
            return false;
        }
        self.resample_now(rng);
        true
    }

    /// Resamples now, whatever the resampler's rule says, then postprocesses the drawn particles.
    pub fn resample_now<R: rand::Rng + ?Sized>(&mut self, rng: &mut R) {
        self.stats.resamples += 1;
        self.postprocess.prepare(&self.particles, &self.weights);
        self.resampler
            .resample(&self.weights, self.target, &mut self.indices, rng);
        self.take_drawn(rng);
    }

    /// Replaces the particles by the drawn `indices`, each postprocessed (duplicates told
    /// apart), with equal weights: the common end of every resampling.
    fn take_drawn<R: rand::Rng + ?Sized>(&mut self, rng: &mut R) {
        self.scratch.clear();
        self.seen.clear();
        self.seen.resize(self.particles.len(), false);
        for &i in &self.indices {
            let mut s = self.particles[i].clone();
            let duplicate = std::mem::replace(&mut self.seen[i], true);
            self.postprocess
                .postprocess(&mut s, duplicate, &self.support, rng);
            self.scratch.push(s);
        }
        std::mem::swap(&mut self.particles, &mut self.scratch);
        let n = self.particles.len();
        self.weights.clear();
        self.weights.resize(n, 1.0 / n as f64);
    }

    /// Reserves room for `n` particles in every buffer, so that a particle count that varies up
    /// to `n` (adaptive resampling, [`resample_with`](Self::resample_with)) allocates nothing
    /// after this call. Changes no particle.
    pub fn reserve(&mut self, n: usize) {
        for v in [&mut self.particles, &mut self.scratch] {
            v.reserve(n.saturating_sub(v.len()));
        }
        self.weights.reserve(n.saturating_sub(self.weights.len()));
        self.indices.reserve(n.saturating_sub(self.indices.len()));
        self.seen.reserve(n.saturating_sub(self.seen.len()));
    }

    /// Motion update with a motion model other than the filter's own (e.g. the odometry model
    /// of a recording, [`OdometryMotion`](crate::OdometryMotion), beside a filter built with the
    /// simulator's action model): the same steps as [`predict`](Self::predict) — screen `u`,
    /// move every particle, zero the weights of the particles the support rejects, reset
    /// uniformly when none remains — with `model` in place of the filter's. Returns whether `u`
    /// was used.
    pub fn predict_with<U: ?Sized, P: Predict<S, U>, R: rand::Rng + ?Sized>(
        &mut self,
        model: &P,
        u: &U,
        rng: &mut R,
    ) -> bool {
        match model.screen(u) {
            Screening::Use => self.stats.controls += 1,
            Screening::Ignore => return false,
            Screening::Reject(why) => {
                self.stats.rejected_controls.count(why);
                return false;
            }
        }
        let mut any_invalid = false;
        for (s, w) in self.particles.iter_mut().zip(self.weights.iter_mut()) {
            model.predict(s, u, rng);
            if !self.support.is_valid(s) {
                *w = 0.0;
                any_invalid = true;
            }
        }
        if any_invalid && !self.normalise() {
            self.stats.uniform_resets += 1;
            self.reset_uniform(rng);
        }
        true
    }

    /// Resamples now with the indices `draw` writes (given the particles, their normalised
    /// weights, the index buffer, cleared, and `rng`) instead of the filter's resampler's —
    /// any number of them, so the particle count may change (adaptive resampling,
    /// [`KldResampler`](crate::KldResampler)); the target N is not changed. Then postprocesses
    /// the drawn particles as [`resample_now`](Self::resample_now) does, equal weights. When
    /// `draw` writes no index nothing changes and false is returned. Allocates nothing when
    /// the buffers have room for the drawn count ([`reserve`](Self::reserve)).
    pub fn resample_with<R, F>(&mut self, rng: &mut R, draw: F) -> bool
    where
        R: rand::Rng + ?Sized,
        F: FnOnce(&[S], &[f64], &mut Vec<usize>, &mut R),
    {
        self.indices.clear();
        draw(&self.particles, &self.weights, &mut self.indices, rng);
        let n_src = self.particles.len();
        if self.indices.is_empty() || self.indices.iter().any(|&i| i >= n_src) {
            self.indices.clear();
            return false;
        }
        self.stats.resamples += 1;
        self.postprocess.prepare(&self.particles, &self.weights);
        self.take_drawn(rng);
        true
    }

    /// One full update: predict with `control` (if any), observe every observation in order,
    /// then resample/postprocess.
    pub fn update<U: ?Sized, O, R: rand::Rng + ?Sized>(
        &mut self,
        control: Option<&U>,
        observations: &[O],
        rng: &mut R,
    ) where
        M: Predict<S, U>,
        W: Reweight<S, O>,
    {
        self.stats.updates += 1;
        if let Some(u) = control {
            self.predict(u, rng);
        }
        for o in observations {
            self.observe(o, rng);
        }
        self.resample(rng);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// States on a line; every finite state is valid.
    struct Line;
    impl Support<f64> for Line {
        fn is_valid(&self, s: &f64) -> bool {
            s.is_finite()
        }
        fn sample_uniform<R: rand::Rng + ?Sized>(&self, _rng: &mut R) -> f64 {
            0.0
        }
    }
    struct Shift;
    impl Predict<f64, f64> for Shift {
        fn predict<R: rand::Rng + ?Sized>(&self, s: &mut f64, u: &f64, _rng: &mut R) {
            *s += u;
        }
    }
    /// The same factor for every particle.
    struct Constant(f64);
    impl Reweight<f64, ()> for Constant {
        fn factor(&self, _s: &f64, _o: &()) -> f64 {
            self.0
        }
        fn sample_consistent<R: rand::Rng + ?Sized, P: Support<f64>>(
            &self,
            _o: &(),
            _support: &P,
            _rng: &mut R,
        ) -> Option<f64> {
            None
        }
    }

    fn filter(
        factor: f64,
    ) -> ParticleFilter<f64, Shift, Constant, Systematic, NoPostprocess, Line> {
        let mut rng = rtqmdp_world::rng_from_seed(3, 0);
        ParticleFilter::new(
            4,
            Shift,
            Constant(factor),
            Systematic { threshold: 0.5 },
            NoPostprocess,
            Line,
            &mut rng,
        )
    }

    // Found by the `filter_update` fuzz target: after observations left only subnormal weights
    // on the particles that stayed valid, 1 / sum overflowed and every weight became ∞ or NaN.
    #[test]
    fn subnormal_weights_normalise_to_finite_weights() {
        let mut rng = rtqmdp_world::rng_from_seed(4, 0);
        let mut f = filter(1.0);
        assert_eq!(
            f.set_weighted_particles(&[1.0, 2.0], &[1e-320, 3e-320], &mut rng),
            2
        );
        assert_eq!(f.weights(), &[0.25, 0.75]);
        // every particle but one leaves the support: the survivor's weight alone is subnormal
        f.set_weighted_particles(&[1.0, 2.0], &[1.0, 1e-320], &mut rng);
        assert!(f.weights()[1] > 0.0 && f.weights()[1] < 1e-300);
        f.particles.truncate(0);
        f.particles.extend([f64::NAN, 2.0]);
        f.predict(&0.0, &mut rng);
        assert_eq!(f.particles()[1], 2.0);
        assert_eq!(f.weights(), &[0.0, 1.0]);
    }

    #[test]
    fn an_observation_with_a_subnormal_factor_keeps_the_weights_finite() {
        let mut rng = rtqmdp_world::rng_from_seed(5, 0);
        let mut f = filter(4e-320);
        assert!(f.observe(&(), &mut rng));
        assert_eq!(f.stats().resets, 0);
        assert_eq!(f.weights(), &[0.25; 4]);
    }
}
