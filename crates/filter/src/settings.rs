//! The localisers' settings: every parameter of every registered filter and the particle count,
//! in one TOML section the filter crate owns.
//!
//! The section is written where users have always written it — `[world.filter]` of a keeper or
//! return configuration (`[filter]` of a bare world file) — and a navigation configuration's
//! `[localisation]` is its `lidar` part. The world crate carries the section unread
//! ([`WorldConfig::filter`](rtqmdp_world::WorldConfig::filter): the filter depends on the world,
//! not the other way round); [`FilterSettings::of`] reads it and [`FilterSettings::check`]
//! checks it. None of it is part of the MDP, so no configuration hash covers it.

use crate::FilterError;
use crate::adaptive::{AdaptiveCount, KLD_BIN_THETA, KLD_BIN_XY};
use crate::odometry::{OdometryMotion, UpdateGate};
use rtqmdp_world::{World, WorldConfig};
use serde::{Deserialize, Serialize};

/// Most particles a filter may have (the world's resource limit, [`rtqmdp_world::MAX_PARTICLES`]).
pub const MAX_PARTICLES: usize = rtqmdp_world::MAX_PARTICLES;

fn invalid(path: String, expected: &str, found: impl std::fmt::Display) -> FilterError {
    FilterError::Invalid {
        path,
        expected: expected.to_string(),
        found: found.to_string(),
    }
}

fn positive(path: String, v: f64) -> Result<f64, FilterError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(path, "a finite number > 0", v))
    }
}

fn non_negative(path: String, v: f64) -> Result<f64, FilterError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(path, "a finite number >= 0", v))
    }
}

fn probability(path: String, v: f64) -> Result<f64, FilterError> {
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(invalid(path, "a probability in [0, 1]", v))
    }
}

/// Gaussian jitter added to particles after resampling (sections `uniform_jitter`,
/// `standard_jitter` of the filter's section).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JitterConfig {
    /// σ in x and y \[mm\].
    pub xy: f64,
    /// σ in θ \[deg\].
    pub theta: f64,
    /// Jitter only the duplicates drawn by resampling, leaving the first copy of each particle
    /// where it was (false: jitter every resampled particle).
    pub duplicates_only: bool,
    /// When > 0, a regularised particle filter's kernel instead of the fixed σ: the jitter's σ
    /// in x, y and θ is this factor times the cloud's own weighted standard deviation in that
    /// axis, measured before each resampling (0.36 is Silverman's factor for 3 dimensions and
    /// 1000 particles). Optional; 0 (the default) uses `xy` and `theta`.
    #[serde(default)]
    pub spread_factor: f64,
}

impl JitterConfig {
    fn check(&self, path: &str) -> Result<JitterParams, FilterError> {
        Ok(JitterParams {
            sigma_xy: non_negative(format!("{path}.xy"), self.xy)?,
            sigma_theta: non_negative(format!("{path}.theta"), self.theta)?.to_radians(),
            duplicates_only: self.duplicates_only,
            spread_factor: non_negative(format!("{path}.spread_factor"), self.spread_factor)?,
        })
    }
}

/// Gaussian jitter after resampling (checked; mm and radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JitterParams {
    /// σ in x and y \[mm\].
    pub sigma_xy: f64,
    /// σ in θ \[rad\].
    pub sigma_theta: f64,
    /// Jitter only duplicates (further copies of a resampled particle).
    pub duplicates_only: bool,
    /// When > 0: σ = this factor × the cloud's standard deviation per axis (a regularised
    /// particle filter's kernel) instead of the fixed σ.
    pub spread_factor: f64,
}

/// Expansion resetting of uniform MCL (section `uniform_expansion`, `docs/world.md`): when a
/// detection leaves no particle consistent, every particle is displaced by a length uniform in
/// ±`xy` in a uniform direction and a turn uniform in ±`theta`, and the detection is applied
/// again before the filter resets from it. Zero radii switch it off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExpansionConfig {
    /// Largest displacement \[mm\] (100: emcl's default 0.1 m).
    pub xy: f64,
    /// Largest turn \[deg\] (11.5: emcl's default 0.2 rad).
    pub theta: f64,
}

