//! The localisers the tools know, behind one trait: [`Localiser`] is what the closed loop
//! drives (frames in, weighted pose particles out), and [`FilterKind`] names a constructor:
//! the built-in ones are [`FilterKind::ALL`], a program adds its own to a [`Filters`] registry.
//!
//! # Adding a filter
//!
//! Implement [`Localiser`] (any type; a [`ParticleFilter`] over poses with an odometry motion
//! model and a detection model already does) in a file of its own, with a [`Build`]
//! constructor (`fn(&World, &FilterParams, usize, &mut Rng64) -> Result<Box<dyn Localiser>,
//! FilterError>`; its parameters, if it has new ones, go in [`FilterSettings`](crate::FilterSettings))
//! and a `const` [`FilterKind::new`]`(&FilterSpec { .. })`. Then one line registers it:
//! in this crate, its constant in [`FilterKind::ALL`] (every tool then accepts its name:
//! `--filter NAME`, a scenario's `filter = "NAME"`, the world's `filter.kind`); in a program
//! or a test, `filters.register(KIND)` on a [`Filters`], and the protocols, which take a
//! [`FilterKind`] value, run it. `crates/experiments/tests/recipe_filter.rs` is the recipe.

use crate::core::{FilterStats, ParticleFilter, Postprocess, Predict, Resample, Reweight, Support};
use crate::lidar::LidarFilter;
use crate::pose::{PoseEstimate, standard_mcl, uniform_mcl};
use crate::settings::FilterParams;
use rtqmdp_world::{Detection, Odometry, Pose, Rng64, Scan, World};

/// A pose localiser as the closed loop sees it: fed the simulator's (or a robot's) frames,
/// asked for its weighted particles before each decision.
///
/// Random draws come from the caller's generator, so a run is reproducible from its seeds.
pub trait Localiser: Send {
    /// One frame: the odometry of the sub-step since the last frame (if any) and the frame's
    /// detections, in order.
    fn update(&mut self, odometry: Option<&Odometry>, detections: &[Detection], rng: &mut Rng64);
    /// One frame with its lidar scan, if it has one (a map world's sensing). Landmark
    /// localisers ignore the scan: the default is [`update`](Self::update).
    fn update_frame(
        &mut self,
        odometry: Option<&Odometry>,
        detections: &[Detection],
        _scan: Option<&Scan>,
        rng: &mut Rng64,
    ) {
        self.update(odometry, detections, rng)
    }
    /// The particle poses.
    fn particles(&self) -> &[Pose];
    /// One weight per particle (normalised).
    fn weights(&self) -> &[f64];
    /// Replaces the particles by `poses` (resampled to the particle count); returns how many
    /// of `poses` were usable.
    fn set_particles(&mut self, poses: &[Pose], rng: &mut Rng64) -> usize;
    /// Forgets everything: particles uniform over the free poses.
    fn reset_uniform(&mut self, rng: &mut Rng64);
    /// A bumper's reading for the next frame's motion: whether a wall stopped the robot. The
    /// map filters use it ([`ContactRule::Sensed`](crate::ContactRule::Sensed)); by default it
    /// is ignored.
    fn sense_contact(&mut self, _blocked: bool) {}
    /// Counters of what the localiser did.
    fn stats(&self) -> FilterStats;
    /// The weighted mean, standard deviations and covariance of the particles.
    fn estimate(&self) -> PoseEstimate {
        PoseEstimate::from_particles(self.particles(), self.weights())
            .expect("a localiser always holds at least one particle with normalised weights")
    }
}

impl<M, W, Rs, Pp, Sp> Localiser for ParticleFilter<Pose, M, W, Rs, Pp, Sp>
where
    M: Predict<Pose, Odometry> + Send,
    W: Reweight<Pose, Detection> + Send,
    Rs: Resample + Send,
    Pp: Postprocess<Pose> + Send,
    Sp: Support<Pose> + Send,
{
    fn update(&mut self, odometry: Option<&Odometry>, detections: &[Detection], rng: &mut Rng64) {
        ParticleFilter::update(self, odometry, detections, rng)
    }
    fn particles(&self) -> &[Pose] {
        ParticleFilter::particles(self)
    }
    fn weights(&self) -> &[f64] {
        ParticleFilter::weights(self)
    }
    fn set_particles(&mut self, poses: &[Pose], rng: &mut Rng64) -> usize {
        ParticleFilter::set_particles(self, poses, rng)
    }
    fn reset_uniform(&mut self, rng: &mut Rng64) {
        ParticleFilter::reset_uniform(self, rng)
    }
    fn stats(&self) -> FilterStats {
        ParticleFilter::stats(self)
    }
}

