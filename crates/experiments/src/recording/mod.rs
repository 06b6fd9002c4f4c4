//! A robot's recording localised on its map (issue #26): the lidar localisers driven by the
//! recorded odometry and scans instead of the simulator.
//!
//! [`replay`] takes a map world, a [`RecordingData`] (from `rtqmdp_recordings`) and
//! [`ReplayOptions`], and runs one localiser through the recording:
//!
//! 1. The laser's layout is read from the first scan and the mount ([`LaserLayout`]): the
//!    beams in the robot's frame, counter-clockwise (a clockwise scan or an upside-down laser
//!    has its ranges reversed), as the lidar models expect them. A later scan with another
//!    beam count or other angles is skipped and counted (`layout_changed`).
//! 2. Each scan's odometry pose is interpolated at its stamp between the two odometry poses
//!    around it (linear in x, y and the wrapped heading). A scan outside the odometry's time
//!    span, or whose two odometry poses lie more than [`ReplayOptions::max_odometry_gap_s`]
//!    apart, is skipped and counted (`no_odometry`, `odometry_gap`).
//! 3. AMCL's update gate ([`UpdateGate`]): the first scan updates the filter; after it, a
//!    scan updates it only when odometry moved more than `update_min_d` or turned more than
//!    `update_min_a` since the last update (else counted as `gated`). An update moves the
//!    particles by the odometry motion model ([`OdometryMotion`], *Probabilistic Robotics*
//!    Table 5.6) from the last update's odometry pose, then weighs them with the scan (the
//!    localiser's own recovery and resampling, as in `rtqmdp navigate`).
//!
//! Ranges follow REP 117: only valid readings (`range_min ≤ r ≤ range_max`) carry an
//! endpoint; NaN, ±∞ and out-of-limit readings are given to the models as "no return", which
//! they skip as they skip max-range readings.
//!
//! Everything random flows from [`ReplayOptions::seed`]; the same recording, map, options and
//! seed give the same trajectory.

use crate::error::ExperimentError;
use crate::stats::nearest_rank;
use rand_distr::{Distribution, StandardNormal};
use rtqmdp_filter::{FilterKind, FilterParams, KldResampler, LidarFilter, Localiser, PoseEstimate};
use rtqmdp_map::LidarConfig;
use rtqmdp_recordings::cdr::Time;
use rtqmdp_recordings::{LaserMount, Odometry, RecordingData, Scan};
use rtqmdp_world::{MapWorld, Pose, Rng64, World, rng_from_seed, wrap_angle};
use serde::Serialize;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

mod input;
mod scan_localiser;
#[cfg(test)]
mod tests;
mod truth;

pub use input::{
    DumpInput, RecordingInput, RecordingSummary, dump_to_file, localize_recording, parse_start,
    parse_triple,
};
pub use scan_localiser::{ScanEstimate, ScanLocaliser};
pub use truth::Truth;
use truth::interpolate;

/// Millimetres per metre (the filters work in mm, recordings in m).
const MM: f64 = 1000.0;

/// Where the robot starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RecordingStart {
    /// Unknown: particles uniform over the free poses (global localisation).
    Unknown,
    /// Near `[x m, y m, θ rad]`: particles drawn about it with the standard deviations of
    /// [`ReplayOptions::start_sigma`].
    Known([f64; 3]),
}

