//! What `rtqmdp localize --bag/--carmen` writes beside the trajectory (issue #26): the
//! estimate and the particles as a ROS 2 MCAP file ([`estimate_mcap`]), and, with a navigate
//! policy for the map, the decisions real-time Q_MDP and impl 1 would take at every update
//! ([`DecisionMakers`]).
//!
//! The decisions are made by the library's decision makers on the solve folder
//! ([`rtqmdp_serve::DecisionPolicy`], the registry's [`Method::RTQMDP`] and
//! [`Method::IMPL1`]), on the particles and weights the replay kept after each update
//! ([`Replay::clouds`]); decision `k` is the `k`-th update's, drawn from the replay's seed.

use crate::error::ExperimentError;
use crate::recording::Replay;
use crate::stats::nearest_rank;
use rtqmdp_map::OccupancyMap;
use rtqmdp_recordings::estimate::EstimateUpdate;
use rtqmdp_serve::{DecisionPolicy, Method, OpenOptions, Query, Units};
use serde::Serialize;
use std::path::Path;

/// `estimate.mcap` of a replay: per update the estimate on `/amcl_pose` and the kept
/// particles on `/particle_cloud`, stamped with the scan's stamp
/// ([`rtqmdp_recordings::estimate`]). A row without a kept cloud has an empty `PoseArray`.
pub fn estimate_mcap(replay: &Replay) -> Result<Vec<u8>, ExperimentError> {
    let clouds: Vec<Vec<[f64; 3]>> = (0..replay.rows.len())
        .map(|k| {
            replay.clouds.get(k).map_or_else(Vec::new, |c| {
                c.iter()
                    .map(|p| [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])])
                    .collect()
            })
        })
        .collect();
    let updates = replay
        .rows
        .iter()
        .zip(&clouds)
        .map(|(r, c)| EstimateUpdate {
            stamp: r.stamp,
            pose: r.pose,
            cov: r.cov,
            particles: c,
        });
    Ok(rtqmdp_recordings::estimate::estimate_mcap(updates)?)
}

/// One update's decisions.
#[derive(Debug, Clone, PartialEq)]
pub struct DecisionRow {
    /// The scan's stamp \[s\].
    pub t: f64,
    /// Real-time Q_MDP's action (a task action name, or `stand`).
    pub rtqmdp_action: String,
    /// Its estimated Q_MDP value.
    pub rtqmdp_q: f64,
    /// The value's standard error, when the decision maker reports one.
    pub rtqmdp_se: Option<f64>,
    /// Real-time Q_MDP's decision time \[µs\].
    pub rtqmdp_us: f64,
    /// Impl 1's action (π\* of the mean pose).
    pub impl1_action: String,
    /// Its value (V\* of the mean pose's cell).
    pub impl1_q: f64,
    /// Impl 1's decision time \[µs\].
    pub impl1_us: f64,
}

/// What the decisions along a recording came to (in `localize.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DecisionSummary {
    /// The policy folder.
    pub policy: String,
    /// The task's action names (besides `stand`).
    pub actions: Vec<String>,
    /// Updates decided.
    pub decisions: usize,
    /// Updates where the two methods chose the same action.
    pub agree: usize,
    /// `agree / decisions` (0 without decisions).
    pub agree_share: f64,
    /// Real-time Q_MDP's decision time \[µs\]: p50, p99 (nearest rank).
    pub rtqmdp_us: Option<[f64; 2]>,
    /// Impl 1's decision time \[µs\]: p50, p99.
    pub impl1_us: Option<[f64; 2]>,
    /// Times each action was chosen by real-time Q_MDP.
    pub rtqmdp_actions: std::collections::BTreeMap<String, usize>,
    /// Times each action was chosen by impl 1.
    pub impl1_actions: std::collections::BTreeMap<String, usize>,
}

/// The decisions along a replay.
#[derive(Debug, Clone, PartialEq)]
pub struct Decisions {
    /// One row per update.
    pub rows: Vec<DecisionRow>,
    /// Their summary.
    pub summary: DecisionSummary,
}

fn policy_error(dir: &Path, expected: &'static str, what: String) -> ExperimentError {
    ExperimentError::Invalid {
        field: "--policy",
        expected,
        got: format!("{}: {what}", dir.display()),
    }
}

/// Opens the `rtqmdp solve navigate` folder `dir` with `method` for decisions, refusing a
/// folder of another task or of another map than `map`.
fn open_navigate(
    dir: &Path,
    map: &OccupancyMap,
    method: Method,
    seed: u64,
) -> Result<DecisionPolicy, ExperimentError> {
    const EXPECTED: &str = "a `rtqmdp solve navigate` folder solved on the recording's map";
    let policy = DecisionPolicy::open_with(
        dir,
        &OpenOptions {
            seed,
            method,
            ..OpenOptions::default()
        },
    )?;
    if policy.task() != "navigate" {
        return Err(policy_error(
            dir,
            EXPECTED,
            format!("a solve of the {} task", policy.task()),
        ));
    }
    let recorded = dir.join(rtqmdp_tasks::navigate::RECORDED_MAP);
    let theirs = OccupancyMap::load(&recorded)
        .map_err(|e| policy_error(dir, EXPECTED, format!("its map cannot be read: {e}")))?;
    if &theirs != map {
        return Err(policy_error(
            dir,
            EXPECTED,
            format!(
                "solved on another map ({}: {}×{} cells of {} m at {:?}; the recording's map: {}×{} cells of {} m at {:?})",
                recorded.display(),
                theirs.width(),
                theirs.height(),
                theirs.resolution(),
                theirs.origin(),
                map.width(),
                map.height(),
                map.resolution(),
                map.origin()
            ),
        ));
    }
    Ok(policy)
}

