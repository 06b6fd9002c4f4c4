//! What `rtqmdp localize --bag/--carmen` and `rtqmdp recording` take and do: the inputs as flags, the
//! replay of a recording into its output folder, the JSON dump.

use super::*;

/// What to replay and where, as `rtqmdp localize --map … --bag|--carmen …` gives it (metres and
/// radians).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct RecordingInput {
    /// The map (a map_server YAML) the recording is localised on; with --bag or --carmen.
    #[cfg_attr(feature = "clap", arg(long))]
    pub map: Option<std::path::PathBuf>,
    /// A rosbag2 recording: a bag folder (metadata.yaml; MCAP or sqlite3 storage) or one
    /// .mcap / .db3 file.
    #[cfg_attr(
        feature = "clap",
        arg(long, conflicts_with = "carmen", requires = "map")
    )]
    pub bag: Option<std::path::PathBuf>,
    /// A CARMEN log (ROBOTLASER1 / FLASER and ODOM lines).
    #[cfg_attr(feature = "clap", arg(long, requires = "map"))]
    pub carmen: Option<std::path::PathBuf>,
    /// The bag's sensor_msgs/msg/LaserScan topic.
    #[cfg_attr(feature = "clap", arg(long, default_value = "/scan"))]
    pub scan_topic: String,
    /// The bag's nav_msgs/msg/Odometry topic.
    #[cfg_attr(feature = "clap", arg(long, default_value = "/odom"))]
    pub odom_topic: String,
    /// The robot's base frame the laser's mount (from /tf_static) is relative to.
    #[cfg_attr(feature = "clap", arg(long, default_value = "base_link"))]
    pub base_frame: String,
    /// The laser's pose on the robot X,Y,YAW (m, m, rad), when the recording does not say it
    /// (overrides /tf_static and CARMEN's laser pose).
    #[cfg_attr(feature = "clap", arg(long, value_parser = parse_triple, allow_hyphen_values = true))]
    pub laser_pose: Option<[f64; 3]>,
    /// Where the robot starts: X,Y,YAW (m, m, rad; particles spread as RViz's 2D Pose
    /// Estimate) or `unknown` (global localisation).
    #[cfg_attr(feature = "clap", arg(long, default_value = "unknown", value_parser = parse_start, allow_hyphen_values = true))]
    pub start: RecordingStart,
    /// A CSV of the true path (columns t, x, y, theta: s, m, m, rad), matched by time.
    #[cfg_attr(feature = "clap", arg(long))]
    pub truth: Option<std::path::PathBuf>,
    /// A `rtqmdp solve navigate` folder for the same map: writes decisions.csv, the
    /// real-time Q_MDP and impl 1 decisions for the particles at every update.
    #[cfg_attr(feature = "clap", arg(long, requires = "map"))]
    pub policy: Option<std::path::PathBuf>,
    /// Also write replay.html: every update over the map, step by step (the particles, the
    /// scan's returns drawn from the estimate, the estimate, the reference of --truth).
    #[cfg_attr(feature = "clap", arg(long, requires = "map"))]
    pub replay: bool,
}

/// Parses `X,Y,YAW` (three finite numbers).
pub fn parse_triple(text: &str) -> Result<[f64; 3], String> {
    let v: Vec<Option<f64>> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect();
    match v.as_slice() {
        [Some(x), Some(y), Some(t)] => Ok([*x, *y, *t]),
        _ => Err(format!(
            "expected X,Y,YAW (three finite numbers, m, m, rad), got {:?}",
            text.chars().take(60).collect::<String>()
        )),
    }
}

/// Parses a start: `unknown` or `X,Y,YAW`.
pub fn parse_start(text: &str) -> Result<RecordingStart, String> {
    if text.trim() == "unknown" {
        Ok(RecordingStart::Unknown)
    } else {
        parse_triple(text)
            .map(RecordingStart::Known)
            .map_err(|e| format!("{e}, or `unknown`"))
    }
}