/// How to replay a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOptions {
    /// The localiser: a lidar kind (`lidar` or `lidar-uniform`).
    pub filter: FilterKind,
    /// Where the robot starts.
    pub start: RecordingStart,
    /// Standard deviations of the particles about a known start `[x m, y m, θ rad]`
    /// (default RViz's "2D Pose Estimate": 0.5 m, 0.5 m, π/12; `docs/world.md`).
    pub start_sigma: [f64; 3],
    /// A fixed particle count with the kind's own resampling, or `None`: KLD-sampling's
    /// adaptive count (the configuration's `[localisation.adaptive]`, nav2's 500..2000 by
    /// default; the cloud starts at the maximum and every update resamples, as AMCL;
    /// `docs/world.md`).
    pub particles: Option<usize>,
    /// Seed of every random draw.
    pub seed: u64,
    /// Largest time between the two odometry poses a scan's pose is interpolated between \[s\].
    pub max_odometry_gap_s: f64,
    /// Particles of every update kept in [`Replay::clouds`] with their weights, at most (0:
    /// none; `usize::MAX`: all, as `estimate.mcap` and `decisions.csv` need them).
    pub keep_cloud: usize,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            filter: FilterKind::LIDAR,
            start: RecordingStart::Unknown,
            start_sigma: [0.5, 0.5, std::f64::consts::PI / 12.0],
            particles: None,
            seed: 0,
            max_odometry_gap_s: 1.0,
            keep_cloud: 0,
        }
    }
}

/// The recorded laser as the lidar models see it: beams counter-clockwise in the robot frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LaserLayout {
    /// The equivalent simulated lidar: beam count, field of view, the laser's offset on the
    /// robot (with the yaw of the middle beam) and the maximum range; the noise fields are the
    /// map world's.
    pub lidar: LidarConfig,
    /// The ranges are reversed (a clockwise scan, or an upside-down laser).
    pub reversed: bool,
    beams: usize,
    angle_min: f32,
    angle_increment: f32,
}

impl LaserLayout {
    /// The layout of scans like `first` from a laser mounted at `mount`; the noise fields
    /// are copied from `model`.
    pub fn of(first: &Scan, mount: &LaserMount, model: &LidarConfig) -> Self {
        let n = first.ranges.len();
        let inc = f64::from(first.angle_increment);
        // the beams' direction in the robot frame as the index grows
        let ccw = (inc >= 0.0) != mount.upside_down;
        let a_first = mount.beam_angle_in_base(first.angle(0));
        let a_last = mount.beam_angle_in_base(first.angle(n.saturating_sub(1)));
        let (lo, hi) = if ccw {
            (a_first, a_last)
        } else {
            (a_last, a_first)
        };
        let span = (hi - lo).abs();
        let lidar = LidarConfig {
            beams: n,
            // one beam: any positive field of view puts it at the offset's yaw
            field_of_view: if n > 1 { span } else { 1e-6 },
            max_range: f64::from(first.range_max),
            offset: [mount.x, mount.y, wrap_angle(lo + span / 2.0)],
            ..model.clone()
        };
        Self {
            lidar,
            reversed: !ccw,
            beams: n,
            angle_min: first.angle_min,
            angle_increment: first.angle_increment,
        }
    }

    /// Whether `scan` has this layout (beam count and angles).
    pub fn fits(&self, scan: &Scan) -> bool {
        scan.ranges.len() == self.beams
            && scan.angle_min == self.angle_min
            && scan.angle_increment == self.angle_increment
    }

    /// `scan`'s ranges in the models' order into `out` \[m\]: valid readings as they are,
    /// every other REP 117 value as `lidar.max_range` (no return).
    pub fn convert(&self, scan: &Scan, out: &mut rtqmdp_world::Scan) {
        let max = self.lidar.max_range;
        let (lo, hi) = (scan.range_min, scan.range_max);
        let value = |r: f32| {
            if r.is_finite() && r >= lo && r <= hi && f64::from(r) < max {
                f64::from(r)
            } else {
                max
            }
        };
        out.ranges.clear();
        if self.reversed {
            out.ranges
                .extend(scan.ranges.iter().rev().map(|&r| value(r)));
        } else {
            out.ranges.extend(scan.ranges.iter().map(|&r| value(r)));
        }
    }
}
/// One filter update of the replay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryRow {
    /// The scan's stamp \[s\].
    pub t: f64,
    /// The same stamp as recorded: a bag's `header.stamp` exactly (a CARMEN time rounded to
    /// the nanosecond).
    pub stamp: Time,
    /// The estimate (weighted mean) `[x m, y m, θ rad]`.
    pub pose: [f64; 3],
    /// Its standard deviations `[m, m, rad]`.
    pub std: [f64; 3],
    /// The covariance of (x, y, θ) over the particles (m², m·rad, rad²; θ deviations
    /// wrapped).
    pub cov: [[f64; 3]; 3],
    /// Particles after the update.
    pub particles: usize,
    /// Effective sample size of the weights before resampling… after the update: `1 / Σ w²`.
    pub ess: f64,
    /// Whether this update injected recovery particles.
    pub injected: bool,
    /// With a truth: the position error \[m\] and the heading error \[rad\].
    pub error: Option<[f64; 2]>,
    /// Time the update took (motion, weighing, resampling) \[µs\].
    pub update_us: f64,
}