impl Default for ExpansionConfig {
    fn default() -> Self {
        ExpansionConfig {
            xy: 100.0,
            theta: 11.5,
        }
    }
}

/// The checked expansion radii of [`ExpansionConfig`] (mm, rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Expansion {
    /// Largest displacement \[mm\].
    pub xy: f64,
    /// Largest turn \[rad\].
    pub theta: f64,
}

impl Expansion {
    /// Whether it expands at all.
    pub fn is_on(&self) -> bool {
        self.xy > 0.0 || self.theta > 0.0
    }
}

/// What a map filter's motion update does with a particle whose sampled motion ends where its
/// footprint is not free (`contact` of `[localisation]`; `docs/world.md`, "Recovery and global
/// localisation on a map, revised").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactRule {
    /// By the robot's bumper reading ([`Localiser::sense_contact`](crate::Localiser::sense_contact)):
    /// a blocked particle stops at the wall, and the particles that disagree with the reading
    /// (blocked when it says free, free when it says blocked) are dropped — unless every
    /// particle disagrees, when the reading is not used. A recording's odometry is measured,
    /// so there it counts as a reading "free".
    #[default]
    Sensed,
    /// It moves to the last free point of its straight path (bisection, as the simulator's
    /// `collision = "stop"`) and stays there: a blocked robot stays at the wall.
    Stop,
    /// It is dropped (weight 0): *Probabilistic Robotics* §5.5's p(x′|m) approximation, the
    /// rule before issue #26.
    Drop,
}

/// How a map filter's uniform belief (an unknown start, or a uniform reset) meets its next
/// scan (`global_init` of `[localisation]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GlobalInit {
    /// The particles are first redrawn from the free poses consistent with the scan (the
    /// bounded-error gate; up to `reset_tries × N` uniform free poses tested, the N drawn with
    /// repetition from those that pass, uniform when none does), then the scan weighs them:
    /// Mixture-MCL's dual proposal with a flat prior.
    #[default]
    Scan,
    /// The scan weighs the uniform particles as they are (the rule before issue #26).
    Uniform,
}

/// When the kind `lidar`'s augmented-MCL recovery replaces particles (`inject_when` of
/// `[localisation]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InjectWhen {
    /// When the averages ask for it and no particle of the predicted belief is consistent
    /// with the scan (the bounded-error gate's set estimate is empty): never into a belief
    /// any part of which explains the scan.
    #[default]
    Inconsistent,
    /// Whenever the short-term average falls below the long-term one (AMCL's rule; the rule
    /// before issue #26).
    Dip,
}