/// A filter kind that is not registered.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown filter {name:?}: expected one of {known}")]
pub struct UnknownFilter {
    /// The name asked for (at most 40 characters of it).
    pub name: String,
    /// The registered names, comma-separated.
    pub known: String,
}

/// Why a localiser could not be built, or its settings were refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FilterError {
    /// The kind is not registered.
    #[error(transparent)]
    Unknown(#[from] UnknownFilter),
    /// The kind needs another sensor than the world has (a lidar on a map, or the keeper
    /// field's landmarks).
    #[error("filter {kind:?} needs {needs}; use one of: {use_instead}")]
    WrongWorld {
        /// The kind asked for.
        kind: &'static str,
        /// What it needs.
        needs: &'static str,
        /// The kinds that work in this world.
        use_instead: String,
    },
    /// A setting is out of range (or NaN / infinite).
    #[error("{path}: expected {expected}, found {found}")]
    Invalid {
        /// Key path under the section, e.g. `filter.gate_sigmas`.
        path: String,
        /// What was expected.
        expected: String,
        /// The value found.
        found: String,
    },
    /// The filter section does not read as [`FilterSettings`](crate::FilterSettings) (an
    /// unknown key, a value of the wrong type).
    #[error("filter: {message}")]
    Section {
        /// The reader's message (it names the key).
        message: String,
    },
    /// A kind of this name is registered already.
    #[error("filter {name:?} is registered already")]
    Duplicate {
        /// The name.
        name: &'static str,
    },
}

/// A kind's constructor: a localiser of `n` particles, uniform over the free poses of the
/// world, with the checked settings of the world's filter section.
pub type Build =
    fn(&World, &FilterParams, usize, &mut Rng64) -> Result<Box<dyn Localiser>, FilterError>;

/// What registers a filter kind: its name, a one-line description, the world it needs and its
/// constructor. Write one as a `const` and wrap it with [`FilterKind::new`].
#[derive(Debug)]
pub struct FilterSpec {
    /// The name in configurations, CSVs and flags (unique among the registered kinds).
    pub name: &'static str,
    /// A one-line description.
    pub about: &'static str,
    /// Whether it localises on a map with a lidar (`true`) or on the keeper field.
    pub on_map: bool,
    /// The constructor.
    pub build: Build,
}

/// A registered localiser: its name, a one-line description and its constructor. Cheap to
/// copy; equal when the names are; serialised as the name.
///
/// # Examples
///
/// ```
/// use rtqmdp_filter::FilterKind;
/// assert_eq!(FilterKind::named("standard").unwrap(), FilterKind::STANDARD);
/// assert_eq!(FilterKind::default().name(), "uniform");
/// assert!(FilterKind::named("kalman").is_err());
/// ```
#[derive(Clone, Copy)]
pub struct FilterKind(&'static FilterSpec);

fn wrong_world(kind: &'static str, on_map: bool) -> FilterError {
    FilterError::WrongWorld {
        kind,
        needs: if on_map {
            "a world on a map with a lidar"
        } else {
            "the keeper field's landmarks (not a map world)"
        },
        use_instead: FilterKind::for_world(!on_map)
            .map(|k| k.name())
            .collect::<Vec<_>>()
            .join(", "),
    }
}

/// The map of a map world, or the refusal of the lidar kind named `kind`.
fn on_map<'w>(
    world: &'w World,
    kind: &'static str,
) -> Result<&'w std::sync::Arc<rtqmdp_world::MapWorld>, FilterError> {
    world.map.as_ref().ok_or_else(|| wrong_world(kind, true))
}

fn build_uniform(
    world: &World,
    params: &FilterParams,
    n: usize,
    rng: &mut Rng64,
) -> Result<Box<dyn Localiser>, FilterError> {
    Ok(Box::new(uniform_mcl(world, params, n, rng)))
}

