//! Episode logs: what a closed-loop run believed and did, step by step, for replays
//! (`rtqmdp replay`, [`crate::replay`]).
//!
//! [`EpisodeRecorder`] is a [`LoopObserver`] of the one closed loop, so any run — a §3.4
//! trial, a Fig. 6 run, the soak — can record itself. The log is one JSON document
//! ([`EpisodeLog`], format `rtqmdp-episode` version 1, `docs/replay.md`): the field drawn
//! from the run's own world, the action names, and per decision the true pose, the ball,
//! the estimate, a subsample of the particles, the decision's options (Q, standard error,
//! votes), the action taken and the collisions so far.
//!
//! **Size.** Particles are kept at a stride so that at most
//! [`EpisodeRecorder::max_particles`] are stored per step (every k-th particle of the belief;
//! the belief's size and k are stored), with positions rounded to 1 mm and headings to 1°.
//! At 300 particles a 360-step trial logs about 1.6 MB of JSON.

use crate::ExperimentError;
use rtqmdp_decide::{Choice, Decision};
use rtqmdp_filter::PoseEstimate;
use rtqmdp_sim::Simulator;
use rtqmdp_sim::closed_loop::{BeliefSource, DecisionView, Flow, LoopObserver, LoopParts};
use rtqmdp_world::{Pose, World};
use serde::{Deserialize, Serialize};

/// The format name in every log.
pub const FORMAT: &str = "rtqmdp-episode";
/// The format version.
pub const VERSION: u32 = 1;

/// A landmark as drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LandmarkLog {
    /// Its name.
    pub name: String,
    /// x \[mm\].
    pub x: f64,
    /// y \[mm\].
    pub y: f64,
}

/// The field as the replay draws it, from the run's own world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldLog {
    /// The wall outline, a closed polygon \[mm\].
    pub outline: Vec<[f64; 2]>,
    /// Bounding box `[x_min, x_max, y_min, y_max]` \[mm\].
    pub bounds: [f64; 4],
    /// Robot disc radius \[mm\].
    pub robot_radius: f64,
    /// The landmarks.
    pub landmarks: Vec<LandmarkLog>,
}

impl FieldLog {
    /// The field of `world`: on a map world, the map's box (no landmarks) and the footprint's
    /// largest extent from the pose as the radius.
    pub fn of(world: &World) -> Self {
        if let Some(m) = &world.map {
            let (w, h, r) = (
                m.map.width() as f64,
                m.map.height() as f64,
                m.map.resolution(),
            );
            let [ox, oy] = m.map.origin();
            let (x0, y0, x1, y1) = (ox * 1e3, oy * 1e3, (ox + w * r) * 1e3, (oy + h * r) * 1e3);
            let radius = m
                .space
                .discs()
                .iter()
                .map(|&(off, rho)| off.abs() + rho)
                .fold(0.0, f64::max);
            return Self {
                outline: vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]],
                bounds: [x0, x1, y0, y1],
                robot_radius: radius * 1e3,
                landmarks: Vec::new(),
            };
        }
        let f = &world.field;
        let (x0, x1, y0, y1) = f.bounds();
        Self {
            outline: f.outline().iter().map(|&(x, y)| [x, y]).collect(),
            bounds: [x0, x1, y0, y1],
            robot_radius: f.robot_radius(),
            landmarks: world
                .landmarks
                .iter()
                .map(|l| LandmarkLog {
                    name: l.name.clone(),
                    x: l.x,
                    y: l.y,
                })
                .collect(),
        }
    }
}

/// An occupancy-grid map as the replay draws it (runs on a map world only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapLog {
    /// Cells along x.
    pub width: usize,
    /// Cells along y.
    pub height: usize,
    /// Cell size \[mm\].
    pub resolution: f64,
    /// The lower-left corner \[mm\].
    pub origin: [f64; 2],
    /// The cells row by row from the top row (largest y) down, x fastest within a row, as
    /// run-length pairs `code, count` flattened: code 0 free, 1 occupied, 2 unknown.
    pub runs: Vec<u32>,
    /// The pose the steps' `scan` endpoints are drawn from (`"the true pose"` in a simulated
    /// run, `"the estimate"` for a recording).
    #[serde(default = "true_pose")]
    pub scan_from: String,
}

fn true_pose() -> String {
    "the true pose".into()
}