/// Real-time Q_MDP and impl 1 on one navigate solve folder, opened for decisions along a
/// recording.
pub struct DecisionMakers {
    dir: std::path::PathBuf,
    rt: DecisionPolicy,
    i1: DecisionPolicy,
}

impl std::fmt::Debug for DecisionMakers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DecisionMakers")
            .field("dir", &self.dir)
            .finish()
    }
}

impl DecisionMakers {
    /// Opens the solve folder `dir` (verified, its task built from the configuration it
    /// records) for both methods with the random streams of `seed`; refuses a folder of
    /// another task or solved on another map than `map`, naming the folder.
    pub fn open(dir: &Path, map: &OccupancyMap, seed: u64) -> Result<Self, ExperimentError> {
        Ok(Self {
            dir: dir.to_path_buf(),
            rt: open_navigate(dir, map, Method::RTQMDP, seed)?,
            i1: open_navigate(dir, map, Method::IMPL1, seed)?,
        })
    }

    /// The decisions for the particle set kept at every update of `replay` (decision `k` of
    /// the seed for the `k`-th update; the replay must keep its clouds).
    pub fn decide_along(&mut self, replay: &Replay) -> Result<Decisions, ExperimentError> {
        decide_along(self, replay)
    }
}

fn decide_along(
    makers: &mut DecisionMakers,
    replay: &Replay,
) -> Result<Decisions, ExperimentError> {
    if replay.clouds.len() != replay.rows.len() {
        return Err(ExperimentError::Invalid {
            field: "replay",
            expected: "the particles of every update (ReplayOptions::keep_cloud > 0)",
            got: format!(
                "{} clouds for {} updates",
                replay.clouds.len(),
                replay.rows.len()
            ),
        });
    }
    let (rt, i1, dir) = (&mut makers.rt, &mut makers.i1, &makers.dir);
    let mut rows = Vec::with_capacity(replay.rows.len());
    let (mut poses, mut weights) = (Vec::new(), Vec::new());
    for (row, cloud) in replay.rows.iter().zip(&replay.clouds) {
        poses.clear();
        weights.clear();
        for p in cloud {
            poses.push([f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]);
            weights.push(f64::from(p[3]));
        }
        let query = Query {
            particles: &poses,
            weights: Some(&weights),
            ball: None,
            units: Units::MRad,
        };
        let a = rt.decide(&query)?;
        let b = i1.decide(&query)?;
        rows.push(DecisionRow {
            t: row.t,
            rtqmdp_action: a.action,
            rtqmdp_q: a.value,
            rtqmdp_se: a.std_error,
            rtqmdp_us: a.elapsed_us,
            impl1_action: b.action,
            impl1_q: b.value,
            impl1_us: b.elapsed_us,
        });
    }
    let times = |f: fn(&DecisionRow) -> f64| {
        let mut t: Vec<f64> = rows.iter().map(f).collect();
        t.sort_by(f64::total_cmp);
        (!t.is_empty()).then(|| [nearest_rank(&t, 0.5), nearest_rank(&t, 0.99)])
    };
    let count = |f: fn(&DecisionRow) -> &str| {
        let mut m = std::collections::BTreeMap::new();
        for r in &rows {
            *m.entry(f(r).to_string()).or_insert(0) += 1;
        }
        m
    };
    let agree = rows
        .iter()
        .filter(|r| r.rtqmdp_action == r.impl1_action)
        .count();
    let summary = DecisionSummary {
        policy: dir.display().to_string(),
        actions: rt.action_names().to_vec(),
        decisions: rows.len(),
        agree,
        agree_share: if rows.is_empty() {
            0.0
        } else {
            agree as f64 / rows.len() as f64
        },
        rtqmdp_us: times(|r| r.rtqmdp_us),
        impl1_us: times(|r| r.impl1_us),
        rtqmdp_actions: count(|r| &r.rtqmdp_action),
        impl1_actions: count(|r| &r.impl1_action),
    };
    Ok(Decisions { rows, summary })
}

