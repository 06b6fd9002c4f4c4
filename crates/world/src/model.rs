//! The checked world: actions, motion noise, camera, landmarks and ball.

use crate::config::{CollisionModel, WorldConfig};
use crate::field::Field;
use crate::geometry::{Motion, Pose, wrap_angle};
use rand_distr::{Distribution, StandardNormal};

/// A landmark with a unique identity, observed at a point of the field.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmark {
    /// Unique name (e.g. `beacon_own_left`, `goal_own`).
    pub name: String,
    /// x position \[mm\].
    pub x: f64,
    /// y position \[mm\].
    pub y: f64,
}

/// One walking action: a name and its nominal displacement in the robot frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Action {
    /// Unique name (e.g. `F100`, `TL30`).
    pub name: String,
    /// Nominal displacement per action (mm, mm, rad).
    pub motion: Motion,
}

/// The walking actions, indexed `0..len()`, mirror-symmetric in y.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionSet {
    actions: Vec<Action>,
    mirror: Vec<usize>,
}

impl ActionSet {
    pub(crate) fn new(actions: Vec<Action>, mirror: Vec<usize>) -> Self {
        ActionSet { actions, mirror }
    }
    /// Number of actions (40 by default).
    pub fn len(&self) -> usize {
        self.actions.len()
    }
    /// True when there are no actions (never, for a checked world).
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }
    /// Action `i`. Panics when `i >= len()`.
    pub fn get(&self, i: usize) -> &Action {
        &self.actions[i]
    }
    /// Index of the y-mirrored action of `i` (dy and dθ negated); `i` itself when symmetric.
    pub fn mirror_of(&self, i: usize) -> usize {
        self.mirror[i]
    }
    /// Index of the action named `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.actions.iter().position(|a| a.name == name)
    }
    /// All actions in index order.
    pub fn as_slice(&self) -> &[Action] {
        &self.actions
    }
    /// Iterates over the actions in index order.
    pub fn iter(&self) -> std::slice::Iter<'_, Action> {
        self.actions.iter()
    }
}

/// The motion-noise model of one action.
///
/// Each of dx, dy, dθ is multiplied by `(1 + ε)`, `ε ~ N(0, scale_sigma²)` drawn per axis per
/// action; then `N(0, add_sigma_xy²)` is added to dx and dy and `N(0, add_sigma_theta²)` to dθ.
/// The spec's "N(0, 5 mm²)" and "N(0, 2°²)" are read as standard deviations of 5 mm and 2°.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionNoise {
    /// Standard deviation of the multiplicative error ε (dimensionless).
    pub scale_sigma: f64,
    /// Standard deviation of the additive error on dx and dy \[mm\].
    pub add_sigma_xy: f64,
    /// Standard deviation of the additive error on dθ \[rad\].
    pub add_sigma_theta: f64,
}

impl MotionNoise {
    /// Draws the realised displacement of one action with nominal displacement `nominal`.
    pub fn sample<R: rand::Rng + ?Sized>(&self, nominal: &Motion, rng: &mut R) -> Motion {
        let mut n = || -> f64 { StandardNormal.sample(rng) };
        let dx = nominal.dx * (1.0 + self.scale_sigma * n()) + self.add_sigma_xy * n();
        let dy = nominal.dy * (1.0 + self.scale_sigma * n()) + self.add_sigma_xy * n();
        let dtheta = nominal.dtheta * (1.0 + self.scale_sigma * n()) + self.add_sigma_theta * n();
        Motion { dx, dy, dtheta }
    }
}

/// The camera and head: frame timing, panning, field of view and detection noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Nominal frame rate \[Hz\] (informational; timing uses `frames_per_action`).
    pub frame_rate_hz: f64,
    /// Camera frames per action, evenly spaced over the action, the last at its end.
    pub frames_per_action: usize,
    /// Pan amplitude of the head's triangle wave \[rad\] (pan in `[-amp, amp]`).
    pub pan_amplitude: f64,
    /// Pan speed \[rad/s\].
    pub pan_speed: f64,
    /// Half the horizontal field of view \[rad\].
    pub half_fov: f64,
    /// Range up to which a landmark in view is detected with `near_probability` \[mm\].
    pub near_range: f64,
    /// Detection probability up to `near_range`.
    pub near_probability: f64,
    /// Range up to which a landmark in view is detected with `far_probability` \[mm\]; never beyond.
    pub far_range: f64,
    /// Detection probability between `near_range` and `far_range`.
    pub far_probability: f64,
    /// Standard deviation of a detection's bearing \[rad\].
    pub bearing_sigma: f64,
    /// Standard deviation of a detection's distance as a fraction of the true distance.
    pub distance_sigma_ratio: f64,
}