impl MapLog {
    /// The map of a map world (`None` on the keeper field).
    pub fn of(world: &World) -> Option<Self> {
        let m = &world.map.as_ref()?.map;
        let (w, h) = (m.width(), m.height());
        let mut runs: Vec<u32> = Vec::new();
        for iy in (0..h).rev() {
            for ix in 0..w {
                let code = match m.get(ix, iy) {
                    rtqmdp_map::Occupancy::Free => 0,
                    rtqmdp_map::Occupancy::Occupied => 1,
                    rtqmdp_map::Occupancy::Unknown => 2,
                };
                match runs.len() {
                    n if n >= 2 && runs[n - 2] == code => runs[n - 1] += 1,
                    _ => runs.extend([code, 1]),
                }
            }
        }
        let [ox, oy] = m.origin();
        Some(Self {
            width: w,
            height: h,
            resolution: m.resolution() * 1e3,
            origin: [ox * 1e3, oy * 1e3],
            runs,
            scan_from: true_pose(),
        })
    }
}

/// What a replay needs to draw a scan: the lidar's beam angles \[rad\], its mount
/// `[x m, y m, yaw rad]` on the robot and its maximum range \[m\].
pub(crate) struct ScanGeometry {
    angles: Vec<f64>,
    mount: [f64; 3],
    max_range: f64,
}

impl ScanGeometry {
    /// The geometry of `lidar`.
    pub(crate) fn of(lidar: &rtqmdp_map::Lidar) -> Self {
        Self {
            angles: lidar.angles().to_vec(),
            mount: lidar.config().offset,
            max_range: lidar.max_range(),
        }
    }

    /// The endpoints of the returns of `ranges` \[m\] (beams short of the maximum range) seen
    /// from `pose` (mm, rad), as `[x, y]` pairs in mm, rounded.
    pub(crate) fn endpoints(&self, pose: &Pose, ranges: impl Iterator<Item = f64>) -> Vec<i32> {
        let (s, c) = pose.theta.sin_cos();
        // the laser's position in mm
        let lx = pose.x + 1e3 * (self.mount[0] * c - self.mount[1] * s);
        let ly = pose.y + 1e3 * (self.mount[0] * s + self.mount[1] * c);
        let mut out = Vec::with_capacity(2 * self.angles.len());
        for (r, &a) in ranges.zip(&self.angles) {
            if r.is_finite() && r > 0.0 && r < self.max_range {
                let t = pose.theta + self.mount[2] + a;
                out.push((lx + 1e3 * r * t.cos()).round() as i32);
                out.push((ly + 1e3 * r * t.sin()).round() as i32);
            }
        }
        out
    }
}

/// One option of a decision: `[name, Q, standard error, votes]` ("stand" = standing still);
/// a number that is not finite (no standard error from one particle, no votes from a
/// baseline) is `None` (`null` in the JSON).
pub type OptionLog = (String, Option<f64>, Option<f64>, Option<f64>);

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// One decision.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecisionLog {
    /// The choice (an action name, or "stand").
    pub choice: String,
    /// Its value (`None` when not finite).
    pub value: Option<f64>,
    /// Every option considered, best first.
    pub options: Vec<OptionLog>,
}

/// One step: the state before the decision, the decision, and what the action did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepLog {
    /// Simulated time at the decision \[s\].
    pub t: f64,
    /// True pose `[x mm, y mm, θ deg]`.
    pub truth: [f64; 3],
    /// The ball on the field `[x, y]` \[mm\], if any.
    pub ball: Option<[f64; 2]>,
    /// The estimate `[x, y, θ deg, std x, std y, std θ deg]` (`None` for a belief without
    /// usable weights).
    pub estimate: Option<[f64; 6]>,
    /// Particles in the belief.
    pub n_particles: usize,
    /// Every `stride`-th particle as `[x, y, θ]` triples, mm and degrees, rounded.
    pub particles: Vec<i32>,
    /// The stride of `particles`.
    pub stride: usize,
    /// The decision, or `None` when the belief was refused (the robot stood still).
    pub decision: Option<DecisionLog>,
    /// The action taken (a name, or "stand").
    pub action: String,
    /// Wall collisions after the action.
    pub collisions: u64,
    /// On a map world: the endpoints of the latest lidar scan's returns (beams short of the
    /// maximum range) from the true pose at that scan, as `[x, y]` pairs in mm, rounded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scan: Option<Vec<i32>>,
}

/// A whole episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeLog {
    /// [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// What the run was (shown as the page title).
    pub title: String,
    /// The field (on a map world, the map's box).
    pub field: FieldLog,
    /// The map, on a map world (drawn instead of the field's outline).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map: Option<MapLog>,
    /// Action names by index.
    pub actions: Vec<String>,
    /// Duration of one action \[s\].
    pub action_duration_s: f64,
    /// How the particles were reduced (stated in the page).
    pub particles_note: String,
    /// The steps, one per decision.
    pub steps: Vec<StepLog>,
    /// The true pose after the last action `[x, y, θ deg]` (`None` before the first).
    pub final_truth: Option<[f64; 3]>,
}

/// Largest episode log read \[bytes\].
pub const MAX_LOG_BYTES: usize = 64 << 20;