impl Decisions {
    /// `decisions.csv`: `t, rtqmdp_action, rtqmdp_q, rtqmdp_se, rtqmdp_us, impl1_action,
    /// impl1_q, impl1_us` (an unknown standard error left empty).
    pub fn csv(&self) -> String {
        let mut t = crate::table::CsvText::new(&[
            "t",
            "rtqmdp_action",
            "rtqmdp_q",
            "rtqmdp_se",
            "rtqmdp_us",
            "impl1_action",
            "impl1_q",
            "impl1_us",
        ]);
        for r in &self.rows {
            t.row(vec![
                format!("{:.6}", r.t),
                r.rtqmdp_action.clone(),
                format!("{:.6}", r.rtqmdp_q),
                r.rtqmdp_se.map(|v| format!("{v:.6}")).unwrap_or_default(),
                format!("{:.2}", r.rtqmdp_us),
                r.impl1_action.clone(),
                format!("{:.6}", r.impl1_q),
                format!("{:.2}", r.impl1_us),
            ]);
        }
        t.finish()
    }
}

/// Particles kept per update in a recording's replay page.
pub const REPLAY_PARTICLES: usize = 300;

/// The replay page's log of a recording localised on the map of `world`: per update the
/// estimate, up to [`REPLAY_PARTICLES`] of the particles, the scan's returns drawn from the
/// estimate (so the page shows how the scan fits the map there), and as the red pose the
/// reference of `truth` at the scan's time when given, else the estimate itself. There are no
/// decisions. `title` heads the page.
///
/// # Errors
/// A replay without its clouds and scans (`ReplayOptions::keep_cloud` = 0), a world that is
/// not on a map, or a layout the lidar models refuse.
pub fn replay_log(
    replay: &Replay,
    world: &rtqmdp_world::World,
    truth: Option<&crate::recording::Truth>,
    title: &str,
) -> Result<crate::episode::EpisodeLog, ExperimentError> {
    use crate::episode::{EpisodeLog, FORMAT, FieldLog, MapLog, ScanGeometry, StepLog, VERSION};
    if replay.clouds.len() != replay.rows.len() || replay.scans.len() != replay.rows.len() {
        return Err(ExperimentError::Invalid {
            field: "replay",
            expected: "the particles and the scan of every update (ReplayOptions::keep_cloud > 0)",
            got: format!(
                "{} clouds and {} scans for {} updates",
                replay.clouds.len(),
                replay.scans.len(),
                replay.rows.len()
            ),
        });
    }
    let lidar = replay.layout.checked_lidar("recording")?;
    let geometry = ScanGeometry::of(&lidar);
    let mut map = MapLog::of(world).ok_or_else(crate::recording::not_on_map)?;
    map.scan_from = "the estimate".into();
    let deg = |p: [f64; 3]| [p[0] * 1e3, p[1] * 1e3, p[2].to_degrees()];
    let mut steps = Vec::with_capacity(replay.rows.len());
    for ((row, cloud), ranges) in replay.rows.iter().zip(&replay.clouds).zip(&replay.scans) {
        let estimate = rtqmdp_world::Pose::new(row.pose[0] * 1e3, row.pose[1] * 1e3, row.pose[2]);
        let stride = cloud.len().div_ceil(REPLAY_PARTICLES).max(1);
        let particles: Vec<i32> = cloud
            .iter()
            .step_by(stride)
            .flat_map(|p| {
                [
                    (f64::from(p[0]) * 1e3).round() as i32,
                    (f64::from(p[1]) * 1e3).round() as i32,
                    f64::from(p[2]).to_degrees().round() as i32,
                ]
            })
            .collect();
        steps.push(StepLog {
            t: row.t,
            truth: deg(truth.and_then(|t| t.at(row.t)).unwrap_or(row.pose)),
            ball: None,
            estimate: Some([
                row.pose[0] * 1e3,
                row.pose[1] * 1e3,
                row.pose[2].to_degrees(),
                row.std[0] * 1e3,
                row.std[1] * 1e3,
                row.std[2].to_degrees(),
            ]),
            n_particles: row.particles,
            particles,
            stride: stride * (row.particles.div_ceil(cloud.len().max(1))).max(1),
            decision: None,
            action: "—".into(),
            collisions: 0,
            scan: Some(geometry.endpoints(&estimate, ranges.iter().map(|&r| f64::from(r)))),
        });
    }
    // the median time between updates as the player's step duration
    let mut gaps: Vec<f64> = replay.rows.windows(2).map(|w| w[1].t - w[0].t).collect();
    gaps.sort_by(f64::total_cmp);
    let step_s = gaps
        .get(gaps.len() / 2)
        .copied()
        .filter(|g| g.is_finite() && *g > 0.0)
        .unwrap_or(0.1);
    Ok(EpisodeLog {
        format: FORMAT.into(),
        version: VERSION,
        title: title.into(),
        field: FieldLog::of(world),
        map: Some(map),
        actions: Vec::new(),
        action_duration_s: step_s,
        particles_note: format!(
            "at most {REPLAY_PARTICLES} particles per update (every k-th of the belief), positions rounded to 1 mm and headings to 1°; {}",
            if truth.is_some() {
                "red: the reference trajectory at the scan's time"
            } else {
                "no reference given: red is the estimate"
            }
        ),
        steps,
        final_truth: None,
    })
}
