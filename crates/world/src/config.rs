//! The unchecked, serialisable world configuration with the spec's defaults, and its check.

use crate::field::Field;
use crate::geometry::Motion;
use crate::model::{Action, ActionSet, Ball, Camera, Landmark, MotionNoise, World};
use serde::{Deserialize, Serialize};

/// Why a [`WorldConfig`] was rejected. Every variant names the offending field path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorldError {
    /// A number is out of range (or NaN / infinite).
    #[error("{path}: expected {expected}, found {found}")]
    Invalid {
        /// Field path, e.g. `actions[3].dx`.
        path: String,
        /// What was expected, e.g. `a finite number > 0`.
        expected: String,
        /// The value found.
        found: String,
    },
    /// A name appears twice.
    #[error("{path}: duplicate name {name:?} (names must be unique)")]
    Duplicate {
        /// Field path of the second occurrence, e.g. `landmarks[4].name`.
        path: String,
        /// The duplicated name.
        name: String,
    },
    /// An action does not move the robot.
    #[error(
        "{path}: action {name:?} has no motion (dx = dy = dtheta = 0); standing still is not an action"
    )]
    NoMotion {
        /// Field path, e.g. `actions[7]`.
        path: String,
        /// The action's name.
        name: String,
    },
    /// An action has no y-mirrored counterpart in the set.
    #[error("{path}: action {name:?} has no y-mirrored action (dx, -dy, -dtheta) in the set")]
    NoMirror {
        /// Field path, e.g. `actions[7]`.
        path: String,
        /// The action's name.
        name: String,
    },
    /// A list that must not be empty is empty.
    #[error("{path}: expected at least one entry")]
    Empty {
        /// Field path, e.g. `actions`.
        path: String,
    },
}

/// Field geometry \[mm\] (section `[field]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FieldConfig {
    /// Wall at `x = ±half_length` \[mm\] (2100).
    pub half_length: f64,
    /// Wall at `y = ±half_width` \[mm\] (1350).
    pub half_width: f64,
    /// Leg of the triangles cutting the corners \[mm\] (300: outside when |x| + |y| > 3150).
    pub corner_cut: f64,
    /// Half width of a goal mouth \[mm\] (300).
    pub goal_half_width: f64,
    /// Depth of a goal box behind the mouth \[mm\] (300).
    pub goal_depth: f64,
    /// Radius of the robot disc for collisions \[mm\] (77: half the ERS-210's 154 mm body
    /// width, the largest disc consistent with the paper's Fig. 6 starts; `docs/world.md`).
    pub robot_radius: f64,
}

impl Default for FieldConfig {
    fn default() -> Self {
        FieldConfig {
            half_length: 2100.0,
            half_width: 1350.0,
            corner_cut: 300.0,
            goal_half_width: 300.0,
            goal_depth: 300.0,
            robot_radius: 77.0,
        }
    }
}

/// A landmark (entry of `[[landmarks]]`), position in mm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandmarkConfig {
    /// Unique name; `ball` is reserved.
    pub name: String,
    /// x \[mm\].
    pub x: f64,
    /// y \[mm\].
    pub y: f64,
}

/// An action (entry of `[[actions]]`): displacement per action in the robot frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionConfig {
    /// Unique name.
    pub name: String,
    /// Forward \[mm\].
    pub dx: f64,
    /// Left \[mm\].
    pub dy: f64,
    /// Counter-clockwise turn \[deg\].
    pub dtheta: f64,
}

/// Motion noise (section `[motion_noise]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionNoiseConfig {
    /// σ of the multiplicative error per axis (0.1).
    pub scale_sigma: f64,
    /// σ of the additive error on dx and dy \[mm\] (5; the spec's "N(0, 5 mm²)" read as σ = 5 mm).
    pub add_sigma_xy: f64,
    /// σ of the additive error on dθ \[deg\] (2; "N(0, 2°²)" read as σ = 2°).
    pub add_sigma_theta: f64,
}

impl Default for MotionNoiseConfig {
    fn default() -> Self {
        MotionNoiseConfig {
            scale_sigma: 0.1,
            add_sigma_xy: 5.0,
            add_sigma_theta: 2.0,
        }
    }
}

