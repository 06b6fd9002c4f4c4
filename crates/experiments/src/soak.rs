//! Soak (issue #7 item 5): the goalkeeper's closed loop for many consecutive steps with one
//! simulator, one particle filter and one real-time Q_MDP policy, to check that memory stays
//! flat and the latency percentiles do not drift.
//!
//! One **step** is one decision cycle: real-time Q_MDP decides on the filter's current
//! particles and ball estimate, the simulator executes the chosen 0.5 s action with its
//! `camera.frames_per_action` (12) camera frames, and the filter is updated with every frame.
//! The step's *filter time* is the sum of those frame updates, its *decision time* the one
//! `decide` call, both measured with [`Instant`] in ns.
//!
//! Episodes follow one another without a pause: when the true state is final for the keeper,
//! out of its domain (off the grid's box, into a wall, the ball touched) or after
//! [`SoakConfig::max_episode_steps`] steps, the robot is moved to a seeded random free pose in
//! the grid's box with a seeded random ball (the pair regular for the task), the filter is
//! reset uniformly over the field and the ball estimate forgotten; the same simulator, filter
//! and policy objects go on. The head tracks the ball when it can ([`HeadMode::TrackBall`]);
//! the ball estimate handed to the policy is the last ball detection of the previous action
//! (robot frame), or *not seen* when the action saw none.
//!
//! Per window of [`SoakConfig::window`] steps: p50/p99/max/mean of both times, resident
//! memory (`VmRSS`) at the end of the window, the 1-minute load average, episode outcomes.
//! The timing buffers are allocated once for a window's length and reused; nothing in the
//! per-step loop grows.

use crate::ExperimentError;
use rtqmdp_decide::{Belief, RealTimeQmdp, RtConfig, Solved, StandStillRule};
use rtqmdp_filter::{FilterKind, Target, pose_filter};
use rtqmdp_sim::{HeadMode, Simulator};
use rtqmdp_tasks::BallEstimate;
use rtqmdp_tasks::KeeperTask;
use rtqmdp_tasks::keeper::KeeperClass;
use rtqmdp_world::{Pose, Rng64, rng_from_seed, splitmix64};
use serde::Serialize;
use std::time::Instant;

/// What to run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SoakConfig {
    /// Consecutive steps (decision cycles).
    pub steps: u64,
    /// Seed of the simulator, the filter, the episode starts and the decisions.
    pub seed: u64,
    /// Particles N of the filter.
    pub particles: usize,
    /// Steps per reported window.
    pub window: usize,
    /// An episode ends after this many steps if nothing else ended it.
    pub max_episode_steps: usize,
    /// The filter (uniform MCL by default).
    #[serde(serialize_with = "filter_name")]
    pub filter: FilterKind,
}

fn filter_name<S: serde::Serializer>(k: &FilterKind, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(crate::return_trials::filter_name(*k))
}

impl Default for SoakConfig {
    fn default() -> Self {
        Self {
            steps: 1_000_000,
            seed: 1,
            particles: 1000,
            window: 10_000,
            max_episode_steps: 200,
            filter: FilterKind::Uniform,
        }
    }
}

/// Percentiles of one window's times \[µs\] (nearest rank).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Latency {
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Maximum.
    pub max_us: f64,
    /// Mean.
    pub mean_us: f64,
}

impl Latency {
    /// Sorts `ns` in place (no allocation) and summarises it; NaN when empty.
    fn of(ns: &mut [u64]) -> Self {
        if ns.is_empty() {
            return Self {
                p50_us: f64::NAN,
                p99_us: f64::NAN,
                max_us: f64::NAN,
                mean_us: f64::NAN,
            };
        }
        ns.sort_unstable();
        let n = ns.len();
        let rank = |q: f64| ns[((q * n as f64).ceil() as usize).clamp(1, n) - 1] as f64 * 1e-3;
        let mean = ns.iter().map(|&x| x as f64).sum::<f64>() / n as f64 * 1e-3;
        Self {
            p50_us: rank(0.5),
            p99_us: rank(0.99),
            max_us: ns[n - 1] as f64 * 1e-3,
            mean_us: mean,
        }
    }
}

