//! A simulated recording: a robot wandering a map world, its wheel odometry, its laser scans
//! and the truth, written as a CARMEN log and a truth CSV — test data whose truth is known,
//! for the recording readers and `rtqmdp localize --carmen/--bag` (issue #26).
//!
//! The robot walks with the world's actions chosen by a seeded wander rule: each action, with
//! probability 0.85 the action that moves furthest forward (the first action of largest
//! forward displacement) when the pose two such actions ahead (nominal motion) is free; else
//! an action drawn uniformly among those whose pose two actions ahead is free (standing still
//! when none is). A robot that turns in place keeps finding a free way forward, so the run
//! covers the map instead of spinning on one spot.
//! Odometry integrates the *commanded* motion of every frame, so it drifts from the truth by
//! the world's motion noise as wheel odometry does; scans come at the lidar's rate with the
//! simulator's beam model.

use crate::error::{ExperimentError, io_error};
use rand::RngExt;
use rtqmdp_sim::Simulator;
use rtqmdp_world::{Pose, World, rng_from_seed};
use std::fmt::Write as _;
use std::path::Path;

/// One simulated laser scan.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulatedScan {
    /// Time \[s\].
    pub t: f64,
    /// Ranges \[m\], beam order of the world's lidar (`max_range` for no return).
    pub ranges: Vec<f64>,
    /// The odometry pose at the scan `[x m, y m, θ rad]`.
    pub odometry: [f64; 3],
}

/// A simulated run.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulatedRun {
    /// The scans.
    pub scans: Vec<SimulatedScan>,
    /// Odometry poses `(t s, [x m, y m, θ rad])`, one per frame, in the odometry frame (which
    /// starts at (0, 0, 0) where the robot starts).
    pub odometry: Vec<(f64, [f64; 3])>,
    /// True poses `(t s, [x m, y m, θ rad])`, one per frame.
    pub truth: Vec<(f64, [f64; 3])>,
    /// Actions that collided.
    pub collisions: u64,
}

fn metres(p: &Pose) -> [f64; 3] {
    [p.x / 1000.0, p.y / 1000.0, p.theta]
}

/// Simulates `seconds` of wandering on `world` (a map world) from `start` (mm, rad; free),
/// every random draw from `seed`.
pub fn simulate_run(
    world: &World,
    start: Pose,
    seconds: f64,
    seed: u64,
) -> Result<SimulatedRun, ExperimentError> {
    crate::recording::on_map(world)?;
    if !(seconds.is_finite() && seconds > 0.0 && seconds <= 86_400.0) {
        return Err(ExperimentError::Invalid {
            field: "seconds",
            expected: "a duration in (0, 86400]",
            got: seconds.to_string(),
        });
    }
    let mut sim = Simulator::new(world, start, seed)?;
    let mut rng = rng_from_seed(seed, 41);
    let actions = world.actions.as_slice();
    let ahead_free = |pose: &Pose, a: usize| {
        let m = actions[a].motion;
        let one = pose.compose(&m);
        world.is_pose_free(&one) && world.is_pose_free(&one.compose(&m))
    };
    // wheel odometry starts at its own origin, as a robot's does when it is switched on
    let mut odom = Pose::new(0.0, 0.0, 0.0);
    let mut run = SimulatedRun {
        scans: Vec::new(),
        odometry: vec![(0.0, metres(&odom))],
        truth: vec![(0.0, metres(&start))],
        collisions: 0,
    };
    let forward = (0..actions.len()).max_by(|&a, &b| {
        actions[a]
            .motion
            .dx
            .total_cmp(&actions[b].motion.dx)
            .then(b.cmp(&a))
    });
    let mut free = Vec::with_capacity(actions.len());
    while sim.time() < seconds {
        let pose = sim.pose();
        let current = match forward {
            Some(f) if rng.random::<f64>() < 0.85 && ahead_free(&pose, f) => Some(f),
            _ => {
                free.clear();
                free.extend((0..actions.len()).filter(|&a| ahead_free(&pose, a)));
                (!free.is_empty()).then(|| free[rng.random_range(0..free.len())])
            }
        };
        let outcome = sim.step(current, |f| {
            odom = odom.compose(&f.odometry.delta);
            run.odometry.push((f.t_s, metres(&odom)));
            run.truth.push((f.t_s, metres(&f.true_pose)));
            if let Some(scan) = f.scan {
                run.scans.push(SimulatedScan {
                    t: f.t_s,
                    ranges: scan.ranges.clone(),
                    odometry: metres(&odom),
                });
            }
        });
        if outcome.collided {
            run.collisions += 1;
        }
    }
    Ok(run)
}