/// What the replay skipped, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Skipped {
    /// Scans outside the odometry's time span.
    pub no_odometry: usize,
    /// Scans between two odometry poses further apart than the largest gap.
    pub odometry_gap: usize,
    /// Scans whose beam count or angles differ from the first scan's.
    pub layout_changed: usize,
    /// Scans taken before the robot moved far enough since the last update.
    pub gated: usize,
}

/// A replay's result.
#[derive(Debug, Clone)]
pub struct Replay {
    /// One row per filter update.
    pub rows: Vec<TrajectoryRow>,
    /// What was skipped.
    pub skipped: Skipped,
    /// The laser's layout.
    pub layout: LaserLayout,
    /// The particles after every update as `[x m, y m, θ rad, weight]`, one list per row
    /// (only when [`ReplayOptions::keep_cloud`] asks for them; at most that many per update,
    /// evenly spaced in the filter's order).
    pub clouds: Vec<Vec<[f32; 4]>>,
    /// The scan of every update as the lidar models saw it (ranges \[m\] in the order of
    /// [`LaserLayout::lidar`]'s beams, the maximum range for no return), one per row, kept with
    /// the clouds.
    pub scans: Vec<Vec<f32>>,
}

/// The map world of `world`, or the error every recording tool gives on the keeper field.
pub(crate) fn on_map(world: &World) -> Result<&MapWorld, ExperimentError> {
    world.map.as_deref().ok_or_else(not_on_map)
}

/// The error of a recording tool given the keeper field instead of a map world.
pub(crate) fn not_on_map() -> ExperimentError {
    ExperimentError::Invalid {
        field: "map",
        expected: "a world on a map",
        got: "the keeper field".into(),
    }
}

impl LaserLayout {
    /// The layout's lidar, checked: an error naming `field` when the lidar models refuse it.
    pub(crate) fn checked_lidar(
        &self,
        field: &'static str,
    ) -> Result<rtqmdp_map::Lidar, ExperimentError> {
        self.lidar
            .check("laser")
            .map_err(|e| ExperimentError::Invalid {
                field,
                expected: "a laser scan layout the lidar models accept",
                got: e.to_string(),
            })
    }
}

/// The recording's laser mount, or `fallback` (`--laser-pose`), or the robot's origin.
pub fn mount_of(data: &RecordingData, fallback: Option<[f64; 3]>) -> LaserMount {
    match (fallback, data.mount) {
        (Some([x, y, yaw]), _) => LaserMount {
            x,
            y,
            yaw,
            ..LaserMount::IDENTITY
        },
        (None, Some(m)) => m,
        (None, None) => LaserMount::IDENTITY,
    }
}

fn to_pose(o: &Odometry) -> (f64, [f64; 3]) {
    (o.stamp_s, [o.x, o.y, o.yaw])
}

fn mm(p: [f64; 3]) -> Pose {
    Pose::new(p[0] * MM, p[1] * MM, p[2])
}