/// What `rtqmdp localize --bag/--carmen` measured (written as `localize.json`).
#[derive(Debug, Clone, Serialize)]
pub struct RecordingSummary {
    /// The recording.
    pub recording: String,
    /// `mcap`, `sqlite3` or `carmen`.
    pub format: &'static str,
    /// The map.
    pub map: String,
    /// The localiser.
    pub filter: &'static str,
    /// Particles: a fixed count, or `adaptive MIN..MAX` (KLD-sampling).
    pub particles: String,
    /// Particles per update: the median and the largest over the updates.
    pub particles_median_max: (usize, usize),
    /// Seed.
    pub seed: u64,
    /// `unknown` or `[x, y, yaw]`.
    pub start: String,
    /// Scans read (accepted by the reader).
    pub scans_read: usize,
    /// Odometry poses read.
    pub odometry_read: usize,
    /// Filter updates.
    pub updates: usize,
    /// Scans the replay skipped, by reason.
    pub skipped: Skipped,
    /// Scans the reader refused, by reason (zero counts left out).
    pub scans_refused: std::collections::BTreeMap<&'static str, usize>,
    /// Odometry messages the reader refused, by reason.
    pub odometry_refused: std::collections::BTreeMap<&'static str, usize>,
    /// CARMEN lines skipped, by message name.
    pub skipped_lines: std::collections::BTreeMap<String, usize>,
    /// The laser's mount used `[x m, y m, yaw rad]` and whether upside down.
    pub laser_mount: ([f64; 3], bool),
    /// Beams per scan, and beams the models use.
    pub beams: (usize, usize),
    /// Update time \[µs\]: fastest, p50, p95, p99 (one update = motion + scan + resampling).
    pub update_us: Option<[f64; 4]>,
    /// Updates with at least one injected recovery particle.
    pub injections: usize,
    /// Against the truth, when given.
    pub accuracy: Option<Accuracy>,
    /// The decisions along the recording, with a policy (`--policy`).
    pub decisions: Option<crate::recording_outputs::DecisionSummary>,
    /// Wall time of the whole replay (reading, updates, writing) \[s\].
    pub wall_s: f64,
    /// Scans read per second of wall time, end to end.
    pub scans_per_s: f64,
}

impl std::fmt::Display for RecordingSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({}): {} scans, {} updates ({} gated, {} without odometry), {}, particles {} (median {})",
            self.recording,
            self.format,
            self.scans_read,
            self.updates,
            self.skipped.gated,
            self.skipped.no_odometry + self.skipped.odometry_gap,
            self.filter,
            self.particles,
            self.particles_median_max.0,
        )?;
        if let Some([fast, p50, _, p99]) = self.update_us {
            write!(
                f,
                "; update {fast:.0} µs fastest, p50 {p50:.0}, p99 {p99:.0}"
            )?;
        }
        if let Some(a) = &self.accuracy {
            write!(
                f,
                "; error median {:.3} m, p95 {:.3} m, max {:.3} m, {:.0} % within 0.2 m / 0.1 rad",
                a.median_xy_m,
                a.p95_xy_m,
                a.max_xy_m,
                100.0 * a.within_0_2m_0_1rad
            )?;
        }
        if let Some(d) = &self.decisions {
            write!(
                f,
                "; rtqmdp and impl1 agree on {} of {} decisions",
                d.agree, d.decisions
            )?;
        }
        write!(f, "; {:.0} scans/s end to end", self.scans_per_s)
    }
}

fn refused_map(r: rtqmdp_recordings::Refused) -> std::collections::BTreeMap<&'static str, usize> {
    r.iter()
        .filter(|(_, n)| *n > 0)
        .map(|(reason, n)| (reason.name(), n))
        .collect()
}