/// One window of consecutive steps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SoakWindow {
    /// First step of the window (0-based).
    pub first_step: u64,
    /// One past the last step.
    pub end_step: u64,
    /// Filter time per step (all frames of the step's action).
    pub filter: Latency,
    /// Decision time per step.
    pub decision: Latency,
    /// Resident memory at the end of the window \[MiB\] (`VmRSS`; `None` off Linux).
    pub rss_mib: Option<f64>,
    /// 1-minute load average at the end of the window (`/proc/loadavg`).
    pub load1: Option<f64>,
    /// Wall time since the loop began, at the end of the window \[s\].
    pub elapsed_s: f64,
    /// Episodes that ended in a final state in this window.
    pub finals: u64,
    /// Episodes that ended out of the domain.
    pub out_of_domain: u64,
    /// Episodes that hit the step cap.
    pub capped: u64,
    /// Steps in which the policy chose to stand still.
    pub stand_still: u64,
    /// Filter resets from an observation in this window (every particle eliminated; the
    /// costly frames behind the filter's tail).
    pub filter_resets: u64,
    /// Time this thread spent runnable but waiting for a CPU during the window \[ms\]
    /// (`/proc/thread-self/schedstat`): the other processes' share of the window's wall time.
    pub runqueue_wait_ms: Option<f64>,
    /// Involuntary context switches of this thread during the window (preemptions).
    pub preemptions: Option<u64>,
}

/// First against last window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SoakSummary {
    /// Steps run.
    pub steps: u64,
    /// Windows reported.
    pub windows: usize,
    /// Episodes begun (the first included).
    pub episodes: u64,
    /// Wall time of the loop \[s\].
    pub wall_s: f64,
    /// Steps per second of wall time.
    pub steps_per_s: f64,
    /// Filter p99 of the first window \[µs\].
    pub filter_p99_first_us: f64,
    /// Filter p99 of the last window \[µs\].
    pub filter_p99_last_us: f64,
    /// Last / first.
    pub filter_p99_ratio: f64,
    /// Smallest and largest filter p99 over the windows \[µs\].
    pub filter_p99_range_us: (f64, f64),
    /// Decision p99 of the first window \[µs\].
    pub decision_p99_first_us: f64,
    /// Decision p99 of the last window \[µs\].
    pub decision_p99_last_us: f64,
    /// Last / first.
    pub decision_p99_ratio: f64,
    /// Smallest and largest decision p99 over the windows \[µs\].
    pub decision_p99_range_us: (f64, f64),
    /// Largest single decision time \[µs\].
    pub decision_max_us: f64,
    /// Resident memory after the set-up, before the first step \[MiB\].
    pub rss_before_mib: Option<f64>,
    /// Resident memory at the end of the first window \[MiB\].
    pub rss_first_mib: Option<f64>,
    /// Resident memory at the end of the last window \[MiB\].
    pub rss_last_mib: Option<f64>,
    /// Last − first \[MiB\].
    pub rss_growth_mib: Option<f64>,
    /// Peak resident memory of the process at the end (`VmHWM`) \[MiB\].
    pub rss_peak_mib: Option<f64>,
    /// Episodes ended by a final state, out of the domain, by the cap.
    pub finals: u64,
    /// See `finals`.
    pub out_of_domain: u64,
    /// See `finals`.
    pub capped: u64,
    /// 1-minute load average at the end of the first and of the last window.
    pub load1_first_last: (Option<f64>, Option<f64>),
    /// Time spent waiting for a CPU over the whole loop \[s\] (Linux).
    pub runqueue_wait_s: Option<f64>,
    /// FNV-1a digest of the action sequence (255 = stand still), hex: equal for equal runs.
    pub action_digest: String,
}

/// Everything a soak produced.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SoakReport {
    /// What was run.
    pub config: SoakConfig,
    /// The windows in order.
    pub windows: Vec<SoakWindow>,
    /// First against last window.
    pub summary: SoakSummary,
}

/// Progress of a running soak.
#[derive(Debug, Clone, Copy)]
pub enum SoakEvent<'a> {
    /// One step is done: its index and the action it took (`None` = stand still).
    Step {
        /// 0-based.
        step: u64,
        /// The action.
        action: Option<usize>,
    },
    /// A window is complete.
    Window(&'a SoakWindow),
}