/// The particle count of a replay or a [`ScanLocaliser`]: a fixed count (checked to be in
/// 1..=1,000,000), or, for `None`, KLD-sampling's adaptive count from the settings'
/// `[localisation.adaptive]` (nav2's defaults when absent), starting at its maximum.
/// A known start as RViz's 2D Pose Estimate gives it: `n` poses drawn about `p` (`[x m, y m,
/// θ rad]`) with the standard deviations `sigma`, handed to `filter`; an error naming `field`
/// when none of them is free.
pub(crate) fn start_about(
    filter: &mut LidarFilter,
    p: [f64; 3],
    sigma: [f64; 3],
    n: usize,
    rng: &mut Rng64,
    field: &'static str,
) -> Result<(), ExperimentError> {
    let mut poses = Vec::with_capacity(n);
    for _ in 0..n {
        let g = |rng: &mut Rng64| -> f64 { StandardNormal.sample(rng) };
        poses.push(Pose::new(
            (p[0] + sigma[0] * g(rng)) * MM,
            (p[1] + sigma[1] * g(rng)) * MM,
            p[2] + sigma[2] * g(rng),
        ));
    }
    if filter.set_particles(&poses, rng) == 0 {
        return Err(ExperimentError::Invalid {
            field,
            expected: "a pose near free space of the map",
            got: format!("{:.3},{:.3},{:.3}", p[0], p[1], p[2]),
        });
    }
    Ok(())
}

/// The odometry motion model and update gate of a replay: `[localisation.odometry]`, checked,
/// or nav2's defaults when it is absent.
pub(crate) fn recording_odometry(
    params: &FilterParams,
) -> Result<rtqmdp_filter::OdometryParams, ExperimentError> {
    Ok(params
        .lidar
        .odometry
        .clone()
        .unwrap_or_default()
        .check("localisation.odometry")?)
}

fn particle_plan(
    params: &FilterParams,
    particles: Option<usize>,
) -> Result<(Option<rtqmdp_filter::AdaptiveCount>, usize), ExperimentError> {
    match particles {
        Some(n) if (1..=1_000_000).contains(&n) => Ok((None, n)),
        Some(n) => Err(ExperimentError::Invalid {
            field: "particles",
            expected: "a count in 1..=1000000",
            got: n.to_string(),
        }),
        None => {
            let a = params
                .lidar
                .adaptive
                .clone()
                .unwrap_or_default()
                .check("localisation.adaptive")?;
            let n = a.max_particles;
            Ok((Some(a), n))
        }
    }
}