fn build_standard(
    world: &World,
    params: &FilterParams,
    n: usize,
    rng: &mut Rng64,
) -> Result<Box<dyn Localiser>, FilterError> {
    Ok(Box::new(standard_mcl(world, params, n, rng)))
}

fn build_lidar(
    world: &World,
    params: &FilterParams,
    n: usize,
    rng: &mut Rng64,
) -> Result<Box<dyn Localiser>, FilterError> {
    let map = on_map(world, "lidar")?;
    Ok(Box::new(LidarFilter::likelihood_field(
        world, map, params, n, rng,
    )))
}

fn build_lidar_uniform(
    world: &World,
    params: &FilterParams,
    n: usize,
    rng: &mut Rng64,
) -> Result<Box<dyn Localiser>, FilterError> {
    let map = on_map(world, "lidar-uniform")?;
    Ok(Box::new(LidarFilter::uniform_gate(
        world, map, params, n, rng,
    )))
}

impl FilterKind {
    /// The kind `spec` registers (a `const` of one's own filter; see the module's recipe).
    pub const fn new(spec: &'static FilterSpec) -> FilterKind {
        FilterKind(spec)
    }

    /// Uniform Monte Carlo localisation (the paper's filter): eliminate the particles
    /// inconsistent with a detection, equal weights ([`uniform_mcl`]).
    pub const UNIFORM: FilterKind = FilterKind(&FilterSpec {
        name: "uniform",
        about: "uniform MCL: eliminate inconsistent particles, equal weights",
        on_map: false,
        build: build_uniform,
    });

    /// Standard MCL: Gaussian likelihood weights, systematic resampling below an ESS threshold
    /// ([`standard_mcl`]).
    pub const STANDARD: FilterKind = FilterKind(&FilterSpec {
        name: "standard",
        about: "standard MCL: Gaussian likelihood weights, resampling below an ESS threshold",
        on_map: false,
        build: build_standard,
    });

    /// Likelihood-field MCL with a lidar on a map: beam subsampling, resampling below an ESS
    /// threshold, augmented MCL's recovery ([`LidarFilter::likelihood_field`]).
    pub const LIDAR: FilterKind = FilterKind(&FilterSpec {
        name: "lidar",
        about: "lidar likelihood-field MCL on a map, augmented MCL recovery",
        on_map: true,
        build: build_lidar,
    });

    /// Uniform MCL with a lidar on a map: bounded-error elimination with a tolerated number of
    /// outlier beams, equal weights ([`LidarFilter::uniform_gate`]).
    pub const LIDAR_UNIFORM: FilterKind = FilterKind(&FilterSpec {
        name: "lidar-uniform",
        about: "uniform MCL with a lidar on a map: eliminate inconsistent particles",
        on_map: true,
        build: build_lidar_uniform,
    });

