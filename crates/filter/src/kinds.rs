//! The localisers the tools know, behind one trait: [`Localiser`] is what the closed loop
//! drives (frames in, weighted pose particles out), and [`FilterKind`] names a constructor in
//! the one registry, [`FilterKind::ALL`].
//!
//! # Adding a filter
//!
//! Implement [`Localiser`] (any type; a [`ParticleFilter`] over poses with an odometry motion
//! model and a detection model already does), write a `fn(&World, usize, &mut Rng64) ->
//! Box<dyn Localiser>` constructor, and add one `FilterKind` constant for it to
//! [`FilterKind::ALL`]. Every tool then accepts its name (`--filter NAME`, a scenario's
//! `filter = "NAME"`, the world's `filter.kind`).

use crate::core::{FilterStats, ParticleFilter, Postprocess, Predict, Resample, Reweight, Support};
use crate::lidar::LidarFilter;
use crate::pose::{PoseEstimate, standard_mcl, uniform_mcl};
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

/// Why a localiser could not be built.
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
}

type Build = fn(&World, usize, &mut Rng64) -> Result<Box<dyn Localiser>, FilterError>;

struct FilterEntry {
    name: &'static str,
    about: &'static str,
    on_map: bool,
    build: Build,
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
pub struct FilterKind(&'static FilterEntry);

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

/// Refuses a map world for a landmark kind named `kind`.
fn on_field(world: &World, kind: &'static str) -> Result<(), FilterError> {
    match world.map {
        Some(_) => Err(wrong_world(kind, false)),
        None => Ok(()),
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
    n: usize,
    rng: &mut Rng64,
) -> Result<Box<dyn Localiser>, FilterError> {
    on_field(world, "uniform")?;
    Ok(Box::new(uniform_mcl(world, n, rng)))
}

fn build_standard(
    world: &World,
    n: usize,
    rng: &mut Rng64,
) -> Result<Box<dyn Localiser>, FilterError> {
    on_field(world, "standard")?;
    Ok(Box::new(standard_mcl(world, n, rng)))
}

fn build_lidar(
    world: &World,
    n: usize,
    rng: &mut Rng64,
) -> Result<Box<dyn Localiser>, FilterError> {
    let map = on_map(world, "lidar")?;
    Ok(Box::new(LidarFilter::new(world, map, n, false, rng)))
}

fn build_lidar_uniform(
    world: &World,
    n: usize,
    rng: &mut Rng64,
) -> Result<Box<dyn Localiser>, FilterError> {
    let map = on_map(world, "lidar-uniform")?;
    Ok(Box::new(LidarFilter::new(world, map, n, true, rng)))
}

impl FilterKind {
    /// Uniform Monte Carlo localisation (the paper's filter): eliminate the particles
    /// inconsistent with a detection, equal weights ([`uniform_mcl`]).
    pub const UNIFORM: FilterKind = FilterKind(&FilterEntry {
        name: "uniform",
        about: "uniform MCL: eliminate inconsistent particles, equal weights",
        on_map: false,
        build: build_uniform,
    });

    /// Standard MCL: Gaussian likelihood weights, systematic resampling below an ESS threshold
    /// ([`standard_mcl`]).
    pub const STANDARD: FilterKind = FilterKind(&FilterEntry {
        name: "standard",
        about: "standard MCL: Gaussian likelihood weights, resampling below an ESS threshold",
        on_map: false,
        build: build_standard,
    });

    /// Likelihood-field MCL with a lidar on a map: beam subsampling, resampling below an ESS
    /// threshold, augmented MCL's recovery ([`LidarFilter`]).
    pub const LIDAR: FilterKind = FilterKind(&FilterEntry {
        name: "lidar",
        about: "lidar likelihood-field MCL on a map, augmented MCL recovery",
        on_map: true,
        build: build_lidar,
    });

    /// Uniform MCL with a lidar on a map: bounded-error elimination with a tolerated number of
    /// outlier beams, equal weights ([`LidarFilter`]).
    pub const LIDAR_UNIFORM: FilterKind = FilterKind(&FilterEntry {
        name: "lidar-uniform",
        about: "uniform MCL with a lidar on a map: eliminate inconsistent particles",
        on_map: true,
        build: build_lidar_uniform,
    });

    /// Every registered kind, in the order tools list them: **the one registration point**.
    pub const ALL: &'static [FilterKind] = &[
        FilterKind::UNIFORM,
        FilterKind::STANDARD,
        FilterKind::LIDAR,
        FilterKind::LIDAR_UNIFORM,
    ];

    /// The kinds for a world on a map (`true`) or on the keeper field (`false`).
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

    /// The kind registered under `name`.
    pub fn named(name: &str) -> Result<FilterKind, UnknownFilter> {
        Self::ALL
            .iter()
            .copied()
            .find(|k| k.name() == name)
            .ok_or_else(|| UnknownFilter {
                name: name.chars().take(40).collect(),
                known: Self::ALL
                    .iter()
                    .map(|k| k.name())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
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
    /// world's filter parameters (section `filter` of the world configuration; a map world's
    /// `localisation` for the lidar kinds).
    ///
    /// # Errors
    /// [`FilterError::WrongWorld`] when the kind needs another world (a lidar kind on the
    /// keeper field, a landmark kind on a map).
    pub fn build(
        self,
        world: &World,
        n: usize,
        rng: &mut Rng64,
    ) -> Result<Box<dyn Localiser>, FilterError> {
        (self.0.build)(world, n, rng)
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
