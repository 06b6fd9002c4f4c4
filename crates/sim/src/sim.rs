//! The world simulator: true pose, actions with motion noise, collisions, head and camera.

use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use rtqmdp_world::{CollisionModel, Motion, Pose, Rng64, Scan, World, rng_from_seed, wrap_angle};
use rtqmdp_world::{Detection, Odometry, Target};
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::play::Play;

/// Where the keeper's head controller wants the ball during the coming action: its position
/// \[mm\] and velocity \[mm/s\] in the robot frame at the action's start (the keeper's ball
/// estimate). The head follows the point predicted by constant velocity and the commanded
/// motion, within the pan limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeadAim {
    /// Forward \[mm\].
    pub x: f64,
    /// Left \[mm\].
    pub y: f64,
    /// Forward velocity \[mm/s\].
    pub vx: f64,
    /// Leftward velocity \[mm/s\].
    pub vy: f64,
}

/// Where the head points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeadMode {
    /// Continuous triangle-wave panning (`camera.pan_amplitude`, `camera.pan_speed`).
    #[default]
    Pan,
    /// Point at the ball while it can be brought into view (its true bearing within
    /// ±(pan amplitude + half field of view)), pan otherwise. Uses the true ball bearing, as
    /// if the head tracked the ball perfectly.
    TrackBall,
}

/// One camera frame, handed to the caller during [`Simulator::step`].
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
    /// Simulated time at the frame \[s\].
    pub t_s: f64,
    /// Index of this frame within its action, `0..frames_per_action`.
    pub index: usize,
    /// Commanded motion since the previous frame (what odometry reports; zero when standing
    /// still), with the fraction of an action it covers.
    pub odometry: Odometry,
    /// Head pan angle \[rad\] in the robot frame.
    pub pan: f64,
    /// True pose at the frame (for evaluation only).
    pub true_pose: Pose,
    /// Detections of this frame (landmarks in index order, then the ball).
    pub detections: &'a [Detection],
    /// True ball position in the field frame \[mm\] (for evaluation only), if any.
    pub ball: Option<(f64, f64)>,
    /// Total wall collisions so far.
    pub collisions: u64,
    /// The lidar scan taken at this frame, on a map world (at the lidar's rate: not every
    /// frame has one); `None` on the keeper field.
    pub scan: Option<&'a Scan>,
    /// Whether a wall stopped the robot during this frame's motion (from the colliding frame
    /// to the end of its action): what a bumper reports. The map filters use it
    /// (`docs/world.md`, "Recovery and global localisation on a map, revised").
    pub blocked: bool,
}

/// What one action did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// The realised (noisy) displacement drawn for the action (before any collision).
    pub realised: Motion,
    /// Whether the robot hit a wall during the action (at most one collision is counted per
    /// action). With [`CollisionModel::Stop`] it stayed there for the rest of the action; with
    /// [`CollisionModel::Slide`] it slid along the wall.
    pub collided: bool,
    /// True pose at the end of the action.
    pub pose: Pose,
}

/// The simulated world. Reproducible: the same world, start, seed and calls give the same run.
///
/// Random streams (from [`rng_from_seed`]): 0 = motion noise, 1 = camera. A filter run beside
/// the simulator should use another stream.
#[derive(Debug, Clone)]
pub struct Simulator {
    world: World,
    pose: Pose,
    t: f64,
    motion_rng: Rng64,
    camera_rng: Rng64,
    collisions: u64,
    head: HeadMode,
    ball: Option<(f64, f64)>,
    detections: Vec<Detection>,
    play: Option<Box<Play>>,
    aim: Option<HeadAim>,
    scan: Scan,
    next_scan_t: f64,
}

