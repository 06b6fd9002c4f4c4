//! A world on an occupancy-grid map: the free space of a footprint and a lidar (the lidar
//! localisers' parameters are the filter crate's). A [`World`](crate::World) whose `map` is set is simulated on the
//! map (free poses, collisions and scans) instead of the keeper field.
//!
//! The map side is in metres and radians, as in ROS; poses of the world stay in millimetres.

use crate::Pose;
use rtqmdp_map::{FreeSpaceMap, Lidar, OccupancyMap};

/// The map side of a world: the map, the footprint's free space and the simulated lidar (all
/// checked).
#[derive(Debug, Clone, PartialEq)]
pub struct MapWorld {
    /// The occupancy grid.
    pub map: OccupancyMap,
    /// Where the footprint may stand (and the blocked cells the laser sees).
    pub space: FreeSpaceMap,
    /// The simulated lidar.
    pub lidar: Lidar,
}

impl MapWorld {
    /// Assembles a map world.
    pub fn new(map: OccupancyMap, space: FreeSpaceMap, lidar: Lidar) -> Self {
        Self { map, space, lidar }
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
