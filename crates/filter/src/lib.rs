//! A generic particle filter in the spirit of ParticleFilters.jl, and the Monte Carlo
//! localisation parts for the keeper field.
//!
//! [`core`] holds the filter ([`ParticleFilter`]) and the traits of its replaceable parts:
//! [`Predict`], [`Reweight`], [`Resample`], [`Postprocess`], [`Support`]. [`pose`] holds the
//! parts for robot poses; uniform MCL and standard MCL are two choices of the observation
//! model and the resampling threshold ([`uniform_mcl`], [`standard_mcl`]; [`FilterKind`] names them).
//!
//! # Choices where the spec is silent
//!
//! - **Sub-stepped motion update.** The simulator reports, per camera frame, the commanded
//!   motion since the previous frame ([`Odometry`]: the segment of the action's path
//!   `start.compose(s·m)` between two progress fractions, and the fraction of an action it
//!   covers). [`PoseMotion`] scales the noise so that the sub-steps of one action add up to the
//!   variance of one action: multiplicative σ / √f, additive σ · √f.
//! - **Motion-noise inflation**: every σ ×1.5 (`filter.motion_noise_inflation`).
//! - **Settings.** Every parameter of every localiser and the particle count are the filter's
//!   section ([`settings`]: [`FilterSettings`], checked into [`FilterParams`]); the world
//!   carries it unread (`[world.filter]`).
//! - **Distance σ** of a detection is 0.15 × the *predicted* (particle's) distance, i.e. the
//!   generative model; the ±3σ gate is `d_obs/1.45 ≤ d ≤ d_obs/0.55`.
//! - **Resampling.** Uniform MCL resamples (systematic) after every frame in which any particle
//!   was eliminated; standard MCL when ESS < N/2. Observations of a frame are applied one by
//!   one; the reset rule fires on the first one that leaves no particle.
//! - **Jitter after resampling** (postprocess): none by default for uniform MCL
//!   (`filter.uniform_jitter` = 0 mm / 0°: its definition widens the consistent region only by
//!   the motion noise, see the project's `docs/world.md`; the first default, 80 mm / 8° on
//!   duplicates, tuned for global localisation, is a sensitivity variant of `reproduce`);
//!   standard MCL jitters every resampled particle, σ = 20 mm and 2° (`filter.standard_jitter`).
//!   Without jitter, a robot standing still has no motion noise to keep duplicates apart, so
//!   its cloud thins out until a detection eliminates every particle and the filter resets.
//! - **Resets** draw each particle uniformly (area-uniform in the distance annulus, uniform in
//!   the bearing window) from the poses consistent with the detection, rejecting poses that are
//!   not free (`filter.reset_tries` tries, then a uniform free pose). Standard MCL uses the same
//!   reset when every weight underflows to 0.
//! - **Malformed inputs are screened out before they reach the particles** and counted in
//!   [`FilterStats`] by reason: detections with NaN/infinite numbers, a distance ≤ 0 or beyond
//!   the camera's far range by more than the gate, a bearing beyond ±π, or an unknown landmark
//!   index; odometry with NaN/infinite numbers, a fraction outside (0, 1], a turn beyond ±π or
//!   a displacement longer than the field's diagonal (such a control moves nothing, so one
//!   bad reading cannot wipe out the belief). Ball detections reaching the pose filter are
//!   *ignored* (counted apart: they are the ball estimator's). Non-finite or negative factors
//!   count as 0.
//! - **Recordings** ([`odometry`], [`adaptive`]): the odometry motion model of *Probabilistic
//!   Robotics* Table 5.6 as nav2 samples it ([`OdometryMotion`]), AMCL's update gate
//!   ([`UpdateGate`]) and KLD-sampling's adaptive particle count ([`KldResampler`]), with
//!   nav2's defaults (`[localisation.odometry]`, `[localisation.adaptive]`, optional). Building
//!   blocks the lidar localisers opt into ([`LidarFilter::predict_odometry`],
//!   [`LidarFilter::resample_adaptive`]); the simulated tasks keep the action model and N.
//! - **Speed.** The filter's own Gaussian draws come from a 4096-quantile table (unit variance,
//!   tails cut at ±3.7σ; five draws per random `u64`); `atan2` and `sin_cos` are polynomial
//!   (errors < 1e-14 and < 3e-9).

pub mod adaptive;
pub mod core;
pub mod fastmath;
pub mod kinds;
pub mod lidar;
pub mod odometry;
pub mod pose;
pub mod settings;

pub use crate::adaptive::{AdaptiveCount, KLD_BIN_THETA, KLD_BIN_XY, KldResampler, kld_bound};

pub use crate::core::{
    FilterStats, NoPostprocess, ParticleFilter, Postprocess, Predict, Rejection, RejectionCounts,
    Resample, Reweight, Screening, Support, Systematic, effective_sample_size,
};
pub use crate::kinds::{
    Build, FilterError, FilterKind, FilterSpec, Filters, Localiser, UnknownFilter,
};
pub use crate::lidar::{LidarFilter, LidarGate, LidarLikelihood, MapSupport};
pub use crate::odometry::{OdometryMotion, OdometryStep, ROT1_GUARD, UpdateGate};
pub use crate::pose::{
    FreeSpace, Jitter, LandmarkGate, LandmarkGaussian, LandmarkModel, LandmarkSensor, PoseEstimate,
    PoseFilter, PoseMotion, scatter_square, standard_mcl, uniform_mcl,
};
pub use crate::settings::{
    AdaptiveCountConfig, ContactRule, Expansion, ExpansionConfig, FilterParams, FilterSettings,
    GlobalInit, InjectWhen, JitterConfig, JitterParams, LidarFilterConfig, MAX_PARTICLES,
    OdometryMotionConfig, OdometryParams,
};