impl Simulator {
    /// A simulator at `start` (must be free) at time 0.
    pub fn new(world: &World, start: Pose, seed: u64) -> Result<Self, SimError> {
        if !start.is_finite() || !world.is_pose_free(&start) {
            return Err(SimError::NotFree {
                x: start.x,
                y: start.y,
            });
        }
        Ok(Simulator {
            world: world.clone(),
            pose: start,
            t: 0.0,
            motion_rng: rng_from_seed(seed, 0),
            camera_rng: rng_from_seed(seed, 1),
            collisions: 0,
            head: HeadMode::Pan,
            ball: None,
            detections: Vec::with_capacity(world.landmarks.len() + 1),
            play: None,
            aim: None,
            scan: Scan::default(),
            next_scan_t: 0.0,
        })
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }
    /// True pose.
    pub fn pose(&self) -> Pose {
        self.pose
    }
    /// Simulated time \[s\].
    pub fn time(&self) -> f64 {
        self.t
    }
    /// Wall collisions so far (at most one per action).
    pub fn collisions(&self) -> u64 {
        self.collisions
    }
    /// The ball position in the field frame \[mm\], if any.
    pub fn ball(&self) -> Option<(f64, f64)> {
        self.ball
    }
    /// Puts a static ball at `(x, y)` \[mm\] in the field frame, or removes it. (While a
    /// match is set, the match moves the ball every frame.)
    pub fn set_ball(&mut self, ball: Option<(f64, f64)>) {
        self.ball = ball;
    }
    /// Sets a match (ball physics, attacker, referee) that moves the ball every frame, or
    /// removes it.
    pub fn set_play(&mut self, play: Option<Play>) {
        self.play = play.map(Box::new);
        if let Some(p) = &self.play {
            let b = p.ball();
            self.ball = Some((b.x, b.y));
        }
    }
    /// The match, if one is set.
    pub fn play(&self) -> Option<&Play> {
        self.play.as_deref()
    }
    /// The keeper secured the ball: the match restarts play now ([`Play::secure`]).
    pub fn secure_ball(&mut self) {
        if let Some(p) = self.play.as_deref_mut() {
            p.secure(self.t);
            let b = p.ball();
            self.ball = Some((b.x, b.y));
        }
    }
    /// Ends the match: open shots get their outcome ([`Play::finish`]).
    pub fn finish_play(&mut self) {
        if let Some(p) = self.play.as_deref_mut() {
            p.finish();
        }
    }
    /// Points the head at a ball estimate for the coming action (`None`: the head mode
    /// decides, [`HeadMode`]).
    pub fn aim_head(&mut self, aim: Option<HeadAim>) {
        self.aim = aim;
    }
    /// Sets the head mode.
    pub fn set_head(&mut self, head: HeadMode) {
        self.head = head;
    }
    /// Moves the robot to `pose` without telling odometry (the kidnapped robot).
    pub fn kidnap(&mut self, pose: Pose) -> Result<(), SimError> {
        if !pose.is_finite() || !self.world.is_pose_free(&pose) {
            return Err(SimError::NotFree {
                x: pose.x,
                y: pose.y,
            });
        }
        self.pose = pose;
        Ok(())
    }

    /// Head pan \[rad\] at time `t` for the current true pose.
    pub fn pan_at(&self, t: f64) -> f64 {
        let cam = &self.world.camera;
        if let (HeadMode::TrackBall, Some((bx, by))) = (self.head, self.ball) {
            let (b, _) = self.pose.bearing_distance(bx, by);
            if b.abs() <= cam.pan_amplitude + cam.half_fov {
                return b.clamp(-cam.pan_amplitude, cam.pan_amplitude);
            }
        }
        cam.pan_angle(t)
    }

    /// The pan \[rad\] that points the camera at `aim` predicted `tau` seconds into the action,
    /// seen from the commanded pose after progress `s` of `nominal` (the head controller knows
    /// only the commanded motion), within ±`pan_amplitude`.
    fn aimed_pan(&self, aim: &HeadAim, nominal: &Motion, s: f64, tau: f64) -> f64 {
        let m = scale(nominal, s);
        let (px, py) = (aim.x + aim.vx * tau - m.dx, aim.y + aim.vy * tau - m.dy);
        let (sn, cs) = m.dtheta.sin_cos();
        let (qx, qy) = (cs * px + sn * py, -sn * px + cs * py);
        let amp = self.world.camera.pan_amplitude;
        qy.atan2(qx).clamp(-amp, amp)
    }