/// `rtqmdp localize --map MAP --bag PATH | --carmen LOG … --out DIR`: reads the recording,
/// replays it on `config`'s world over the map ([`replay`], every particle kept), and writes
/// into `out`:
///
/// - `trajectory.csv` ([`Replay::trajectory_csv`]) and `trajectory.png` / `.svg` (the
///   estimate, and the truth when given, over the map);
/// - `estimate.mcap`: per update the estimate as `geometry_msgs/msg/PoseWithCovarianceStamped`
///   on `/amcl_pose` and the particles as `geometry_msgs/msg/PoseArray` on
///   `/particle_cloud`, in frame `map`, stamped with the scan's stamp, to open beside the
///   bag ([`crate::recording_outputs::estimate_mcap`]);
/// - with `input.policy` (a `rtqmdp solve navigate` folder of the same map, refused
///   otherwise, before the replay): `decisions.csv`, the real-time Q_MDP and impl 1
///   decisions for the particles at every update
///   ([`crate::recording_outputs::DecisionMakers`]);
/// - `localize.json` ([`RecordingSummary`], the decisions' summary included).
///
/// Files are written atomically.
pub fn localize_recording(
    input: &RecordingInput,
    config: &rtqmdp_tasks::navigate::NavigateConfig,
    options: &ReplayOptions,
    out: &Path,
    progress: impl FnMut(usize, usize),
) -> Result<RecordingSummary, ExperimentError> {
    let t0 = Instant::now();
    let (path, map_path) = match (&input.bag, &input.carmen, &input.map) {
        (Some(p), None, Some(m)) | (None, Some(p), Some(m)) => (p, m),
        _ => {
            return Err(ExperimentError::Invalid {
                field: "--bag / --carmen",
                expected: "one recording (--bag PATH or --carmen LOG) and --map MAP.yaml",
                got: "something else".into(),
            });
        }
    };
    let config = config.clone().with_map(map_path);
    let map = config.load_map()?;
    let world = config.map_world(map)?;
    let reader = rtqmdp_recordings::Options {
        scan_topic: input.scan_topic.clone(),
        odom_topic: input.odom_topic.clone(),
        base_frame: input.base_frame.clone(),
        ..rtqmdp_recordings::Options::default()
    };
    let data = rtqmdp_recordings::Recording::open(path, &reader)?.read_all()?;
    let truth = input.truth.as_deref().map(Truth::from_csv).transpose()?;
    let mount = mount_of(&data, input.laser_pose);
    let params = FilterParams::of(&world)?;
    let mut makers = match &input.policy {
        Some(dir) => {
            let map = on_map(&world)?;
            Some(crate::recording_outputs::DecisionMakers::open(
                dir,
                &map.map,
                options.seed,
            )?)
        }
        None => None,
    };
    let options = &ReplayOptions {
        keep_cloud: usize::MAX,
        ..options.clone()
    };
    let result = replay(
        &world,
        &data,
        mount,
        &params,
        options,
        truth.as_ref(),
        progress,
    )?;
    std::fs::create_dir_all(out).map_err(crate::error::io_error(out))?;
    rtqmdp_policy::write_bytes_atomically(
        &out.join("trajectory.csv"),
        result.trajectory_csv().as_bytes(),
    )?;
    let map = &on_map(&world)?.map;
    let mut plot = rtqmdp_plot::MapPlot::new(
        map,
        &format!("{} on {}", file_name(path), file_name(map_path)),
    );
    if let Some(t) = &truth {
        let pts: Vec<(f64, f64)> = t.rows.iter().map(|(_, p)| (p[0], p[1])).collect();
        plot.add_path(&pts, "truth");
    }
    let est: Vec<(f64, f64)> = result.rows.iter().map(|r| (r.pose[0], r.pose[1])).collect();
    plot.add_path(&est, &format!("estimate ({})", options.filter.name()));
    plot.save_png(out.join("trajectory.png"))?;
    plot.save_svg(out.join("trajectory.svg"))?;
    rtqmdp_policy::write_bytes_atomically(
        &out.join("estimate.mcap"),
        &crate::recording_outputs::estimate_mcap(&result)?,
    )?;
    if input.replay {
        let log = crate::recording_outputs::replay_log(
            &result,
            &world,
            truth.as_ref(),
            &format!(
                "{} on {}: {} localiser",
                file_name(path),
                file_name(map_path),
                options.filter.name()
            ),
        )?;
        rtqmdp_policy::write_bytes_atomically(
            &out.join("replay.html"),
            crate::replay::html(&log)?.as_bytes(),
        )?;
    }
    let decisions = match &mut makers {
        Some(m) => {
            let d = m.decide_along(&result)?;
            rtqmdp_policy::write_bytes_atomically(&out.join("decisions.csv"), d.csv().as_bytes())?;
            Some(d.summary)
        }
        None => None,
    };
    let wall_s = t0.elapsed().as_secs_f64();
    let summary = RecordingSummary {
        recording: path.display().to_string(),
        format: data.format.name(),
        map: map_path.display().to_string(),
        filter: options.filter.name(),
        particles: match options.particles {
            Some(n) => n.to_string(),
            None => {
                let a = params.lidar.adaptive.clone().unwrap_or_default();
                format!("adaptive {}..{}", a.min_particles, a.max_particles)
            }
        },
        particles_median_max: {
            let mut n: Vec<usize> = result.rows.iter().map(|r| r.particles).collect();
            n.sort_unstable();
            (
                n.get(n.len() / 2).copied().unwrap_or(0),
                n.last().copied().unwrap_or(0),
            )
        },
        seed: options.seed,
        start: match options.start {
            RecordingStart::Unknown => "unknown".into(),
            RecordingStart::Known(p) => format!("{p:?}"),
        },
        scans_read: data.scans.len(),
        odometry_read: data.odometry.len(),
        updates: result.rows.len(),
        skipped: result.skipped,
        scans_refused: refused_map(data.refused_scans),
        odometry_refused: refused_map(data.refused_odometry),
        skipped_lines: data.skipped_lines.clone(),
        laser_mount: ([mount.x, mount.y, mount.yaw], mount.upside_down),
        beams: (
            result.layout.beams,
            params.lidar.max_beams.min(result.layout.beams),
        ),
        update_us: result.update_times_us(),
        injections: result.rows.iter().filter(|r| r.injected).count(),
        accuracy: result.accuracy(),
        decisions,
        wall_s,
        scans_per_s: data.scans.len() as f64 / wall_s.max(1e-9),
    };
    let json = serde_json::to_vec_pretty(&summary)?;
    rtqmdp_policy::write_bytes_atomically(&out.join("localize.json"), &json)?;
    Ok(summary)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

/// What `rtqmdp recording PATH --out FILE.json` dumps.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct DumpInput {
    /// A rosbag2 bag folder (metadata.yaml), a .mcap or .db3 file, or a CARMEN log.
    pub path: std::path::PathBuf,
    /// The bag's sensor_msgs/msg/LaserScan topic.
    #[cfg_attr(feature = "clap", arg(long, default_value = "/scan"))]
    pub scan_topic: String,
    /// The bag's nav_msgs/msg/Odometry topic.
    #[cfg_attr(feature = "clap", arg(long, default_value = "/odom"))]
    pub odom_topic: String,
    /// The robot's base frame the laser's mount (from /tf_static) is relative to.
    #[cfg_attr(feature = "clap", arg(long, default_value = "base_link"))]
    pub base_frame: String,
    /// The JSON file to write (atomically).
    #[cfg_attr(feature = "clap", arg(long))]
    pub out: std::path::PathBuf,
}