/// The lidar localisers' parameters (kinds `lidar` and `lidar-uniform`; section
/// `[localisation]` of a navigation configuration, `lidar` of the filter's section; metres and
/// radians). Argued in `docs/world.md` ("Maps and the lidar").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarFilterConfig {
    /// Beams used per scan, evenly spaced among the valid readings (beam subsampling).
    pub max_beams: usize,
    /// Likelihood field: weight of the Gaussian hit term.
    pub z_hit: f64,
    /// Likelihood field: weight of the uniform random term.
    pub z_rand: f64,
    /// Likelihood field: σ of the hit term \[m\].
    pub sigma_hit: f64,
    /// Likelihood field: distances beyond this count as this \[m\].
    pub max_distance: f64,
    /// Augmented MCL: rate of the long-term average of the measurement likelihood.
    pub alpha_slow: f64,
    /// Augmented MCL: rate of the short-term average.
    pub alpha_fast: f64,
    /// Resample when the effective sample size falls below this fraction of N.
    pub ess_threshold: f64,
    /// Uniform lidar MCL: a beam is consistent when its endpoint lies within this many σ of
    /// the simulated lidar's hit noise (plus the field's cell quantisation) of an obstacle.
    pub gate_sigmas: f64,
    /// Uniform lidar MCL: probability that the binomial outlier count of a consistent pose
    /// exceeds the tolerated count (sets the tolerated count per scan).
    pub outlier_tail: f64,
    /// σ of the jitter after resampling, in x and y \[m\] (duplicates only).
    pub jitter_xy: f64,
    /// σ of the jitter after resampling, in θ \[rad\] (duplicates only).
    pub jitter_theta: f64,
    /// Uniform poses tried per particle when drawing poses consistent with a scan (resets,
    /// injections, global localisation).
    pub reset_tries: usize,
    /// A particle whose motion is blocked: by the bumper's reading (`"sensed"`), stops at the
    /// wall (`"stop"`) or is dropped (`"drop"`).
    pub contact: ContactRule,
    /// A uniform belief's next scan: first redraw from the scan-consistent poses (`"scan"`) or
    /// weigh the uniform particles (`"uniform"`).
    pub global_init: GlobalInit,
    /// Kind `lidar`: replace particles only when the scan contradicts the belief
    /// (`"inconsistent"`) or at every dip of the averages (`"dip"`).
    pub inject_when: InjectWhen,
    /// Kind `lidar` with `inject_when = "inconsistent"`: a belief no particle of which is
    /// consistent with the scan is first expanded by a displacement uniform in ± this \[m\]
    /// (emcl2's `expansion_radius_position`; 0: no expansion).
    pub expansion_xy: f64,
    /// The expansion's turn, uniform in ± this \[rad\] (emcl2's
    /// `expansion_radius_orientation`).
    pub expansion_theta: f64,
    /// The odometry motion model and update gate for recordings (`[localisation.odometry]`;
    /// optional, absent unless written: the simulated trials keep the action model; a replay
    /// without it uses nav2's defaults).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub odometry: Option<OdometryMotionConfig>,
    /// KLD-sampling's adaptive particle count (`[localisation.adaptive]`; optional, absent
    /// unless written: the simulated trials keep N fixed; a replay without it uses nav2's
    /// defaults).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptive: Option<AdaptiveCountConfig>,
}

impl Default for LidarFilterConfig {
    fn default() -> Self {
        Self {
            max_beams: 60,
            z_hit: 0.5,
            z_rand: 0.5,
            sigma_hit: 0.2,
            max_distance: 2.0,
            alpha_slow: 0.001,
            alpha_fast: 0.1,
            ess_threshold: 0.5,
            gate_sigmas: 3.0,
            outlier_tail: 1e-3,
            jitter_xy: 0.02,
            jitter_theta: 0.02,
            reset_tries: 200,
            contact: ContactRule::Sensed,
            global_init: GlobalInit::Scan,
            inject_when: InjectWhen::Inconsistent,
            expansion_xy: 0.1,
            expansion_theta: 0.2,
            odometry: None,
            adaptive: None,
        }
    }
}

