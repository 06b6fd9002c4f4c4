//! The simulated keeper world of `docs/world.md` as one typed, validated configuration.
//!
//! [`WorldConfig`] is the editable, serialisable form (mm, degrees, seconds; `Default` = the
//! spec); [`WorldConfig::check`] validates it once and yields a [`World`] whose parts
//! ([`Field`], [`ActionSet`], [`MotionNoise`], [`Camera`], landmarks, [`Ball`]) use mm and
//! radians inside. Every number of the spec lives in the configuration, none as a literal
//! elsewhere. The localisers' section (`[filter]`) is carried unread: the filter crate owns it.

mod config;
mod field;
mod geometry;
mod model;
mod on_map;
mod play;
mod rng;
pub mod sensing;

pub use config::{
    ActionConfig, BallConfig, CameraConfig, CollisionModel, DEFAULT_ACTIONS, DEFAULT_LANDMARKS,
    FieldConfig, LandmarkConfig, MAX_PARTICLES, MotionNoiseConfig, WorldConfig, WorldError,
};
pub use field::Field;
pub use geometry::{Motion, Pose, ball_after_motion, wrap_angle};
pub use model::{Action, ActionSet, Ball, Camera, Landmark, MotionNoise, World, goal_bearing};
pub use on_map::MapWorld;
pub use play::{AttackerConfig, BallTrackerConfig, PlayConfig};
pub use rng::{FNV1A64_OFFSET, Rng64, fnv1a64, fnv1a64_step, rng_from_seed, splitmix64};
pub use rtqmdp_map::{Occupancy, OccupancyMap, Scan};
pub use sensing::{Detection, Odometry, Target};