impl EpisodeLog {
    /// Reads a log from its JSON text and [`check`](Self::check)s it; `source` names it in
    /// errors.
    pub fn parse(text: &str, source: &str) -> Result<Self, ExperimentError> {
        if text.len() > MAX_LOG_BYTES {
            return Err(ExperimentError::Invalid {
                field: "episode log",
                expected: "at most 64 MiB of JSON",
                got: format!("{} bytes ({source})", text.len()),
            });
        }
        #[derive(Deserialize)]
        struct Head {
            format: String,
            version: serde_json::Value,
        }
        // format and version first, so that a log of another format or version is named as
        // such rather than as a missing field
        if let Ok(h) = serde_json::from_str::<Head>(text) {
            if h.format != FORMAT {
                return Err(ExperimentError::Invalid {
                    field: "format",
                    expected: "\"rtqmdp-episode\"",
                    got: format!(
                        "{:?} ({source})",
                        h.format.chars().take(40).collect::<String>()
                    ),
                });
            }
            if h.version.as_u64() != Some(u64::from(VERSION)) {
                return Err(ExperimentError::Invalid {
                    field: "version",
                    expected: "1 (the version this build reads)",
                    got: format!(
                        "{} ({source})",
                        h.version.to_string().chars().take(40).collect::<String>()
                    ),
                });
            }
        }
        let log: EpisodeLog = serde_json::from_str(text)?;
        log.check()?;
        Ok(log)
    }

    /// Checks what a replay page needs: the format and version this build reads, at least one
    /// step, a field box of positive finite size, a positive action duration, a particle
    /// stride of at least 1 and whole `[x, y, θ]` triples.
    pub fn check(&self) -> Result<(), ExperimentError> {
        let bad = |field: &'static str, expected: &'static str, got: String| {
            Err(ExperimentError::Invalid {
                field,
                expected,
                got,
            })
        };
        if self.format != FORMAT {
            return bad("format", "\"rtqmdp-episode\"", format!("{:?}", self.format));
        }
        if self.version != VERSION {
            return bad(
                "version",
                "1 (the version this build reads)",
                self.version.to_string(),
            );
        }
        if self.steps.is_empty() {
            return bad("steps", "at least one step to replay", "none".into());
        }
        let [x0, x1, y0, y1] = self.field.bounds;
        if !(self.field.bounds.iter().all(|v| v.is_finite()) && x1 > x0 && y1 > y0) {
            return bad(
                "field.bounds",
                "[x_min, x_max, y_min, y_max] finite with x_max > x_min and y_max > y_min",
                format!("{:?}", self.field.bounds),
            );
        }
        if !(self.action_duration_s.is_finite() && self.action_duration_s > 0.0) {
            return bad(
                "action_duration_s",
                "a finite duration > 0",
                self.action_duration_s.to_string(),
            );
        }
        for (i, st) in self.steps.iter().enumerate() {
            if st.stride == 0 || st.particles.len() % 3 != 0 {
                return bad(
                    "steps[].particles",
                    "[x, y, θ] triples and a stride of at least 1",
                    format!(
                        "step {i}: {} numbers, stride {}",
                        st.particles.len(),
                        st.stride
                    ),
                );
            }
            if !st.t.is_finite() || st.truth.iter().any(|v| !v.is_finite()) {
                return bad("steps[].truth", "finite numbers", format!("step {i}"));
            }
        }
        Ok(())
    }
}

fn deg3(p: &Pose) -> [f64; 3] {
    [p.x, p.y, p.theta.to_degrees()]
}

/// Records an episode from the closed loop.
pub struct EpisodeRecorder {
    log: EpisodeLog,
    max_particles: usize,
    ball: Option<[f64; 2]>,
    /// The lidar of a map world, and the latest scan's endpoints.
    lidar: Option<ScanGeometry>,
    scan: Option<Vec<i32>>,
}

impl EpisodeRecorder {
    /// A recorder for a run in `world`, titled `title`, keeping at most `max_particles`
    /// particles per step (at least 1).
    pub fn new(world: &World, title: impl Into<String>, max_particles: usize) -> Self {
        let max_particles = max_particles.max(1);
        Self {
            log: EpisodeLog {
                format: FORMAT.into(),
                version: VERSION,
                title: title.into(),
                field: FieldLog::of(world),
                map: MapLog::of(world),
                actions: (0..world.actions.len())
                    .map(|a| world.actions.get(a).name.clone())
                    .collect(),
                action_duration_s: world.action_duration,
                particles_note: format!(
                    "at most {max_particles} particles per step (every k-th of the belief, k stated per step), positions rounded to 1 mm and headings to 1°"
                ),
                steps: Vec::new(),
                final_truth: None,
            },
            max_particles,
            ball: None,
            lidar: world.map.as_ref().map(|m| ScanGeometry::of(&m.lidar)),
            scan: None,
        }
    }