impl LidarFilterConfig {
    /// Checks every field; errors name `PREFIX.FIELD` (`prefix` is where the section was
    /// written: `localisation` in a navigation configuration).
    pub fn check(&self, prefix: &str) -> Result<(), FilterError> {
        let bad = |field: &str, expected: &str, found: String| FilterError::Invalid {
            path: format!("{prefix}.{field}"),
            expected: expected.into(),
            found,
        };
        if !(1..=4096).contains(&self.max_beams) {
            return Err(bad(
                "max_beams",
                "a count in 1..=4096",
                self.max_beams.to_string(),
            ));
        }
        for (f, v) in [("z_hit", self.z_hit), ("z_rand", self.z_rand)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(f, "a weight >= 0", v.to_string()));
            }
        }
        if self.z_rand <= 0.0 {
            return Err(bad(
                "z_rand",
                "a weight > 0 (no beam may have likelihood 0)",
                self.z_rand.to_string(),
            ));
        }
        for (f, v) in [
            ("sigma_hit", self.sigma_hit),
            ("max_distance", self.max_distance),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 100.0) {
                return Err(bad(f, "a length in (0, 100] (m)", v.to_string()));
            }
        }
        for (f, v) in [
            ("alpha_slow", self.alpha_slow),
            ("alpha_fast", self.alpha_fast),
            ("ess_threshold", self.ess_threshold),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(bad(f, "a number in [0, 1]", v.to_string()));
            }
        }
        if self.alpha_slow > 0.0 && self.alpha_fast <= self.alpha_slow {
            return Err(bad(
                "alpha_fast",
                "a rate > alpha_slow (or alpha_slow = 0 to disable recovery)",
                self.alpha_fast.to_string(),
            ));
        }
        if !(self.gate_sigmas.is_finite() && self.gate_sigmas > 0.0) {
            return Err(bad(
                "gate_sigmas",
                "a number > 0",
                self.gate_sigmas.to_string(),
            ));
        }
        if !(self.outlier_tail.is_finite() && self.outlier_tail > 0.0 && self.outlier_tail < 1.0) {
            return Err(bad(
                "outlier_tail",
                "a probability in (0, 1)",
                self.outlier_tail.to_string(),
            ));
        }
        for (f, v) in [
            ("jitter_xy", self.jitter_xy),
            ("jitter_theta", self.jitter_theta),
        ] {
            if !(v.is_finite() && (0.0..=10.0).contains(&v)) {
                return Err(bad(f, "a σ in [0, 10]", v.to_string()));
            }
        }
        for (f, v, top) in [
            ("expansion_xy", self.expansion_xy, 10.0),
            (
                "expansion_theta",
                self.expansion_theta,
                std::f64::consts::PI,
            ),
        ] {
            if !(v.is_finite() && (0.0..=top).contains(&v)) {
                return Err(bad(f, &format!("a radius in [0, {top}]"), v.to_string()));
            }
        }
        if self.reset_tries == 0 || self.reset_tries > 1_000_000 {
            return Err(bad(
                "reset_tries",
                "a count in 1..=1000000",
                self.reset_tries.to_string(),
            ));
        }
        if let Some(o) = &self.odometry {
            o.check(&format!("{prefix}.odometry"))?;
        }
        if let Some(a) = &self.adaptive {
            a.check(&format!("{prefix}.adaptive"))?;
        }
        Ok(())
    }
}

/// The odometry motion model and AMCL's update gate for localising recordings (section
/// `odometry` of `[localisation]`; metres and radians). Defaults: nav2 AMCL's documented
/// values (docs.nav2.org, "Configuring AMCL"), argued in `docs/world.md` ("Odometry motion
/// model and adaptive particle counts (recordings)").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometryMotionConfig {
    /// Rotation noise from rotation (nav2 `alpha1`, 0.2).
    pub alpha1: f64,
    /// Rotation noise from translation (nav2 `alpha2`, 0.2).
    pub alpha2: f64,
    /// Translation noise from translation (nav2 `alpha3`, 0.2).
    pub alpha3: f64,
    /// Translation noise from rotation (nav2 `alpha4`, 0.2).
    pub alpha4: f64,
    /// Translation since the last filter update that triggers the next one \[m\] (nav2
    /// `update_min_d`, 0.25).
    pub update_min_d: f64,
    /// Rotation since the last filter update that triggers the next one \[rad\] (nav2
    /// `update_min_a`, 0.2).
    pub update_min_a: f64,
}

impl Default for OdometryMotionConfig {
    fn default() -> Self {
        Self {
            alpha1: 0.2,
            alpha2: 0.2,
            alpha3: 0.2,
            alpha4: 0.2,
            update_min_d: 0.25,
            update_min_a: 0.2,
        }
    }
}

/// The checked [`OdometryMotionConfig`]: the motion model and the update gate (mm and rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryParams {
    /// The motion model's α1–α4.
    pub motion: OdometryMotion,
    /// The update gate's thresholds (mm, rad), with no update seen yet.
    pub gate: UpdateGate,
}