    /// Every built-in kind, in the order tools list them: **the one registration point** of
    /// the crate's own filters (a program adds its own with [`Filters::register`]).
    pub const ALL: &'static [FilterKind] = &[
        FilterKind::UNIFORM,
        FilterKind::STANDARD,
        FilterKind::LIDAR,
        FilterKind::LIDAR_UNIFORM,
    ];

    /// The built-in kinds for a world on a map (`true`) or on the keeper field (`false`).
    pub fn for_world(on_map: bool) -> impl Iterator<Item = FilterKind> {
        Self::ALL
            .iter()
            .copied()
            .filter(move |k| k.0.on_map == on_map)
    }

    /// Whether this kind localises on a map (with a lidar) rather than on the keeper field.
    pub fn on_map(self) -> bool {
        self.0.on_map
    }

    /// The built-in kind registered under `name` ([`Filters::named`] for a registry with
    /// one's own kinds).
    pub fn named(name: &str) -> Result<FilterKind, UnknownFilter> {
        find(Self::ALL, name)
    }

    /// Its name (`"uniform"`, `"standard"`), as written in configurations, CSVs and flags.
    pub fn name(self) -> &'static str {
        self.0.name
    }

    /// A one-line description.
    pub fn about(self) -> &'static str {
        self.0.about
    }

    /// A localiser of this kind with `n` particles, uniform over the free poses, with the
    /// settings of the world's filter section ([`FilterParams::of`]: `[world.filter]`, and a
    /// navigation configuration's `[localisation]` for the lidar kinds).
    ///
    /// # Errors
    /// [`FilterError::WrongWorld`] when the kind needs another world (a lidar kind on the
    /// keeper field, a landmark kind on a map); the errors of [`FilterParams::of`] when the
    /// world's filter section is refused.
    pub fn build(
        self,
        world: &World,
        n: usize,
        rng: &mut Rng64,
    ) -> Result<Box<dyn Localiser>, FilterError> {
        self.fits(world)?;
        self.build_with(world, &FilterParams::of(world)?, n, rng)
    }

    /// Refuses a world of the other sort (a map world for a landmark kind, the keeper field for
    /// a lidar kind).
    fn fits(self, world: &World) -> Result<(), FilterError> {
        if world.map.is_some() == self.0.on_map {
            Ok(())
        } else {
            Err(wrong_world(self.0.name, self.0.on_map))
        }
    }

    /// [`build`](Self::build) with the settings given.
    ///
    /// # Errors
    /// [`FilterError::WrongWorld`] when the kind needs another world.
    pub fn build_with(
        self,
        world: &World,
        params: &FilterParams,
        n: usize,
        rng: &mut Rng64,
    ) -> Result<Box<dyn Localiser>, FilterError> {
        self.fits(world)?;
        (self.0.build)(world, params, n, rng)
    }
}

fn find(kinds: &[FilterKind], name: &str) -> Result<FilterKind, UnknownFilter> {
    kinds
        .iter()
        .copied()
        .find(|k| k.name() == name)
        .ok_or_else(|| UnknownFilter {
            name: name.chars().take(40).collect(),
            known: kinds
                .iter()
                .map(|k| k.name())
                .collect::<Vec<_>>()
                .join(", "),
        })
}

/// A registry of filter kinds: the built-in ones ([`FilterKind::ALL`]) and any a program
/// registers at run time, looked up by name.
///
/// # Examples
///
/// ```
/// use rtqmdp_filter::{FilterKind, Filters};
/// let mut filters = Filters::builtin();
/// assert!(filters.register(FilterKind::UNIFORM).is_err(), "names are unique");
/// assert_eq!(filters.named("lidar").unwrap(), FilterKind::LIDAR);
/// ```
#[derive(Debug, Clone)]
pub struct Filters {
    kinds: Vec<FilterKind>,
}

impl Filters {
    /// The built-in kinds.
    pub fn builtin() -> Self {
        Filters {
            kinds: FilterKind::ALL.to_vec(),
        }
    }

    /// Adds `kind` after the others.
    ///
    /// # Errors
    /// [`FilterError::Duplicate`] when a kind of its name is registered already.
    pub fn register(&mut self, kind: FilterKind) -> Result<&mut Self, FilterError> {
        if self.kinds.iter().any(|k| k.name() == kind.name()) {
            return Err(FilterError::Duplicate { name: kind.name() });
        }
        self.kinds.push(kind);
        Ok(self)
    }

    /// The kind registered under `name`.
    pub fn named(&self, name: &str) -> Result<FilterKind, UnknownFilter> {
        find(&self.kinds, name)
    }

    /// Every registered kind, built-in ones first, then in registration order.
    pub fn iter(&self) -> impl Iterator<Item = FilterKind> + '_ {
        self.kinds.iter().copied()
    }
}

impl Default for Filters {
    fn default() -> Self {
        Self::builtin()
    }
}

impl Default for FilterKind {
    fn default() -> Self {
        FilterKind::UNIFORM
    }
}

impl PartialEq for FilterKind {
    fn eq(&self, other: &Self) -> bool {
        self.name() == other.name()
    }
}

impl Eq for FilterKind {}

impl std::hash::Hash for FilterKind {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.name().hash(state)
    }
}

impl std::fmt::Debug for FilterKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "FilterKind({})", self.name())
    }
}

impl std::fmt::Display for FilterKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for FilterKind {
    type Err = UnknownFilter;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        FilterKind::named(s)
    }
}

impl serde::Serialize for FilterKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for FilterKind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        FilterKind::named(&name).map_err(serde::de::Error::custom)
    }
}