    /// The particle limit per step.
    pub fn max_particles(&self) -> usize {
        self.max_particles
    }

    /// The log so far.
    pub fn log(&self) -> &EpisodeLog {
        &self.log
    }

    /// The finished log.
    pub fn finish(self) -> EpisodeLog {
        self.log
    }

    fn name(&self, choice: Choice) -> String {
        match choice {
            Choice::Walk(a) => self
                .log
                .actions
                .get(a)
                .cloned()
                .unwrap_or_else(|| format!("action {a}")),
            Choice::StandStill => "stand".into(),
        }
    }

    fn decision_log(&self, d: &Decision<'_>) -> DecisionLog {
        let mut options: Vec<OptionLog> = d
            .options
            .iter()
            .map(|o| {
                (
                    self.name(o.choice),
                    finite(o.q),
                    finite(o.std_error),
                    finite(o.votes),
                )
            })
            .collect();
        options.sort_by(|a, b| {
            b.1.unwrap_or(f64::NEG_INFINITY)
                .total_cmp(&a.1.unwrap_or(f64::NEG_INFINITY))
        });
        DecisionLog {
            choice: self.name(d.choice),
            value: finite(d.value),
            options,
        }
    }
}

impl<O> LoopObserver<O> for EpisodeRecorder {
    fn before_step(&mut self, parts: &mut LoopParts<'_, O>) -> Result<Flow, rtqmdp_sim::SimError> {
        self.ball = parts.sim.ball().map(|(x, y)| [x, y]);
        Ok(Flow::Continue)
    }

    fn on_decision(&mut self, v: &DecisionView<'_, O>) {
        let n = v.particles.len();
        let stride = n.div_ceil(self.max_particles).max(1);
        let mut particles = Vec::with_capacity(3 * n.div_ceil(stride));
        for p in v.particles.iter().step_by(stride) {
            particles.extend([
                p.x.round() as i32,
                p.y.round() as i32,
                p.theta.to_degrees().round() as i32,
            ]);
        }
        let estimate = PoseEstimate::from_particles(v.particles, v.weights).map(|e| {
            [
                e.mean.x,
                e.mean.y,
                e.mean.theta.to_degrees(),
                e.std_x,
                e.std_y,
                e.std_theta.to_degrees(),
            ]
        });
        let decision = v.decision.ok().map(|d| self.decision_log(d));
        self.log.steps.push(StepLog {
            t: v.t_s,
            truth: deg3(&v.truth),
            ball: self.ball,
            estimate,
            n_particles: n,
            particles,
            stride,
            decision,
            action: "stand".into(),
            collisions: v.collisions,
            scan: self.scan.clone(),
        });
    }

    fn on_frame(
        &mut self,
        frame: &rtqmdp_sim::Frame<'_>,
        _belief: &dyn BeliefSource,
        _update_ns: u64,
    ) {
        let (Some(g), Some(scan)) = (&self.lidar, frame.scan) else {
            return;
        };
        self.scan = Some(g.endpoints(&frame.true_pose, scan.ranges.iter().copied()));
    }

    fn after_step(
        &mut self,
        _step: u64,
        action: Option<usize>,
        sim: &Simulator,
        _belief: &dyn BeliefSource,
    ) {
        let name = self.name(action.map_or(Choice::StandStill, Choice::Walk));
        if let Some(s) = self.log.steps.last_mut() {
            s.action = name;
            s.collisions = sim.collisions();
        }
        self.log.final_truth = Some(deg3(&sim.pose()));
    }
}

/// Runs the §3.4 trial of `spec` (the paper's start [`PAPER_STARTS`](crate::return_trials::PAPER_STARTS)`[spec.start_index]`)
/// and records it, keeping every `keep_particles`-th particle per step: the episode log
/// (titled with the method, filter, particles, start and seed) and the trial's result.
pub fn record_trial(
    solved: rtqmdp_decide::Solved<'_, rtqmdp_tasks::ReturnTask>,
    world: &World,
    spec: &crate::return_trials::TrialSpec,
    cfg: &crate::return_trials::TrialConfig,
    keep_particles: usize,
) -> Result<(EpisodeLog, crate::return_trials::TrialResult), ExperimentError> {
    let (x, y, theta) = spec.start;
    let title = format!(
        "§3.4 trial: {} with {} MCL ({} particles), start {} ({x}, {y}, {theta}°), seed {}",
        spec.method.as_str(),
        spec.filter.name(),
        cfg.particles,
        spec.start_index,
        spec.seed
    );
    let mut rec = EpisodeRecorder::new(world, title, keep_particles);
    let result = crate::return_trials::run_trial_with(solved, world, spec, cfg, &mut [&mut rec])?;
    Ok((rec.finish(), result))
}