/// Camera and head (section `[camera]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Nominal frame rate \[Hz\] (25).
    pub frame_rate_hz: f64,
    /// Frames per action (12), evenly spaced over the action, the last at its end; must not
    /// exceed `frame_rate_hz × action_duration`.
    pub frames_per_action: usize,
    /// Pan amplitude of the head's triangle wave \[deg\] (80).
    pub pan_amplitude: f64,
    /// Pan speed \[deg/s\] (100).
    pub pan_speed: f64,
    /// Horizontal field of view \[deg\] (57.6, i.e. ±28.8° about the pan direction).
    pub fov: f64,
    /// Near range \[mm\] (3000).
    pub near_range: f64,
    /// Detection probability up to the near range (0.9).
    pub near_probability: f64,
    /// Far range \[mm\] (5000), never detected beyond.
    pub far_range: f64,
    /// Detection probability between near and far range (0.6).
    pub far_probability: f64,
    /// σ of the bearing of a detection \[deg\] (5).
    pub bearing_sigma: f64,
    /// σ of the distance of a detection, as a fraction of the distance (0.15).
    pub distance_sigma_ratio: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            frame_rate_hz: 25.0,
            frames_per_action: 12,
            pan_amplitude: 80.0,
            pan_speed: 100.0,
            fov: 57.6,
            near_range: 3000.0,
            near_probability: 0.9,
            far_range: 5000.0,
            far_probability: 0.6,
            bearing_sigma: 5.0,
            distance_sigma_ratio: 0.15,
        }
    }
}

/// Ball (section `[ball]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BallConfig {
    /// Ball radius \[mm\] (42).
    pub radius: f64,
    /// Closer than this the ball is touched carelessly \[mm\] (120).
    pub touch_distance: f64,
    /// The ball is invisible (keeper problem) at or beyond this distance \[mm\] (2020).
    pub invisible_distance: f64,
    /// The ball is invisible (keeper problem) beyond this |bearing| \[deg\] (92).
    pub invisible_bearing: f64,
}

impl Default for BallConfig {
    fn default() -> Self {
        BallConfig {
            radius: 42.0,
            touch_distance: 120.0,
            invisible_distance: 2020.0,
            invisible_bearing: 92.0,
        }
    }
}

/// What the simulated robot does when its motion would take it into a wall (key `collision`
/// at the top level of the world configuration: `"stop"` or `"slide"`).
///
/// Either way at most one collision is counted per action and odometry reports the commanded
/// motion. Only the simulator uses this; the MDP's transition model is not affected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CollisionModel {
    /// The robot stops at the last free point of its path and stays there for the rest of the
    /// action (the default).
    #[default]
    Stop,
    /// A legged robot keeps stepping: the motion into the wall is blocked, the rest (the
    /// component along the wall, and the turn) continues. Near a 45° corner cut the robot may
    /// simply stop.
    Slide,
}

/// The whole world as an editable, serialisable configuration (TOML). Lengths in mm, angles in
/// degrees, times in seconds. `Default` is `docs/world.md`. Turn it into a [`World`] with
/// [`WorldConfig::check`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldConfig {
    /// Field geometry.
    pub field: FieldConfig,
    /// Duration of one action \[s\] (0.5).
    pub action_duration: f64,
    /// What the simulated robot does at a wall: `"stop"` (default; it stops for the rest of
    /// the action) or `"slide"` (the motion into the wall is blocked, the rest continues).
    /// Optional, so configurations written before it existed still load.
    #[serde(default)]
    pub collision: CollisionModel,
    /// Motion noise.
    pub motion_noise: MotionNoiseConfig,
    /// Camera and head.
    pub camera: CameraConfig,
    /// Ball.
    pub ball: BallConfig,
    /// The localisers' section (`[filter]`; `[world.filter]` in a task configuration),
    /// carried unread: the filter crate owns its keys and checks them
    /// (`rtqmdp_filter::FilterSettings`, documented in `docs/world.md`). Empty: every default.
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    pub filter: toml::Table,
    /// The match: ball physics, attacker, the keeper's ball tracker. Optional, so
    /// configurations written before it existed still load.
    #[serde(default)]
    pub play: crate::PlayConfig,
    /// Landmarks with unique identities.
    pub landmarks: Vec<LandmarkConfig>,
    /// The walking actions, in index order.
    pub actions: Vec<ActionConfig>,
}

