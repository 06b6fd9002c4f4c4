//! A world on an occupancy-grid map: the free space of a footprint, a lidar and the lidar
//! localisers' parameters. A [`World`](crate::World) whose `map` is set is simulated on the
//! map (free poses, collisions and scans) instead of the keeper field.
//!
//! The map side is in metres and radians, as in ROS; poses of the world stay in millimetres.

use crate::{Pose, WorldError};
use rtqmdp_map::{FreeSpaceMap, Lidar, OccupancyMap};
use serde::{Deserialize, Serialize};

/// The lidar localisers' parameters (section `[localisation]` of a navigation configuration;
/// metres and radians). Argued in `docs/world.md` ("The map and the lidar").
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
    /// Uniform lidar MCL: uniform poses tried per particle when resetting from a scan.
    pub reset_tries: usize,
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
        }
    }
}

impl LidarFilterConfig {
    /// Checks every field (errors name `localisation.FIELD`).
    pub fn check(&self) -> Result<(), WorldError> {
        let bad = |field: &str, expected: &str, found: String| WorldError::Invalid {
            path: format!("localisation.{field}"),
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
        if self.reset_tries == 0 || self.reset_tries > 1_000_000 {
            return Err(bad(
                "reset_tries",
                "a count in 1..=1000000",
                self.reset_tries.to_string(),
            ));
        }
        Ok(())
    }
}

/// The map side of a world: the map, the footprint's free space, the simulated lidar and the
/// lidar localisers' parameters (all checked).
#[derive(Debug, Clone, PartialEq)]
pub struct MapWorld {
    /// The occupancy grid.
    pub map: OccupancyMap,
    /// Where the footprint may stand (and the blocked cells the laser sees).
    pub space: FreeSpaceMap,
    /// The simulated lidar.
    pub lidar: Lidar,
    /// The lidar localisers' parameters (checked).
    pub localisation: LidarFilterConfig,
}

impl MapWorld {
    /// Assembles a map world, checking the localisation parameters.
    pub fn new(
        map: OccupancyMap,
        space: FreeSpaceMap,
        lidar: Lidar,
        localisation: LidarFilterConfig,
    ) -> Result<Self, WorldError> {
        localisation.check()?;
        Ok(Self {
            map,
            space,
            lidar,
            localisation,
        })
    }

    /// Whether the footprint at `pose` (mm, mm, rad) is free.
    #[inline]
    pub fn is_pose_free(&self, pose: &Pose) -> bool {
        self.space
            .is_free(pose.x / 1000.0, pose.y / 1000.0, pose.theta)
    }

    /// A free pose (mm, mm, rad) drawn uniformly, or `None` when the map has none.
    pub fn sample_free_pose<R: rand::Rng + ?Sized>(&self, rng: &mut R) -> Option<Pose> {
        self.space
            .sample_free(rng)
            .map(|[x, y, t]| Pose::new(x * 1000.0, y * 1000.0, t))
    }

    /// The pose in map units `[x m, y m, θ rad]`.
    pub fn in_metres(pose: &Pose) -> [f64; 3] {
        [pose.x / 1000.0, pose.y / 1000.0, pose.theta]
    }
}