impl Camera {
    /// Pan angle \[rad\] of the head at time `t_s` \[s\]: a triangle wave starting at 0 and rising
    /// at `pan_speed`, turning at `±pan_amplitude`.
    pub fn pan_angle(&self, t_s: f64) -> f64 {
        let a = self.pan_amplitude;
        let q = (t_s * self.pan_speed).rem_euclid(4.0 * a);
        if q < a {
            q
        } else if q < 3.0 * a {
            2.0 * a - q
        } else {
            q - 4.0 * a
        }
    }
    /// True when a target at robot-frame bearing `bearing` \[rad\] is inside the field of view
    /// of a head panned to `pan` \[rad\].
    pub fn in_view(&self, bearing: f64, pan: f64) -> bool {
        wrap_angle(bearing - pan).abs() <= self.half_fov
    }
    /// Probability of detecting a landmark in view at `distance` \[mm\].
    pub fn detection_probability(&self, distance: f64) -> f64 {
        if distance <= self.near_range {
            self.near_probability
        } else if distance <= self.far_range {
            self.far_probability
        } else {
            0.0
        }
    }
    /// Time between consecutive frames of an action \[s\].
    pub fn frame_period(&self, action_duration: f64) -> f64 {
        action_duration / self.frames_per_action as f64
    }
}

/// The ball and the keeper problem's ball-related limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ball {
    /// Ball radius \[mm\].
    pub radius: f64,
    /// Closer than this the ball is touched carelessly (out of the domain) \[mm\].
    pub touch_distance: f64,
    /// At or beyond this distance the ball is *invisible* for the keeper problem \[mm\].
    pub invisible_distance: f64,
    /// Beyond this |bearing| the ball is *invisible* for the keeper problem \[rad\].
    pub invisible_bearing: f64,
}

/// The checked world. Build it with [`WorldConfig::check`]; every part is valid.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    /// Walls, goals, free space.
    pub field: Field,
    /// Landmarks with unique identities, in configuration order.
    pub landmarks: Vec<Landmark>,
    /// The walking actions.
    pub actions: ActionSet,
    /// Motion noise of one action.
    pub noise: MotionNoise,
    /// Duration of one action \[s\].
    pub action_duration: f64,
    /// Camera and head.
    pub camera: Camera,
    /// Ball geometry and visibility limits.
    pub ball: Ball,
    /// What the simulated robot does at a wall: stop for the rest of the action (default) or
    /// slide along it (the motion into the wall is blocked, the rest continues).
    pub collision: CollisionModel,
    /// The match: ball physics, attacker and the keeper's ball tracker (checked; only the
    /// match simulation reads it).
    pub play: crate::PlayConfig,
    /// The map, when the world is on an occupancy-grid map ([`World::on_map`]): free space,
    /// collisions and sensing then come from it (a lidar instead of the camera's landmarks),
    /// and the field is not used. `None` for the keeper field.
    pub map: Option<std::sync::Arc<crate::MapWorld>>,
    pub(crate) config: WorldConfig,
}

impl World {
    /// The configuration this world was checked from (to print or save it).
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }
    /// This world on `map`: the same actions, noise and timing; free space, collisions and
    /// sensing from the map.
    pub fn on_map(mut self, map: crate::MapWorld) -> Self {
        self.map = Some(std::sync::Arc::new(map));
        self
    }
    /// Whether the robot may stand at `pose`: the map's free space when the world is on a
    /// map, the field's otherwise ([`Field::is_pose_free`](crate::Field::is_pose_free)).
    #[inline]
    pub fn is_pose_free(&self, pose: &Pose) -> bool {
        match &self.map {
            Some(m) => m.is_pose_free(pose),
            None => self.field.is_pose_free(pose),
        }
    }
    /// A free pose drawn uniformly (from the map's free space when on a map; the centre of
    /// the map's bounds if the map has none, which [`is_pose_free`](Self::is_pose_free) refuses).
    pub fn sample_free_pose<R: rand::Rng + ?Sized>(&self, rng: &mut R) -> Pose {
        match &self.map {
            Some(m) => m.sample_free_pose(rng).unwrap_or(Pose::new(
                m.map.origin()[0] * 1000.0,
                m.map.origin()[1] * 1000.0,
                0.0,
            )),
            None => self.field.sample_free_pose(rng),
        }
    }
    /// Index of the landmark named `name`.
    pub fn landmark_index(&self, name: &str) -> Option<usize> {
        self.landmarks.iter().position(|l| l.name == name)
    }
}

impl Default for World {
    fn default() -> Self {
        WorldConfig::default()
            .check()
            .expect("the default world configuration is valid")
    }
}

/// Bearing \[rad, wrapped\] in the robot frame of the own goal mouth centre (2100, 0 by default).
pub fn goal_bearing(pose: &Pose, world: &World) -> f64 {
    let (gx, gy) = world.field.own_goal_mouth();
    wrap_angle((gy - pose.y).atan2(gx - pose.x) - pose.theta)
}