/// A value of `/proc/self/status` (`VmRSS`, `VmHWM`, ...) in MiB; `None` when unavailable.
pub fn proc_status_mib(key: &str) -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s
        .lines()
        .find(|l| l.strip_prefix(key).is_some_and(|r| r.starts_with(':')))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Resident memory of this process now \[MiB\] (`VmRSS`).
pub fn rss_mib() -> Option<f64> {
    proc_status_mib("VmRSS")
}

/// Nanoseconds this thread has waited on a run queue (`/proc/thread-self/schedstat`, second
/// field).
pub fn runqueue_wait_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

/// Involuntary context switches of this thread so far (`/proc/thread-self/status`).
pub fn preemptions() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/status").ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("nonvoluntary_ctxt_switches:"))?
        .trim()
        .parse()
        .ok()
}

/// The 1-minute load average (`/proc/loadavg`).
pub fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Real-time Q_MDP as the Fig. 6 protocol configures it for the keeper (standing still when
/// final particles vote for it), seeded with `seed`.
pub fn keeper_policy<'p>(
    solved: Solved<'p, KeeperTask>,
    seed: u64,
) -> Result<RealTimeQmdp<'p, KeeperTask>, ExperimentError> {
    Ok(RealTimeQmdp::new(
        solved,
        RtConfig {
            seed,
            stand_still: StandStillRule::Voted,
            ..RtConfig::default()
        },
    )?)
}

/// How an episode ended.
enum End {
    Final,
    Out,
    Cap,
}

/// Draws a start: a free pose inside the grid's box and a ball at a free field position such
/// that the keeper state is regular.
fn random_start(task: &KeeperTask, rng: &mut Rng64) -> Result<(Pose, (f64, f64)), ExperimentError> {
    let field = &task.world().field;
    let g = &task.config().grid;
    for _ in 0..100_000 {
        let p = field.sample_free_pose(rng);
        if !(p.x >= g.x.lo && p.x < g.x.hi && p.y >= g.y.lo && p.y < g.y.hi) {
            continue;
        }
        let b = field.sample_free_pose(rng);
        let ball = (b.x, b.y);
        if task.classify(&p, task.ball_from_field(&p, Some(ball))) == KeeperClass::Regular {
            return Ok((p, ball));
        }
    }
    Err(ExperimentError::Invalid {
        field: "start",
        expected: "a regular keeper start within 100000 draws",
        got: "none".into(),
    })
}