/// Replays `data` through the chosen localiser on `world` (a map world whose lidar is
/// replaced by the recording's, [`LaserLayout`]); `params` are the filter settings (the
/// odometry model and update gate from `params.lidar.odometry`, nav2's defaults when absent).
/// `progress(done, total)` is called after each scan.
pub fn replay(
    world: &World,
    data: &RecordingData,
    mount: LaserMount,
    params: &FilterParams,
    options: &ReplayOptions,
    truth: Option<&Truth>,
    mut progress: impl FnMut(usize, usize),
) -> Result<Replay, ExperimentError> {
    let map = on_map(world)?;
    let first = data.scans.first().ok_or(ExperimentError::Invalid {
        field: "recording",
        expected: "at least one laser scan",
        got: "none".into(),
    })?;
    if data.odometry.is_empty() {
        return Err(ExperimentError::Invalid {
            field: "recording",
            expected: "odometry poses",
            got: "none".into(),
        });
    }
    let (adaptive, n) = particle_plan(params, options.particles)?;
    let layout = LaserLayout::of(first, &mount, map.lidar.config());
    let lidar = layout.checked_lidar("recording")?;
    let on_map = Arc::new(MapWorld::new(map.map.clone(), map.space.clone(), lidar));
    let world = world.clone().on_map((*on_map).clone());
    let mut rng: Rng64 = rng_from_seed(options.seed, 40);
    let mut kld = adaptive.map(KldResampler::new);
    let mut filter = match options.filter.name() {
        "lidar" => LidarFilter::likelihood_field(&world, &on_map, params, n, &mut rng),
        "lidar-uniform" => LidarFilter::uniform_gate(&world, &on_map, params, n, &mut rng),
        other => {
            return Err(ExperimentError::Invalid {
                field: "filter",
                expected: "a lidar localiser: lidar or lidar-uniform",
                got: other.to_string(),
            });
        }
    };
    if let RecordingStart::Known(p) = options.start {
        start_about(&mut filter, p, options.start_sigma, n, &mut rng, "start")?;
    }
    let odo = recording_odometry(params)?;
    let (motion, mut gate) = (odo.motion, odo.gate);
    let odometry: Vec<(f64, [f64; 3])> = data.odometry.iter().map(to_pose).collect();
    let mut skipped = Skipped::default();
    let mut rows = Vec::with_capacity(data.scans.len());
    let mut clouds = Vec::new();
    let mut scans = Vec::new();
    let mut scan = rtqmdp_world::Scan {
        ranges: Vec::with_capacity(layout.beams),
    };
    let total = data.scans.len();
    for (k, recorded) in data.scans.iter().enumerate() {
        progress(k + 1, total);
        if !layout.fits(recorded) {
            skipped.layout_changed += 1;
            continue;
        }
        let t = recorded.stamp_s;
        let Some(odom) = interpolate(&odometry, t, options.max_odometry_gap_s) else {
            let inside = odometry.first().is_some_and(|o| o.0 <= t)
                && odometry.last().is_some_and(|o| o.0 >= t);
            if inside {
                skipped.odometry_gap += 1;
            } else {
                skipped.no_odometry += 1;
            }
            continue;
        };
        let now = mm(odom);
        let Some(prev) = gate.pass(&now) else {
            skipped.gated += 1;
            continue;
        };
        layout.convert(recorded, &mut scan);
        let injections = filter.injections();
        let t0 = Instant::now();
        filter.predict_odometry(&motion, &prev, &now, &mut rng);
        filter.update_scan(&scan, kld.as_mut(), &mut rng);
        let update_us = t0.elapsed().as_secs_f64() * 1e6;
        let est: PoseEstimate = filter.estimate();
        let weights = filter.weights();
        let ess = 1.0
            / weights
                .iter()
                .map(|w| w * w)
                .sum::<f64>()
                .max(f64::MIN_POSITIVE);
        let pose = [est.mean.x / MM, est.mean.y / MM, est.mean.theta];
        let error = truth.and_then(|tr| tr.at(t)).map(|p| {
            [
                (pose[0] - p[0]).hypot(pose[1] - p[1]),
                wrap_angle(pose[2] - p[2]).abs(),
            ]
        });
        // in m and rad, and exactly symmetric (the sums of w·dᵢ·dⱼ and w·dⱼ·dᵢ can differ in
        // the last bit)
        let scale = [1.0 / MM, 1.0 / MM, 1.0];
        let mut cov = [[0.0; 3]; 3];
        for (i, row) in cov.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = 0.5 * (est.cov[i][j] + est.cov[j][i]) * (scale[i] * scale[j]);
            }
        }
        rows.push(TrajectoryRow {
            t,
            stamp: recorded
                .stamp
                .or_else(|| Time::from_seconds(t))
                .unwrap_or_default(),
            pose,
            std: [est.std_x / MM, est.std_y / MM, est.std_theta],
            cov,
            particles: filter.particles().len(),
            ess,
            injected: filter.injections() > injections,
            error,
            update_us,
        });
        if options.keep_cloud > 0 {
            scans.push(scan.ranges.iter().map(|&r| r as f32).collect());
            let ps = filter.particles();
            let step = ps.len().div_ceil(options.keep_cloud).max(1);
            clouds.push(
                ps.iter()
                    .zip(weights)
                    .step_by(step)
                    .map(|(p, &w)| {
                        [
                            (p.x / MM) as f32,
                            (p.y / MM) as f32,
                            p.theta as f32,
                            w as f32,
                        ]
                    })
                    .collect(),
            );
        }
    }
    Ok(Replay {
        rows,
        skipped,
        layout,
        clouds,
        scans,
    })
}