    /// Runs one action (`None` = stand still for one action's duration), calling `on_frame`
    /// for each of the `camera.frames_per_action` frames, evenly spaced, the last at the end.
    ///
    /// The realised displacement is drawn once from the motion noise; the robot follows
    /// `start.compose(s · realised)` for progress `s ∈ [0, 1]`. When the next frame's pose is
    /// not free the robot moves to the last free point of the path (bisection) and one
    /// collision is counted (at most one per action). Then, by `world.collision`:
    ///
    /// - [`CollisionModel::Stop`]: it stays there for the rest of the action.
    /// - [`CollisionModel::Slide`]: it keeps stepping. For the rest of the colliding frame's
    ///   displacement it moves by that displacement's field-frame x component alone or its y
    ///   component alone, whichever ends free (the longer if both; it stays if neither). Each
    ///   later frame it takes the path's per-frame step (robot frame) from where it is: the
    ///   whole step if that ends free, else up to the wall and then the same x-or-y rule for
    ///   the rest. So the motion into a wall is blocked while the component along the wall
    ///   and the turn continue. The side and end walls are axis-aligned; near a 45° corner cut
    ///   neither component may be free and the robot then simply stops (still turning).
    ///
    /// Odometry always reports the commanded motion.
    ///
    /// # Panics
    /// When `action` is out of range.
    pub fn step<F: FnMut(&Frame<'_>)>(
        &mut self,
        action: Option<usize>,
        mut on_frame: F,
    ) -> StepOutcome {
        let nominal = action
            .map(|a| self.world.actions.get(a).motion)
            .unwrap_or(Motion::ZERO);
        let realised = match action {
            Some(_) => self.world.noise.sample(&nominal, &mut self.motion_rng),
            None => Motion::ZERO,
        };
        let start = self.pose;
        let k = self.world.camera.frames_per_action;
        let dt = self.world.camera.frame_period(self.world.action_duration);
        let t0 = self.t;
        let slide = self.world.collision == CollisionModel::Slide;
        let mut stuck = false;
        let mut last_s = 0.0;
        for i in 0..k {
            let s = (i + 1) as f64 / k as f64;
            if stuck && slide {
                // after the collision: this frame's increment of the path, in the robot frame
                let m = realised.segment(i as f64 / k as f64, s);
                self.pose = advance(&self.world, self.pose, &m);
            } else if !stuck && action.is_some() {
                let next = start.compose(&scale(&realised, s));
                if self.world.is_pose_free(&next) {
                    self.pose = next;
                    last_s = s;
                } else {
                    let (mut lo, mut hi) = (last_s, s);
                    for _ in 0..20 {
                        let mid = 0.5 * (lo + hi);
                        if self
                            .world
                            .is_pose_free(&start.compose(&scale(&realised, mid)))
                        {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    self.pose = start.compose(&scale(&realised, lo));
                    stuck = true;
                    self.collisions += 1;
                    if slide {
                        self.pose = slide_to(&self.world, self.pose, &next);
                    }
                }
            }
            self.t = t0 + (i + 1) as f64 * dt;
            if let Some(p) = self.play.as_deref_mut() {
                p.advance(self.t, dt, &self.pose);
                let b = p.ball();
                self.ball = Some((b.x, b.y));
            }
            let pan = match self.aim {
                Some(aim) => self.aimed_pan(&aim, &nominal, s, (i + 1) as f64 * dt),
                None => self.pan_at(self.t),
            };
            let scanned = self.observe(pan);
            let frame = Frame {
                t_s: self.t,
                index: i,
                odometry: Odometry {
                    delta: nominal.segment(i as f64 / k as f64, s),
                    fraction: 1.0 / k as f64,
                },
                pan,
                true_pose: self.pose,
                detections: &self.detections,
                ball: self.ball,
                collisions: self.collisions,
                scan: scanned.then_some(&self.scan),
                blocked: stuck,
            };
            on_frame(&frame);
        }
        self.t = t0 + self.world.action_duration;
        StepOutcome {
            realised,
            collided: stuck,
            pose: self.pose,
        }
    }

    /// Fills `self.detections` for the current pose and head pan. Landmarks and the ball are
    /// detected alike: inside the field of view, with probability `near_probability` up to
    /// `near_range` and `far_probability` up to `far_range`; bearing + N(0, σ_b²), distance
    /// × (1 + N(0, ratio²)). (The spec's "the ball is seen the same way" is read as the same
    /// detection probabilities and noise.)
    ///
    /// On a map world there are no landmarks: a lidar scan is taken instead whenever the
    /// lidar's period has passed since the last one (the first at time 0 or the first frame);
    /// returns whether this frame has one.
    fn observe(&mut self, pan: f64) -> bool {
        self.detections.clear();
        if let Some(m) = &self.world.map {
            if self.t + 1e-9 < self.next_scan_t {
                return false;
            }
            let period = 1.0 / m.lidar.config().rate_hz;
            while self.next_scan_t <= self.t + 1e-9 {
                self.next_scan_t += period;
            }
            let pose = rtqmdp_world::MapWorld::in_metres(&self.pose);
            m.lidar.scan(
                m.space.grid(),
                pose,
                &mut self.camera_rng,
                &mut self.scan.ranges,
            );
            return true;
        }
        let cam = self.world.camera;
        let rng = &mut self.camera_rng;
        let pose = self.pose;
        let mut detect = |target: Target, x: f64, y: f64, out: &mut Vec<Detection>| {
            let (b, d) = pose.bearing_distance(x, y);
            if !cam.in_view(b, pan) {
                return;
            }
            let p = cam.detection_probability(d);
            if p <= 0.0 || rng.random::<f64>() >= p {
                return;
            }
            let nb: f64 = StandardNormal.sample(&mut *rng);
            let nd: f64 = StandardNormal.sample(&mut *rng);
            out.push(Detection {
                target,
                bearing: wrap_angle(b + cam.bearing_sigma * nb),
                distance: d * (1.0 + cam.distance_sigma_ratio * nd),
            });
        };
        for (i, l) in self.world.landmarks.iter().enumerate() {
            detect(Target::Landmark(i), l.x, l.y, &mut self.detections);
        }
        if let Some((bx, by)) = self.ball {
            detect(Target::Ball, bx, by, &mut self.detections);
        }
        false
    }
}

#[inline]
fn scale(m: &Motion, s: f64) -> Motion {
    Motion::new(m.dx * s, m.dy * s, m.dtheta * s)
}

/// Bisection steps when looking for the last free point of a straight move.
const BISECTION_STEPS: usize = 20;

/// The rest of a blocked move under [`CollisionModel::Slide`]: from the free pose `from`
/// (pressed against a wall) towards `target`, the field-frame displacement with only its x
/// component or only its y component, whichever lands on a free position (the longer when
/// both do); the robot stays where it is when neither does. The walls are axis-aligned except
/// the 45° corner cuts, so this blocks exactly the motion into a side or end wall; at a corner
/// cut both parts may be blocked and the robot then stops. The heading always becomes
/// `target.theta`: whether a pose is free depends only on its position (the robot is a disc),
/// so the turn is never blocked.
fn slide_to(field: &World, from: Pose, target: &Pose) -> Pose {
    let (ex, ey) = (target.x - from.x, target.y - from.y);
    let along_x = Pose {
        x: from.x + ex,
        y: from.y,
        theta: target.theta,
    };
    let along_y = Pose {
        x: from.x,
        y: from.y + ey,
        theta: target.theta,
    };
    match (field.is_pose_free(&along_x), field.is_pose_free(&along_y)) {
        (true, true) => {
            if ex.abs() >= ey.abs() {
                along_x
            } else {
                along_y
            }
        }
        (true, false) => along_x,
        (false, true) => along_y,
        (false, false) => Pose {
            x: from.x,
            y: from.y,
            theta: target.theta,
        },
    }
}

/// One frame's step `m` (robot frame) from the free pose `from` under
/// [`CollisionModel::Slide`]: the full step when it ends free; otherwise the straight move to
/// the last free point (bisection), then [`slide_to`] for the rest. Always returns a free pose.
fn advance(field: &World, from: Pose, m: &Motion) -> Pose {
    let target = from.compose(m);
    if field.is_pose_free(&target) {
        return target;
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..BISECTION_STEPS {
        let mid = 0.5 * (lo + hi);
        if field.is_pose_free(&from.compose(&scale(m, mid))) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let contact = if lo > 0.0 {
        from.compose(&scale(m, lo))
    } else {
        from
    };
    slide_to(field, contact, &target)
}