impl OdometryMotionConfig {
    /// Checks every field; errors name `PREFIX.FIELD` (`localisation.odometry` in a navigation
    /// configuration).
    ///
    /// # Errors
    /// [`FilterError::Invalid`] naming the field: an α that is negative or not finite, a
    /// distance outside `[0, 100]` m, an angle outside `[0, π]`.
    pub fn check(&self, prefix: &str) -> Result<OdometryParams, FilterError> {
        let alpha = |f: &str, v: f64| non_negative(format!("{prefix}.{f}"), v);
        let motion = OdometryMotion {
            alpha1: alpha("alpha1", self.alpha1)?,
            alpha2: alpha("alpha2", self.alpha2)?,
            alpha3: alpha("alpha3", self.alpha3)?,
            alpha4: alpha("alpha4", self.alpha4)?,
        };
        let d = self.update_min_d;
        if !(d.is_finite() && (0.0..=100.0).contains(&d)) {
            return Err(invalid(
                format!("{prefix}.update_min_d"),
                "a length in [0, 100] (m)",
                d,
            ));
        }
        let a = self.update_min_a;
        if !(a.is_finite() && (0.0..=std::f64::consts::PI).contains(&a)) {
            return Err(invalid(
                format!("{prefix}.update_min_a"),
                "an angle in [0, π] (rad)",
                a,
            ));
        }
        Ok(OdometryParams {
            motion,
            gate: UpdateGate::new(d * 1000.0, a),
        })
    }
}

/// KLD-sampling's adaptive particle count (section `adaptive` of `[localisation]`). Defaults:
/// nav2 AMCL's documented values, argued in `docs/world.md`; `pf_z` is used as the standard
/// normal quantile itself, as nav2 uses it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdaptiveCountConfig {
    /// Fewest particles after a resampling (nav2 `min_particles`, 500).
    pub min_particles: usize,
    /// Most particles after a resampling (nav2 `max_particles`, 2000).
    pub max_particles: usize,
    /// ε, the bound on the KL divergence between the particles and the posterior (nav2
    /// `pf_err`, 0.05).
    pub pf_err: f64,
    /// z₁₋δ, the upper standard normal quantile (nav2 `pf_z`, 0.99, used by nav2 as the
    /// quantile itself; Fox's δ = 0.01 is 2.326).
    pub pf_z: f64,
}

impl Default for AdaptiveCountConfig {
    fn default() -> Self {
        Self {
            min_particles: 500,
            max_particles: 2000,
            pf_err: 0.05,
            pf_z: 0.99,
        }
    }
}

impl AdaptiveCountConfig {
    /// Checks every field; errors name `PREFIX.FIELD` (`localisation.adaptive` in a navigation
    /// configuration). The bins are AMCL's, 0.5 m × 0.5 m × 10°.
    ///
    /// # Errors
    /// [`FilterError::Invalid`] naming the field: `min_particles` outside
    /// `1..=`[`MAX_PARTICLES`], `max_particles` below `min_particles` or above
    /// [`MAX_PARTICLES`], `pf_err` outside `(0, 1]`, `pf_z` not finite and > 0.
    pub fn check(&self, prefix: &str) -> Result<AdaptiveCount, FilterError> {
        if self.min_particles == 0 || self.min_particles > MAX_PARTICLES {
            return Err(invalid(
                format!("{prefix}.min_particles"),
                &format!("at least 1 and at most {MAX_PARTICLES}"),
                self.min_particles,
            ));
        }
        if self.max_particles < self.min_particles || self.max_particles > MAX_PARTICLES {
            return Err(invalid(
                format!("{prefix}.max_particles"),
                &format!("at least min_particles and at most {MAX_PARTICLES}"),
                self.max_particles,
            ));
        }
        let e = self.pf_err;
        if !(e.is_finite() && e > 0.0 && e <= 1.0) {
            return Err(invalid(format!("{prefix}.pf_err"), "a number in (0, 1]", e));
        }
        Ok(AdaptiveCount {
            min_particles: self.min_particles,
            max_particles: self.max_particles,
            pf_err: e,
            pf_z: positive(format!("{prefix}.pf_z"), self.pf_z)?,
            bin_xy: KLD_BIN_XY,
            bin_theta: KLD_BIN_THETA,
        })
    }
}

fn is_default_lidar(l: &LidarFilterConfig) -> bool {
    *l == LidarFilterConfig::default()
}