/// Runs the soak: `cfg.steps` consecutive decision cycles of the keeper on `solved`, calling
/// `on_event` after every step and every window.
///
/// Random streams: the simulator `rng_from_seed(seed, 0|1)`, the filter `(seed, 2)`, the
/// episode starts `(seed, 7)`; the policy is seeded with `splitmix64(seed ^ 0x50a4)` so that its
/// per-decision streams do not coincide with those.
pub fn run(
    solved: Solved<'_, KeeperTask>,
    cfg: &SoakConfig,
    on_event: &mut dyn FnMut(SoakEvent<'_>),
) -> Result<SoakReport, ExperimentError> {
    if cfg.steps == 0 {
        return Err(ExperimentError::Invalid {
            field: "steps",
            expected: "at least 1",
            got: "0".into(),
        });
    }
    if cfg.particles == 0 {
        return Err(ExperimentError::Invalid {
            field: "particles",
            expected: "at least 1",
            got: "0".into(),
        });
    }
    if cfg.window == 0 {
        return Err(ExperimentError::Invalid {
            field: "window",
            expected: "at least 1",
            got: "0".into(),
        });
    }
    if cfg.max_episode_steps == 0 {
        return Err(ExperimentError::Invalid {
            field: "max_episode_steps",
            expected: "at least 1",
            got: "0".into(),
        });
    }
    let task = solved.task();
    let world = task.world();
    let mut start_rng = rng_from_seed(cfg.seed, 7);
    let mut frng = rng_from_seed(cfg.seed, 2);
    let (start, ball) = random_start(task, &mut start_rng)?;
    let mut sim = Simulator::new(world, start, cfg.seed)?;
    sim.set_head(HeadMode::TrackBall);
    sim.set_ball(Some(ball));
    let mut filter = pose_filter(world, cfg.filter, cfg.particles, &mut frng);
    let mut policy = keeper_policy(solved, splitmix64(cfg.seed ^ 0x50a4))?;

    let window = cfg
        .window
        .min(usize::try_from(cfg.steps).unwrap_or(usize::MAX));
    let mut filter_ns: Vec<u64> = Vec::with_capacity(window);
    let mut decision_ns: Vec<u64> = Vec::with_capacity(window);
    let n_windows = cfg.steps.div_ceil(window as u64);
    let mut windows: Vec<SoakWindow> = Vec::with_capacity(usize::try_from(n_windows).unwrap_or(0));
    let mut ball_estimate = BallEstimate::NotSeen;
    let mut episode_steps = 0usize;
    let mut episodes = 1u64;
    let (mut finals, mut outs, mut capped, mut stand) = (0u64, 0u64, 0u64, 0u64);
    let mut digest = rtqmdp_world::FNV1A64_OFFSET;
    let mut window_first = 0u64;
    let mut decision_max_ns = 0u64;
    let mut resets_before = filter.stats().resets;
    let mut wait_before = runqueue_wait_ns();
    let mut preempt_before = preemptions();
    let rss_before = rss_mib();
    let t0 = Instant::now();

    for step in 0..cfg.steps {
        // Episode end on the true state, then a new start with the same objects.
        let pose = sim.pose();
        let end = match task.classify(&pose, task.ball_from_field(&pose, sim.ball())) {
            KeeperClass::Final(..) => Some(End::Final),
            KeeperClass::OutOfDomain => Some(End::Out),
            KeeperClass::Regular if episode_steps >= cfg.max_episode_steps => Some(End::Cap),
            KeeperClass::Regular => None,
        };
        if let Some(end) = end {
            match end {
                End::Final => finals += 1,
                End::Out => outs += 1,
                End::Cap => capped += 1,
            }
            let (p, b) = random_start(task, &mut start_rng)?;
            sim.kidnap(p)?;
            sim.set_ball(Some(b));
            filter.reset_uniform(&mut frng);
            ball_estimate = BallEstimate::NotSeen;
            episode_steps = 0;
            episodes += 1;
        }

        let t = Instant::now();
        let action = policy
            .decide(&Belief::from_filter(&filter, ball_estimate))?
            .choice
            .action();
        let d_ns = t.elapsed().as_nanos() as u64;

        let mut f_ns = 0u64;
        let mut seen = None;
        sim.step(action, |frame| {
            let t = Instant::now();
            filter.update(Some(&frame.odometry), frame.detections, &mut frng);
            f_ns += t.elapsed().as_nanos() as u64;
            if let Some(d) = frame
                .detections
                .iter()
                .rev()
                .find(|d| d.target == Target::Ball)
            {
                seen = Some(BallEstimate::RobotFrame {
                    r: d.distance,
                    phi: d.bearing,
                });
            }
        });
        ball_estimate = seen.unwrap_or(BallEstimate::NotSeen);
        episode_steps += 1;
        stand += action.is_none() as u64;
        digest = rtqmdp_world::fnv1a64_step(digest, action.map_or(255, |a| a as u8));
        decision_max_ns = decision_max_ns.max(d_ns);
        filter_ns.push(f_ns);
        decision_ns.push(d_ns);
        on_event(SoakEvent::Step { step, action });

        if filter_ns.len() == window || step + 1 == cfg.steps {
            let (wait_now, preempt_now) = (runqueue_wait_ns(), preemptions());
            let w = SoakWindow {
                first_step: window_first,
                end_step: step + 1,
                filter: Latency::of(&mut filter_ns),
                decision: Latency::of(&mut decision_ns),
                rss_mib: rss_mib(),
                load1: load_average(),
                elapsed_s: t0.elapsed().as_secs_f64(),
                finals,
                out_of_domain: outs,
                capped,
                stand_still: stand,
                filter_resets: filter.stats().resets - resets_before,
                runqueue_wait_ms: wait_before
                    .zip(wait_now)
                    .map(|(a, b)| b.saturating_sub(a) as f64 * 1e-6),
                preemptions: preempt_before
                    .zip(preempt_now)
                    .map(|(a, b)| b.saturating_sub(a)),
            };
            resets_before = filter.stats().resets;
            (wait_before, preempt_before) = (wait_now, preempt_now);
            on_event(SoakEvent::Window(&w));
            windows.push(w);
            filter_ns.clear();
            decision_ns.clear();
            window_first = step + 1;
            (finals, outs, capped, stand) = (0, 0, 0, 0);
        }
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let summary = summarize(
        cfg,
        &windows,
        episodes,
        wall_s,
        decision_max_ns,
        rss_before,
        digest,
    );
    Ok(SoakReport {
        config: *cfg,
        windows,
        summary,
    })
}

fn summarize(
    cfg: &SoakConfig,
    w: &[SoakWindow],
    episodes: u64,
    wall_s: f64,
    decision_max_ns: u64,
    rss_before: Option<f64>,
    digest: u64,
) -> SoakSummary {
    let (first, last) = (&w[0], &w[w.len() - 1]);
    let range = |f: &dyn Fn(&SoakWindow) -> f64| {
        w.iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                (lo.min(x), hi.max(x))
            })
    };
    SoakSummary {
        steps: cfg.steps,
        windows: w.len(),
        episodes,
        wall_s,
        steps_per_s: cfg.steps as f64 / wall_s,
        filter_p99_first_us: first.filter.p99_us,
        filter_p99_last_us: last.filter.p99_us,
        filter_p99_ratio: last.filter.p99_us / first.filter.p99_us,
        filter_p99_range_us: range(&|x| x.filter.p99_us),
        decision_p99_first_us: first.decision.p99_us,
        decision_p99_last_us: last.decision.p99_us,
        decision_p99_ratio: last.decision.p99_us / first.decision.p99_us,
        decision_p99_range_us: range(&|x| x.decision.p99_us),
        decision_max_us: decision_max_ns as f64 * 1e-3,
        rss_before_mib: rss_before,
        rss_first_mib: first.rss_mib,
        rss_last_mib: last.rss_mib,
        rss_growth_mib: first.rss_mib.zip(last.rss_mib).map(|(a, b)| b - a),
        rss_peak_mib: proc_status_mib("VmHWM"),
        finals: w.iter().map(|x| x.finals).sum(),
        out_of_domain: w.iter().map(|x| x.out_of_domain).sum(),
        capped: w.iter().map(|x| x.capped).sum(),
        load1_first_last: (first.load1, last.load1),
        runqueue_wait_s: w
            .iter()
            .map(|x| x.runqueue_wait_ms)
            .sum::<Option<f64>>()
            .map(|ms| ms * 1e-3),
        action_digest: format!("{digest:016x}"),
    }
}