/// Reads the recording `input.path` and writes its JSON dump (`rtqmdp_recordings::dump`) to
/// `input.out` atomically; returns a one-line summary of what was read.
pub fn dump_to_file(input: &DumpInput) -> Result<String, ExperimentError> {
    let options = rtqmdp_recordings::Options {
        scan_topic: input.scan_topic.clone(),
        odom_topic: input.odom_topic.clone(),
        base_frame: input.base_frame.clone(),
        ..rtqmdp_recordings::Options::default()
    };
    let (data, json) = rtqmdp_recordings::dump::read_and_dump(&input.path, &options)?;
    rtqmdp_policy::write_bytes_atomically(&input.out, &serde_json::to_vec(&json)?)?;
    Ok(rtqmdp_recordings::dump::summary(&data))
}

impl ReplayOptions {
    /// The options of `rtqmdp localize --bag/--carmen`: the flags given, the defaults for the
    /// rest (`lidar`, KLD-sampling's adaptive count, seed 0).
    pub fn from_flags(
        filter: Option<FilterKind>,
        start: RecordingStart,
        particles: Option<usize>,
        seed: Option<u64>,
    ) -> Self {
        let d = Self::default();
        Self {
            filter: filter.unwrap_or(d.filter),
            start,
            particles: particles.or(d.particles),
            seed: seed.unwrap_or(d.seed),
            ..d
        }
    }
}