/// The filter's section (`[world.filter]` of a task configuration): the default localiser, the
/// particle count and every registered localiser's parameters. Unchecked and serialisable;
/// [`check`](Self::check) gives the [`FilterParams`] the localisers are built with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FilterSettings {
    /// The default localiser, by its registered name (`uniform`, the default, or `standard`
    /// on the keeper field): the one `rtqmdp match` and `rtqmdp replay` run when no
    /// `--filter` is given.
    pub kind: String,
    /// Particle count N (1000): the default of `rtqmdp match` and `rtqmdp replay` when no
    /// `--particles` is given, and of the localisation scenario when it sets no `particles`.
    pub particles: usize,
    /// Consistency gate half-width in σ (3).
    pub gate_sigmas: f64,
    /// Factor on the motion-noise σ in the filter's motion update (1.5; a project choice).
    pub motion_noise_inflation: f64,
    /// Standard MCL resamples when ESS < this × N (0.5).
    pub ess_threshold: f64,
    /// Jitter after resampling in uniform MCL (none: 0 mm, 0°; uniform MCL's definition widens
    /// the consistent region only by the motion noise, `docs/world.md`. The first default was
    /// 80 mm / 8° on duplicates, tuned for global localisation; it is a sensitivity variant).
    pub uniform_jitter: JitterConfig,
    /// Jitter after resampling in standard MCL (20 mm, 2°, every particle; a project choice).
    pub standard_jitter: JitterConfig,
    /// Tries per reset particle before falling back to a uniform free pose (50).
    pub reset_tries: usize,
    /// Uniform MCL's expansion resetting before a reset from a detection (100 mm, 11.5°:
    /// emcl's defaults; `docs/world.md`). Optional.
    pub uniform_expansion: ExpansionConfig,
    /// The lidar localisers' parameters (a navigation configuration's `[localisation]`).
    #[serde(skip_serializing_if = "is_default_lidar")]
    pub lidar: LidarFilterConfig,
}

impl Default for FilterSettings {
    fn default() -> Self {
        FilterSettings {
            kind: "uniform".into(),
            particles: 1000,
            gate_sigmas: 3.0,
            motion_noise_inflation: 1.5,
            ess_threshold: 0.5,
            uniform_jitter: JitterConfig {
                xy: 0.0,
                theta: 0.0,
                duplicates_only: true,
                spread_factor: 0.0,
            },
            standard_jitter: JitterConfig {
                xy: 20.0,
                theta: 2.0,
                duplicates_only: false,
                spread_factor: 0.0,
            },
            reset_tries: 50,
            uniform_expansion: ExpansionConfig::default(),
            lidar: LidarFilterConfig::default(),
        }
    }
}

/// The checked [`FilterSettings`] (mm and radians inside).
#[derive(Debug, Clone, PartialEq)]
pub struct FilterParams {
    /// The default localiser's registered name (one of [`FilterKind::ALL`](crate::FilterKind::ALL)).
    pub kind: &'static str,
    /// Particle count N.
    pub particles: usize,
    /// Half-width of the consistency gate in standard deviations (uniform MCL).
    pub gate_sigmas: f64,
    /// Factor on the motion-noise standard deviations used by the filter's motion update.
    pub motion_noise_inflation: f64,
    /// Standard MCL resamples when the effective sample size falls below this fraction of N.
    pub ess_threshold: f64,
    /// Jitter after resampling in uniform MCL.
    pub uniform_jitter: JitterParams,
    /// Jitter after resampling in standard MCL.
    pub standard_jitter: JitterParams,
    /// Tries per particle when drawing reset particles consistent with a detection before
    /// falling back to a uniform free pose.
    pub reset_tries: usize,
    /// Uniform MCL's expansion resetting (mm, rad; zero: off).
    pub uniform_expansion: Expansion,
    /// The lidar localisers' parameters (checked).
    pub lidar: LidarFilterConfig,
}

impl Default for FilterParams {
    fn default() -> Self {
        FilterSettings::default()
            .check()
            .expect("the default filter settings are valid")
    }
}