impl SimulatedRun {
    /// The run as a CARMEN log: a `PARAM` comment line, then per frame an `ODOM` line and, at
    /// each scan, a `ROBOTLASER1` line (laser type 0, the world lidar's start angle, field of
    /// view, resolution and maximum range, no remissions; the laser pose is the odometry pose
    /// composed with the lidar's offset, the robot pose the odometry pose), stamped with the
    /// frame time and host `sim`. Numbers are written with 6 decimals (ranges 4).
    pub fn carmen_log(&self, world: &World) -> String {
        let map = world.map.as_ref().expect("checked by simulate_run");
        let l = map.lidar.config();
        let angles = map.lidar.angles();
        let start = angles.first().copied().unwrap_or(0.0);
        let res = if angles.len() > 1 {
            angles[1] - angles[0]
        } else {
            l.field_of_view
        };
        let fov = res * angles.len().saturating_sub(1) as f64;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# simulated by rtqmdp: ODOM and ROBOTLASER1 lines, metres and radians"
        );
        let _ = writeln!(out, "PARAM robot_front_laser_max {} 0 sim 0", l.max_range);
        let mut k = 0;
        for (t, p) in &self.odometry {
            let _ = writeln!(
                out,
                "ODOM {:.6} {:.6} {:.6} 0 0 0 {t:.6} sim {t:.6}",
                p[0], p[1], p[2]
            );
            while let Some(s) = self.scans.get(k).filter(|s| s.t <= *t) {
                let [ox, oy, ot] = l.offset;
                let [x, y, th] = s.odometry;
                let (sn, cs) = th.sin_cos();
                let laser = [x + cs * ox - sn * oy, y + sn * ox + cs * oy, th + ot];
                let _ = write!(
                    out,
                    "ROBOTLASER1 0 {start:.6} {fov:.6} {res:.6} {:.3} 0.01 0 {}",
                    l.max_range,
                    s.ranges.len()
                );
                for r in &s.ranges {
                    let _ = write!(out, " {r:.4}");
                }
                let _ = writeln!(
                    out,
                    " 0 {:.6} {:.6} {:.6} {x:.6} {y:.6} {th:.6} 0 0 0 0 0 {:.6} sim {:.6}",
                    laser[0], laser[1], laser[2], s.t, s.t
                );
                k += 1;
            }
        }
        out
    }

    /// The truth as CSV: `t,x,y,theta` (s, m, m, rad).
    pub fn truth_csv(&self) -> String {
        let mut out = String::from("t,x,y,theta\n");
        for (t, p) in &self.truth {
            let _ = writeln!(out, "{t:.6},{:.6},{:.6},{:.6}", p[0], p[1], p[2]);
        }
        out
    }

    /// Writes `run.log` (CARMEN) and `truth.csv` into `dir` (created), each atomically.
    pub fn write(&self, world: &World, dir: &Path) -> Result<(), ExperimentError> {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        rtqmdp_policy::write_bytes_atomically(
            &dir.join("run.log"),
            self.carmen_log(world).as_bytes(),
        )?;
        rtqmdp_policy::write_bytes_atomically(&dir.join("truth.csv"), self.truth_csv().as_bytes())?;
        Ok(())
    }
}

/// What `rtqmdp simulate-recording` simulates (metres and radians).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct SimulateInput {
    /// The map (a map_server YAML).
    #[cfg_attr(feature = "clap", arg(long))]
    pub map: std::path::PathBuf,
    /// Simulated time \[s\].
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 60.0))]
    pub seconds: f64,
    /// Seed of every random draw (start, wander, motion noise, lidar noise).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0))]
    pub seed: u64,
    /// The start X,Y,YAW (m, m, rad); by default a free pose drawn from the seed.
    #[cfg_attr(feature = "clap", arg(long, value_parser = crate::recording::parse_triple, allow_hyphen_values = true))]
    pub start: Option<[f64; 3]>,
    /// Output folder: run.log (CARMEN) and truth.csv.
    #[cfg_attr(feature = "clap", arg(long))]
    pub out: std::path::PathBuf,
}

/// Simulates `input` on `config`'s world over `input.map` and writes `run.log` and
/// `truth.csv` into `input.out`; returns the run.
pub fn simulate_to_folder(
    input: &SimulateInput,
    config: &rtqmdp_tasks::navigate::NavigateConfig,
) -> Result<SimulatedRun, ExperimentError> {
    let config = config.clone().with_map(&input.map);
    let world = config.map_world(config.load_map()?)?;
    let start = match input.start {
        Some([x, y, t]) => Pose::new(x * 1000.0, y * 1000.0, t),
        None => {
            let mut rng = rng_from_seed(input.seed, 42);
            world
                .map
                .as_ref()
                .and_then(|m| m.sample_free_pose(&mut rng))
                .ok_or(ExperimentError::Invalid {
                    field: "map",
                    expected: "a map with free space for the footprint",
                    got: "no free pose".into(),
                })?
        }
    };
    let run = simulate_run(&world, start, input.seconds, input.seed)?;
    run.write(&world, &input.out)?;
    Ok(run)
}