/// The 40 walking actions of `docs/world.md`: (name, dx mm, dy mm, dθ deg).
pub const DEFAULT_ACTIONS: [(&str, f64, f64, f64); 40] = [
    ("F100", 100.0, 0.0, 0.0),
    ("B100", -100.0, 0.0, 0.0),
    ("L80", 0.0, 80.0, 0.0),
    ("R80", 0.0, -80.0, 0.0),
    ("FL70", 70.0, 70.0, 0.0),
    ("FR70", 70.0, -70.0, 0.0),
    ("BL70", -70.0, 70.0, 0.0),
    ("BR70", -70.0, -70.0, 0.0),
    ("TL30", 0.0, 0.0, 30.0),
    ("TR30", 0.0, 0.0, -30.0),
    ("F100L15", 100.0, 0.0, 15.0),
    ("F100R15", 100.0, 0.0, -15.0),
    ("F70L30", 70.0, 0.0, 30.0),
    ("F70R30", 70.0, 0.0, -30.0),
    ("B70L15", -70.0, 0.0, 15.0),
    ("B70R15", -70.0, 0.0, -15.0),
    ("L60R20", 0.0, 60.0, -20.0),
    ("R60L20", 0.0, -60.0, 20.0),
    ("L60L20", 0.0, 60.0, 20.0),
    ("R60R20", 0.0, -60.0, -20.0),
    ("F50", 50.0, 0.0, 0.0),
    ("F25", 25.0, 0.0, 0.0),
    ("B50", -50.0, 0.0, 0.0),
    ("B25", -25.0, 0.0, 0.0),
    ("L40", 0.0, 40.0, 0.0),
    ("R40", 0.0, -40.0, 0.0),
    ("FL35", 35.0, 35.0, 0.0),
    ("FR35", 35.0, -35.0, 0.0),
    ("BL35", -35.0, 35.0, 0.0),
    ("BR35", -35.0, -35.0, 0.0),
    ("TL15", 0.0, 0.0, 15.0),
    ("TR15", 0.0, 0.0, -15.0),
    ("TL8", 0.0, 0.0, 8.0),
    ("TR8", 0.0, 0.0, -8.0),
    ("F50L15", 50.0, 0.0, 15.0),
    ("F50R15", 50.0, 0.0, -15.0),
    ("L30R10", 0.0, 30.0, -10.0),
    ("R30L10", 0.0, -30.0, 10.0),
    ("B50L30", -50.0, 0.0, 30.0),
    ("B50R30", -50.0, 0.0, -30.0),
];

/// The eight landmarks of `docs/world.md`: six beacons and the two goal mouths.
pub const DEFAULT_LANDMARKS: [(&str, f64, f64); 8] = [
    ("beacon_own_left", 2200.0, 1450.0),
    ("beacon_own_right", 2200.0, -1450.0),
    ("beacon_centre_left", 0.0, 1450.0),
    ("beacon_centre_right", 0.0, -1450.0),
    ("beacon_opp_left", -2200.0, 1450.0),
    ("beacon_opp_right", -2200.0, -1450.0),
    ("goal_own", 2100.0, 0.0),
    ("goal_opp", -2100.0, 0.0),
];

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig {
            field: FieldConfig::default(),
            action_duration: 0.5,
            collision: CollisionModel::Stop,
            motion_noise: MotionNoiseConfig::default(),
            camera: CameraConfig::default(),
            ball: BallConfig::default(),
            filter: toml::Table::new(),
            play: crate::PlayConfig::default(),
            landmarks: DEFAULT_LANDMARKS
                .iter()
                .map(|&(n, x, y)| LandmarkConfig {
                    name: n.to_string(),
                    x,
                    y,
                })
                .collect(),
            actions: DEFAULT_ACTIONS
                .iter()
                .map(|&(n, dx, dy, dt)| ActionConfig {
                    name: n.to_string(),
                    dx,
                    dy,
                    dtheta: dt,
                })
                .collect(),
        }
    }
}

/// Largest accepted motion-noise σ (each of `scale_sigma`, `add_sigma_xy` \[mm\],
/// `add_sigma_theta` \[deg\]).
const MAX_NOISE_SIGMA: f64 = 1e6;

/// Most particles a filter may have: 10⁷ particles take about 1 GB with the resampling
/// buffers; more is refused at the edge rather than left to abort on allocation.
pub const MAX_PARTICLES: usize = 10_000_000;

fn invalid(path: impl Into<String>, expected: &str, found: impl std::fmt::Display) -> WorldError {
    WorldError::Invalid {
        path: path.into(),
        expected: expected.to_string(),
        found: found.to_string(),
    }
}