/// `soak.csv`: one row per window, µs and MiB, `nan` where unknown.
pub fn to_csv(report: &SoakReport) -> String {
    let opt = |x: Option<f64>| x.map_or_else(|| "nan".to_string(), |v| format!("{v:.3}"));
    let mut s = String::from(
        "first_step,end_step,filter_p50_us,filter_p99_us,filter_max_us,filter_mean_us,decision_p50_us,decision_p99_us,decision_max_us,decision_mean_us,rss_mib,load1,elapsed_s,finals,out_of_domain,capped,stand_still,filter_resets,runqueue_wait_ms,preemptions\n",
    );
    for w in &report.windows {
        s.push_str(&format!(
            "{},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{},{},{:.3},{},{},{},{},{},{},{}\n",
            w.first_step,
            w.end_step,
            w.filter.p50_us,
            w.filter.p99_us,
            w.filter.max_us,
            w.filter.mean_us,
            w.decision.p50_us,
            w.decision.p99_us,
            w.decision.max_us,
            w.decision.mean_us,
            opt(w.rss_mib),
            opt(w.load1),
            w.elapsed_s,
            w.finals,
            w.out_of_domain,
            w.capped,
            w.stand_still,
            w.filter_resets,
            opt(w.runqueue_wait_ms),
            w.preemptions.map_or_else(|| "nan".to_string(), |v| v.to_string())
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use rtqmdp_tasks::KeeperConfig;
    use rtqmdp_tasks::config::{AxisConfig, TransitionConfig};

    /// The keeper with a coarse ball grid and few samples (built in well under a second), with
    /// a synthetic but valid V\* and π\* (this crate has no solver; the soak only needs the
    /// decisions to be real work and deterministic).
    fn task() -> KeeperTask {
        let mut c = KeeperConfig {
            transitions: TransitionConfig {
                pose_samples: 500,
                ball_samples: 200,
                seed: 3,
            },
            ..KeeperConfig::default()
        };
        c.grid.r = AxisConfig {
            lo: 120.0,
            hi: 2020.0,
            width: 380.0,
        };
        c.grid.phi = AxisConfig {
            lo: -92.0,
            hi: 92.0,
            width: 46.0,
        };
        KeeperTask::new(c).unwrap()
    }

    fn tables(t: &KeeperTask) -> (Vec<f32>, Vec<u8>) {
        let n_pose = t.pose_grid().len();
        let n = n_pose * t.n_ball() + n_pose;
        let values = (0..n).map(|s| -((s % 53) as f32)).collect();
        let policy = (0..n).map(|s| ((s * 7) % 40) as u8).collect();
        (values, policy)
    }

    fn actions(
        solved: Solved<'_, KeeperTask>,
        cfg: &SoakConfig,
    ) -> (SoakReport, Vec<Option<usize>>) {
        let mut acts = Vec::new();
        let mut windows = 0;
        let r = run(solved, cfg, &mut |e| match e {
            SoakEvent::Step { step, action } => {
                assert_eq!(step as usize, acts.len());
                acts.push(action);
            }
            SoakEvent::Window(_) => windows += 1,
        })
        .unwrap();
        assert_eq!(windows, r.windows.len());
        (r, acts)
    }

    #[test]
    fn soak_windows_latencies_and_determinism() {
        let t = task();
        let (v, p) = tables(&t);
        let solved = Solved::new(&t, &v, &p).unwrap();
        let cfg = SoakConfig {
            steps: 300,
            seed: 9,
            window: 100,
            max_episode_steps: 40,
            ..SoakConfig::default()
        };
        let (a, acts_a) = actions(solved, &cfg);
        assert_eq!(a.windows.len(), 3);
        assert_eq!(acts_a.len(), 300);
        for (k, w) in a.windows.iter().enumerate() {
            assert_eq!(
                (w.first_step, w.end_step),
                (100 * k as u64, 100 * (k as u64 + 1))
            );
            for l in [w.filter, w.decision] {
                assert!(
                    l.p50_us > 0.0 && l.p50_us <= l.p99_us && l.p99_us <= l.max_us,
                    "{l:?}"
                );
            }
            if cfg!(target_os = "linux") {
                assert!(w.rss_mib.unwrap() > 0.0);
                assert!(w.runqueue_wait_ms.is_some() && w.preemptions.is_some());
            }
        }
        // At most 40 steps per episode: at least 300 / 41 episodes.
        assert!(a.summary.episodes >= 8, "{:?}", a.summary);
        assert!(acts_a.iter().any(|x| x.is_some()));
        let (b, acts_b) = actions(solved, &cfg);
        assert_eq!(acts_a, acts_b);
        assert_eq!(a.summary.action_digest, b.summary.action_digest);
        assert_eq!(a.summary.episodes, b.summary.episodes);
        let other = run(solved, &SoakConfig { seed: 10, ..cfg }, &mut |_| {}).unwrap();
        assert_ne!(other.summary.action_digest, a.summary.action_digest);
        let csv = to_csv(&a);
        assert_eq!(csv.lines().count(), 4);
        assert!(csv.lines().all(|l| l.split(',').count() == 20));
    }

    #[test]
    fn soak_rejects_bad_config_and_keeps_a_short_last_window() {
        let t = task();
        let (v, p) = tables(&t);
        let solved = Solved::new(&t, &v, &p).unwrap();
        assert!(
            run(
                solved,
                &SoakConfig {
                    steps: 0,
                    ..SoakConfig::default()
                },
                &mut |_| {}
            )
            .is_err()
        );
        assert!(
            run(
                solved,
                &SoakConfig {
                    steps: 5,
                    window: 0,
                    ..SoakConfig::default()
                },
                &mut |_| {}
            )
            .is_err()
        );
        let r = run(
            solved,
            &SoakConfig {
                steps: 25,
                window: 10,
                ..SoakConfig::default()
            },
            &mut |_| {},
        )
        .unwrap();
        let ends: Vec<u64> = r.windows.iter().map(|w| w.end_step).collect();
        assert_eq!(ends, [10, 20, 25]);
    }
}