/// The accuracy of a replay against its truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Accuracy {
    /// Updates with a truth pose.
    pub compared: usize,
    /// Median position error \[m\].
    pub median_xy_m: f64,
    /// 95th percentile of the position error \[m\] (nearest rank).
    pub p95_xy_m: f64,
    /// Largest position error \[m\].
    pub max_xy_m: f64,
    /// Median heading error \[rad\].
    pub median_theta_rad: f64,
    /// Share of the compared updates within 0.2 m and 0.1 rad.
    pub within_0_2m_0_1rad: f64,
}

impl Replay {
    /// The accuracy against the truth, when rows have one.
    pub fn accuracy(&self) -> Option<Accuracy> {
        let errs: Vec<[f64; 2]> = self.rows.iter().filter_map(|r| r.error).collect();
        if errs.is_empty() {
            return None;
        }
        let mut xy: Vec<f64> = errs.iter().map(|e| e[0]).collect();
        let mut th: Vec<f64> = errs.iter().map(|e| e[1]).collect();
        xy.sort_by(f64::total_cmp);
        th.sort_by(f64::total_cmp);
        let within = errs.iter().filter(|e| e[0] <= 0.2 && e[1] <= 0.1).count();
        Some(Accuracy {
            compared: errs.len(),
            median_xy_m: nearest_rank(&xy, 0.5),
            p95_xy_m: nearest_rank(&xy, 0.95),
            max_xy_m: xy[xy.len() - 1],
            median_theta_rad: nearest_rank(&th, 0.5),
            within_0_2m_0_1rad: within as f64 / errs.len() as f64,
        })
    }

    /// The update times \[µs\]: fastest, median, p95, p99 (nearest rank); `None` without updates.
    pub fn update_times_us(&self) -> Option<[f64; 4]> {
        let mut t: Vec<f64> = self.rows.iter().map(|r| r.update_us).collect();
        if t.is_empty() {
            return None;
        }
        t.sort_by(f64::total_cmp);
        Some([
            t[0],
            nearest_rank(&t, 0.5),
            nearest_rank(&t, 0.95),
            nearest_rank(&t, 0.99),
        ])
    }

    /// `trajectory.csv`: `t, x, y, theta, std_x, std_y, std_theta, particles, ess, injected`
    /// and, with a truth, `err_xy, err_theta` (s, m, rad).
    pub fn trajectory_csv(&self) -> String {
        let with_truth = self.rows.iter().any(|r| r.error.is_some());
        let mut header = vec![
            "t",
            "x",
            "y",
            "theta",
            "std_x",
            "std_y",
            "std_theta",
            "particles",
            "ess",
            "injected",
        ];
        if with_truth {
            header.extend(["err_xy", "err_theta"]);
        }
        let mut t = crate::table::CsvText::new(&header);
        for r in &self.rows {
            let mut row = vec![
                format!("{:.6}", r.t),
                format!("{:.4}", r.pose[0]),
                format!("{:.4}", r.pose[1]),
                format!("{:.5}", r.pose[2]),
                format!("{:.4}", r.std[0]),
                format!("{:.4}", r.std[1]),
                format!("{:.5}", r.std[2]),
                r.particles.to_string(),
                format!("{:.1}", r.ess),
                u8::from(r.injected).to_string(),
            ];
            if with_truth {
                match r.error {
                    Some([d, a]) => row.extend([format!("{d:.4}"), format!("{a:.5}")]),
                    None => row.extend([String::new(), String::new()]),
                }
            }
            t.row(row);
        }
        t.finish()
    }
}