fn finite(path: &str, v: f64) -> Result<f64, WorldError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(path, "a finite number", v))
    }
}

fn positive(path: &str, v: f64) -> Result<f64, WorldError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(path, "a finite number > 0", v))
    }
}

fn non_negative(path: &str, v: f64) -> Result<f64, WorldError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(path, "a finite number >= 0", v))
    }
}

fn probability(path: &str, v: f64) -> Result<f64, WorldError> {
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(invalid(path, "a probability in [0, 1]", v))
    }
}

impl WorldConfig {
    /// Validates everything once and builds the checked [`World`].
    ///
    /// Rejects NaN and infinities, non-positive lengths, widths and σ, probabilities outside
    /// `[0, 1]`, inconsistent field geometry (corner cuts reaching the goal mouths, a robot that
    /// does not fit through a goal mouth), empty or duplicate names, actions with no motion or
    /// without a y-mirrored counterpart, and camera timing that exceeds the frame rate.
    pub fn check(&self) -> Result<World, WorldError> {
        // field
        let f = &self.field;
        let l = positive("field.half_length", f.half_length)?;
        let w = positive("field.half_width", f.half_width)?;
        let c = non_negative("field.corner_cut", f.corner_cut)?;
        let g = positive("field.goal_half_width", f.goal_half_width)?;
        let d = non_negative("field.goal_depth", f.goal_depth)?;
        let r = positive("field.robot_radius", f.robot_radius)?;
        if c >= w.min(l) {
            return Err(invalid(
                "field.corner_cut",
                "less than half_width and half_length",
                c,
            ));
        }
        if g > w - c {
            return Err(invalid(
                "field.goal_half_width",
                "at most half_width - corner_cut (the mouth between the corner cuts)",
                g,
            ));
        }
        if r >= g {
            return Err(invalid(
                "field.robot_radius",
                "less than goal_half_width (the robot fits through a goal mouth)",
                r,
            ));
        }
        if 2.0 * r >= w {
            return Err(invalid("field.robot_radius", "less than half_width / 2", r));
        }
        let field = Field::new(l, w, c, g, d, r);
        self.play.check(g, l)?;

        let action_duration = positive("action_duration", self.action_duration)?;

        // motion noise; bounded so that a sampled motion cannot overflow to ∞ (and θ to NaN)
        let n = &self.motion_noise;
        let sigma = |path: &str, v: f64| -> Result<f64, WorldError> {
            let v = non_negative(path, v)?;
            if v > MAX_NOISE_SIGMA {
                return Err(invalid(
                    path,
                    "at most 1e6 (larger noise overflows the sampled motions)",
                    v,
                ));
            }
            Ok(v)
        };
        let noise = MotionNoise {
            scale_sigma: sigma("motion_noise.scale_sigma", n.scale_sigma)?,
            add_sigma_xy: sigma("motion_noise.add_sigma_xy", n.add_sigma_xy)?,
            add_sigma_theta: sigma("motion_noise.add_sigma_theta", n.add_sigma_theta)?.to_radians(),
        };

        // camera
        let k = &self.camera;
        let frame_rate_hz = positive("camera.frame_rate_hz", k.frame_rate_hz)?;
        if k.frames_per_action == 0 {
            return Err(invalid(
                "camera.frames_per_action",
                "at least 1",
                k.frames_per_action,
            ));
        }
        if k.frames_per_action as f64 > frame_rate_hz * action_duration + 1e-9 {
            return Err(invalid(
                "camera.frames_per_action",
                "at most frame_rate_hz × action_duration",
                k.frames_per_action,
            ));
        }
        let pan_amplitude = non_negative("camera.pan_amplitude", k.pan_amplitude)?;
        if pan_amplitude >= 180.0 {
            return Err(invalid(
                "camera.pan_amplitude",
                "less than 180 degrees",
                pan_amplitude,
            ));
        }
        let fov = positive("camera.fov", k.fov)?;
        if fov > 360.0 {
            return Err(invalid("camera.fov", "at most 360 degrees", fov));
        }
        let near_range = positive("camera.near_range", k.near_range)?;
        let far_range = positive("camera.far_range", k.far_range)?;
        if far_range < near_range {
            return Err(invalid(
                "camera.far_range",
                "at least camera.near_range",
                far_range,
            ));
        }
        let camera = Camera {
            frame_rate_hz,
            frames_per_action: k.frames_per_action,
            pan_amplitude: pan_amplitude.to_radians(),
            pan_speed: non_negative("camera.pan_speed", k.pan_speed)?.to_radians(),
            half_fov: (fov / 2.0).to_radians(),
            near_range,
            near_probability: probability("camera.near_probability", k.near_probability)?,
            far_range,
            far_probability: probability("camera.far_probability", k.far_probability)?,
            bearing_sigma: positive("camera.bearing_sigma", k.bearing_sigma)?.to_radians(),
            distance_sigma_ratio: positive("camera.distance_sigma_ratio", k.distance_sigma_ratio)?,
        };

        // ball
        let b = &self.ball;
        let ball = Ball {
            radius: positive("ball.radius", b.radius)?,
            touch_distance: non_negative("ball.touch_distance", b.touch_distance)?,
            invisible_distance: positive("ball.invisible_distance", b.invisible_distance)?,
            invisible_bearing: positive("ball.invisible_bearing", b.invisible_bearing)?
                .to_radians(),
        };
        if ball.invisible_distance <= ball.touch_distance {
            return Err(invalid(
                "ball.invisible_distance",
                "greater than ball.touch_distance",
                ball.invisible_distance,
            ));
        }

        // landmarks
        if self.landmarks.is_empty() {
            return Err(WorldError::Empty {
                path: "landmarks".into(),
            });
        }
        let mut landmarks: Vec<Landmark> = Vec::with_capacity(self.landmarks.len());
        for (i, lm) in self.landmarks.iter().enumerate() {
            let path = format!("landmarks[{i}]");
            if lm.name.trim().is_empty() {
                return Err(invalid(
                    format!("{path}.name"),
                    "a non-empty name",
                    format!("{:?}", lm.name),
                ));
            }
            if lm.name == "ball" {
                return Err(invalid(
                    format!("{path}.name"),
                    "a name other than \"ball\" (reserved)",
                    "\"ball\"",
                ));
            }
            if landmarks.iter().any(|o| o.name == lm.name) {
                return Err(WorldError::Duplicate {
                    path: format!("{path}.name"),
                    name: lm.name.clone(),
                });
            }
            landmarks.push(Landmark {
                name: lm.name.clone(),
                x: finite(&format!("{path}.x"), lm.x)?,
                y: finite(&format!("{path}.y"), lm.y)?,
            });
        }

        // actions
        if self.actions.is_empty() {
            return Err(WorldError::Empty {
                path: "actions".into(),
            });
        }
        let mut actions: Vec<Action> = Vec::with_capacity(self.actions.len());
        for (i, a) in self.actions.iter().enumerate() {
            let path = format!("actions[{i}]");
            if a.name.trim().is_empty() {
                return Err(invalid(
                    format!("{path}.name"),
                    "a non-empty name",
                    format!("{:?}", a.name),
                ));
            }
            if actions.iter().any(|o| o.name == a.name) {
                return Err(WorldError::Duplicate {
                    path: format!("{path}.name"),
                    name: a.name.clone(),
                });
            }
            let dx = finite(&format!("{path}.dx"), a.dx)?;
            let dy = finite(&format!("{path}.dy"), a.dy)?;
            let dt = finite(&format!("{path}.dtheta"), a.dtheta)?;
            if dt.abs() >= 180.0 {
                return Err(invalid(
                    format!("{path}.dtheta"),
                    "a turn of less than 180 degrees",
                    dt,
                ));
            }
            if dx == 0.0 && dy == 0.0 && dt == 0.0 {
                return Err(WorldError::NoMotion {
                    path,
                    name: a.name.clone(),
                });
            }
            actions.push(Action {
                name: a.name.clone(),
                motion: Motion::from_degrees(dx, dy, dt),
            });
        }
        let mut mirror = Vec::with_capacity(actions.len());
        for (i, a) in self.actions.iter().enumerate() {
            let j = self
                .actions
                .iter()
                .position(|b| b.dx == a.dx && b.dy == -a.dy && b.dtheta == -a.dtheta)
                .ok_or_else(|| WorldError::NoMirror {
                    path: format!("actions[{i}]"),
                    name: a.name.clone(),
                })?;
            mirror.push(j);
        }

        Ok(World {
            field,
            landmarks,
            actions: ActionSet::new(actions, mirror),
            noise,
            action_duration,
            camera,
            ball,
            collision: self.collision,
            play: self.play,
            map: None,
            config: self.clone(),
        })
    }
}