impl FilterSettings {
    /// The section `world` carries ([`WorldConfig::filter`]), read; missing keys take their
    /// defaults.
    ///
    /// # Errors
    /// [`FilterError::Section`] for an unknown key or a value of the wrong type.
    pub fn of(world: &World) -> Result<FilterSettings, FilterError> {
        Self::of_config(world.config())
    }

    /// [`of`](Self::of) from an unchecked world configuration.
    ///
    /// # Errors
    /// [`FilterError::Section`] for an unknown key or a value of the wrong type.
    pub fn of_config(config: &WorldConfig) -> Result<FilterSettings, FilterError> {
        config
            .filter
            .clone()
            .try_into()
            .map_err(|e: toml::de::Error| FilterError::Section {
                message: e.message().trim().to_string(),
            })
    }

    /// Writes these settings into `config`'s filter section (replacing it).
    pub fn store(&self, config: &mut WorldConfig) {
        config.filter = toml::Table::try_from(self).expect("filter settings serialise to TOML");
    }

    /// Validates everything once. Errors name the key under the section (`filter.gate_sigmas`,
    /// `filter.lidar.z_rand`).
    ///
    /// # Errors
    /// [`FilterError::Invalid`] naming the field; [`FilterError::Unknown`] for a `kind` that is
    /// not registered.
    pub fn check(&self) -> Result<FilterParams, FilterError> {
        let kind = crate::FilterKind::named(&self.kind)
            .map_err(|e| invalid("filter.kind".into(), "a registered filter", e))?
            .name();
        if self.particles == 0 || self.particles > MAX_PARTICLES {
            return Err(invalid(
                "filter.particles".into(),
                &format!("at least 1 and at most {MAX_PARTICLES}"),
                self.particles,
            ));
        }
        if self.reset_tries == 0 {
            return Err(invalid(
                "filter.reset_tries".into(),
                "at least 1",
                self.reset_tries,
            ));
        }
        self.lidar.check("filter.lidar")?;
        let e = &self.uniform_expansion;
        Ok(FilterParams {
            kind,
            particles: self.particles,
            gate_sigmas: positive("filter.gate_sigmas".into(), self.gate_sigmas)?,
            motion_noise_inflation: non_negative(
                "filter.motion_noise_inflation".into(),
                self.motion_noise_inflation,
            )?,
            ess_threshold: probability("filter.ess_threshold".into(), self.ess_threshold)?,
            uniform_jitter: self.uniform_jitter.check("filter.uniform_jitter")?,
            standard_jitter: self.standard_jitter.check("filter.standard_jitter")?,
            reset_tries: self.reset_tries,
            uniform_expansion: Expansion {
                xy: non_negative("filter.uniform_expansion.xy".into(), e.xy)?,
                theta: non_negative("filter.uniform_expansion.theta".into(), e.theta)?.to_radians(),
            },
            lidar: self.lidar.clone(),
        })
    }
}

impl FilterParams {
    /// The checked settings of `world`'s filter section ([`FilterSettings::of`], then
    /// [`FilterSettings::check`]).
    ///
    /// # Errors
    /// As [`FilterSettings::of`] and [`FilterSettings::check`].
    pub fn of(world: &World) -> Result<FilterParams, FilterError> {
        FilterSettings::of(world)?.check()
    }

    /// The localiser and particle count a run uses: `kind` and `particles` where given, else
    /// `world`'s configured ones (`world.filter.kind`, `world.filter.particles`).
    ///
    /// # Errors
    /// As [`FilterParams::of`], and [`FilterError::Unknown`] for a configured kind not
    /// registered.
    pub fn chosen(
        world: &World,
        kind: Option<crate::FilterKind>,
        particles: Option<usize>,
    ) -> Result<(crate::FilterKind, usize), FilterError> {
        let settings = FilterParams::of(world)?;
        let kind = match kind {
            Some(k) => k,
            None => crate::FilterKind::named(settings.kind)?,
        };
        Ok((kind, particles.unwrap_or(settings.particles)))
    }
}
