//! The decision benchmark behind `rtqmdp bench decide --json`, the anytime measurement, and
//! belief generators for experiments.
//!
//! Timings are wall-clock times of single calls to the real decision code on the calling
//! thread (one core); percentiles are nearest-rank over all timed calls. Only the agreement
//! and anytime-free parts may use rayon, and their results do not depend on the thread count
//! (every belief has its own seed and results are kept in belief order).

use rtqmdp_decide::{
    Belief, Choice, DecideError, ExactQmdp, ParticleTask, RealTimeQmdp, RtConfig, Solved,
};
use rtqmdp_tasks::BallEstimate;

/// A refused benchmark option, as the decision makers report theirs.
fn bad_config(field: &str, expected: impl Into<String>, found: impl ToString) -> DecideError {
    DecideError::Config {
        field: field.into(),
        expected: expected.into(),
        found: found.to_string(),
    }
}
use rand::RngExt;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use rtqmdp_tasks::KeeperTask;
use rtqmdp_world::{Field, Pose, rng_from_seed};
use std::f64::consts::PI;
use std::time::{Duration, Instant};

/// Fills `out` with `n` poses drawn from independent normals about `center` (σ `std_xy` mm in
/// x and y, `std_theta` rad in θ), redrawing poses that are not free (up to 100 tries each,
/// then the centre is used).
pub fn gaussian_belief<R: rand::Rng + ?Sized>(
    center: &Pose,
    std_xy: f64,
    std_theta: f64,
    n: usize,
    field: &Field,
    rng: &mut R,
    out: &mut Vec<Pose>,
) {
    out.clear();
    let nxy = Normal::new(0.0, std_xy.max(0.0)).expect("finite σ");
    let nt = Normal::new(0.0, std_theta.max(0.0)).expect("finite σ");
    for _ in 0..n {
        let mut p = *center;
        for _ in 0..100 {
            let q = Pose::new(
                center.x + nxy.sample(rng),
                center.y + nxy.sample(rng),
                center.theta + nt.sample(rng),
            );
            if field.is_pose_free(&q) {
                p = q;
                break;
            }
        }
        out.push(p);
    }
}

/// Fills `out` with `n` free poses uniform over `[x0, x1) × [y0, y1)` with θ uniform.
pub fn uniform_belief<R: rand::Rng + ?Sized>(
    x: (f64, f64),
    y: (f64, f64),
    n: usize,
    field: &Field,
    rng: &mut R,
    out: &mut Vec<Pose>,
) {
    out.clear();
    while out.len() < n {
        let p = Pose::new(
            rng.random_range(x.0..x.1),
            rng.random_range(y.0..y.1),
            rng.random_range(-PI..PI),
        );
        if field.is_pose_free(&p) {
            out.push(p);
        }
    }
}

/// Options of [`bench_decide`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BenchOptions {
    /// Particles per belief N.
    pub particles: usize,
    /// Beliefs per scenario.
    pub beliefs: usize,
    /// Timed real-time decisions per belief (each with its own seed).
    pub repeats: usize,
    /// Passes over every (belief, repeat) pair: the same seeded decisions timed again, so
    /// that each decision's fastest time (its cost without interruptions) can be told apart
    /// from the machine's stalls.
    pub rounds: usize,
    /// Beliefs per scenario timed with exact Q_MDP.
    pub exact_beliefs: usize,
    /// Random beliefs for the agreement between real-time and exact Q_MDP.
    pub agreement_beliefs: usize,
    /// Anytime budget \[µs\] for the decision-change measurement (0 skips it).
    pub anytime_budget_us: f64,
    /// Seed of every belief and decision.
    pub seed: u64,
    /// Real-time Q_MDP configuration (its seed is replaced per decision).
    pub config: RtConfig,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            particles: 1000,
            beliefs: 200,
            repeats: 5,
            rounds: 5,
            exact_beliefs: 50,
            agreement_beliefs: 1000,
            anytime_budget_us: 100.0,
            seed: 1,
            config: RtConfig::default(),
        }
    }
}

/// Median, 99th percentile and maximum \[µs\].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

impl Percentiles {
    /// From samples in µs (NaN when empty).
    pub fn of(samples: &[f64]) -> Self {
        if samples.is_empty() {
            return Self {
                p50: f64::NAN,
                p99: f64::NAN,
                max: f64::NAN,
            };
        }
        let mut v = samples.to_vec();
        v.sort_by(f64::total_cmp);
        let rank = |q: f64| crate::stats::nearest_rank(&v, q);
        Self {
            p50: rank(0.5),
            p99: rank(0.99),
            max: v[v.len() - 1],
        }
    }
}

/// One scenario of the benchmark.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ScenarioReport {
    /// `"concentrated"`, `"wide"` or `"uniform"`.
    pub name: String,
    /// Real-time Q_MDP per decision \[µs\], wall clock: every timed call of every round.
    pub rtqmdp_us: Percentiles,
    /// Real-time Q_MDP per decision \[µs\], the fastest of the rounds for each (belief,
    /// repeat) pair: the decision's own cost, without the machine's interruptions.
    pub rtqmdp_min_of_rounds_us: Percentiles,
    /// Exact Q_MDP per decision \[µs\].
    pub exact_us: Percentiles,
    /// Mean number of options the Q stage evaluated.
    pub candidates_mean: f64,
    /// Mean number of walking actions with a vote.
    pub voted_actions_mean: f64,
    /// Fewest walking actions with a vote over the scenario's beliefs.
    pub voted_actions_min: usize,
    /// Mean distinct cells of a belief (exact Q_MDP's histogram).
    pub cells_mean: f64,
    /// Timed real-time decisions: distinct (belief, repeat) pairs, each timed once per round.
    pub decisions: usize,
    /// Timed exact decisions.
    pub exact_decisions: usize,
    /// Share of the scenario's exact-timed beliefs where real-time and exact Q_MDP agree.
    pub agreement: f64,
    /// The anytime measurement on the scenario's beliefs, if run.
    pub anytime: Option<AnytimeReport>,
}

/// How often an anytime budget changes the decision against the full computation.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AnytimeReport {
    /// The budget \[µs\].
    pub budget_us: f64,
    /// Decisions compared.
    pub decisions: usize,
    /// Decisions where the anytime choice differs from the full one.
    pub changed: usize,
    /// `changed / decisions`.
    pub changed_fraction: f64,
    /// Mean share of the particles evaluated before the deadline.
    pub evaluated_fraction_mean: f64,
    /// Wall time of the anytime calls \[µs\].
    pub elapsed_us: Percentiles,
}

/// The JSON of `rtqmdp bench decide`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BenchReport {
    /// N.
    pub particles: usize,
    /// Concentrated and wide.
    pub scenarios: Vec<ScenarioReport>,
    /// Share of `agreement_beliefs` random beliefs where real-time and exact Q_MDP choose the
    /// same option.
    pub agreement: f64,
    /// Random beliefs behind `agreement`.
    pub agreement_beliefs: usize,
    /// Share where exact Q_MDP values the real-time choice within 1 (one step's cost) of its
    /// own best.
    pub agreement_within_1: f64,
    /// Mean of (exact Q of the exact choice − exact Q of the real-time choice).
    pub regret_mean: f64,
    /// The machine's stalls seen by the benchmark thread while it spins, for reading the
    /// wall-clock p99: a decision of t µs is hit with probability ≈ t × `stalls_per_s` / 10⁶.
    pub machine: MachineStalls,
    /// How the beliefs were made, for the record.
    pub setup: serde_json::Value,
}

/// Interruptions of a spinning thread (timer ticks, other processes, the hypervisor), measured
/// as gaps of more than [`MachineStalls::THRESHOLD_US`] between consecutive clock reads.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MachineStalls {
    /// How long the thread spun \[s\].
    pub probe_s: f64,
    /// Gaps longer than the threshold, per second.
    pub stalls_per_s: f64,
    /// Their mean length \[µs\].
    pub stall_mean_us: f64,
    /// The longest \[µs\].
    pub stall_max_us: f64,
}

impl MachineStalls {
    /// A gap between two clock reads longer than this \[µs\] counts as a stall.
    pub const THRESHOLD_US: f64 = 5.0;

    /// Spins for `seconds` reading the clock.
    pub fn measure(seconds: f64) -> Self {
        let t0 = Instant::now();
        let mut prev = t0;
        let (mut count, mut sum, mut max) = (0u64, 0.0f64, 0.0f64);
        let limit = Duration::from_secs_f64(seconds.max(0.0));
        loop {
            let now = Instant::now();
            let gap = (now - prev).as_secs_f64() * 1e6;
            if gap > Self::THRESHOLD_US {
                count += 1;
                sum += gap;
                max = max.max(gap);
            }
            prev = now;
            if now - t0 >= limit {
                break;
            }
        }
        let probe_s = t0.elapsed().as_secs_f64();
        MachineStalls {
            probe_s,
            stalls_per_s: count as f64 / probe_s,
            stall_mean_us: if count > 0 { sum / count as f64 } else { 0.0 },
            stall_max_us: max,
        }
    }
}

/// A set of beliefs with a shared uniform weight vector.
pub struct BeliefSet {
    /// Particles of each belief.
    pub particles: Vec<Vec<Pose>>,
    /// Ball of each belief.
    pub balls: Vec<BallEstimate>,
    /// Uniform weights (1/N), shared.
    pub weights: Vec<f64>,
}

impl BeliefSet {
    /// Number of beliefs.
    pub fn len(&self) -> usize {
        self.particles.len()
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.particles.is_empty()
    }
    /// Belief `i`.
    pub fn get(&self, i: usize) -> Belief<'_, BallEstimate> {
        Belief::new(
            &self.particles[i],
            &self.weights[..self.particles[i].len()],
            self.balls[i],
        )
    }
}

/// A random ball estimate: not seen half of the time, otherwise seen in the robot frame at
/// r ∈ [200, 1900) mm, φ ∈ [−85°, 85°).
pub fn random_ball<R: rand::Rng + ?Sized>(rng: &mut R) -> BallEstimate {
    if rng.random_bool(0.5) {
        BallEstimate::NotSeen
    } else {
        BallEstimate::RobotFrame {
            r: rng.random_range(200.0..1900.0),
            phi: rng.random_range(-85.0f64..85.0).to_radians(),
        }
    }
}

/// A random free centre pose in the keeper's part of the field (x ∈ [1100, 2050), |y| < 1100, θ uniform).
pub fn random_keeper_center<R: rand::Rng + ?Sized>(field: &Field, rng: &mut R) -> Pose {
    loop {
        let p = Pose::new(
            rng.random_range(1100.0..2050.0),
            rng.random_range(-1100.0..1100.0),
            rng.random_range(-PI..PI),
        );
        if field.is_pose_free(&p) {
            return p;
        }
    }
}

/// The scenario beliefs: `"concentrated"` (normal, σ = 50 mm and 5°, about random centres),
/// `"uniform"` (uniform over the keeper's half x ∈ [1000, 2100), |y| < 1250, θ uniform), or
/// `"random"` (normal about random centres with σ_xy ∈ [10, 600) mm, σ_θ ∈ [1°, 60°)). Every
/// belief has a [`random_ball`]. (`"wide"` needs the policy: [`wide_keeper_beliefs`].)
pub fn scenario_beliefs(
    kind: &str,
    field: &Field,
    n: usize,
    count: usize,
    seed: u64,
) -> Result<BeliefSet, DecideError> {
    let stream = match kind {
        "concentrated" => 1u64 << 32,
        "uniform" => 2 << 32,
        "random" => 3 << 32,
        other => {
            return Err(bad_config(
                "scenario",
                "concentrated, uniform or random",
                other,
            ));
        }
    };
    let mut particles = Vec::with_capacity(count);
    let mut balls = Vec::with_capacity(count);
    for b in 0..count {
        let mut rng = rng_from_seed(seed, stream + b as u64);
        let mut out = Vec::with_capacity(n);
        match kind {
            "concentrated" => {
                let c = random_keeper_center(field, &mut rng);
                gaussian_belief(&c, 50.0, 5f64.to_radians(), n, field, &mut rng, &mut out);
            }
            "uniform" => uniform_belief(
                (1000.0, 2100.0),
                (-1250.0, 1250.0),
                n,
                field,
                &mut rng,
                &mut out,
            ),
            _ => {
                let c = random_keeper_center(field, &mut rng);
                let sxy = rng.random_range(10.0..600.0);
                let st = rng.random_range(1.0f64..60.0).to_radians();
                gaussian_belief(&c, sxy, st, n, field, &mut rng, &mut out);
            }
        }
        particles.push(out);
        balls.push(random_ball(&mut rng));
    }
    Ok(BeliefSet {
        particles,
        balls,
        weights: vec![1.0 / n as f64; n],
    })
}

/// Beliefs spread so that at least 30 of the keeper's 40 actions get votes, when π\* allows
/// it: π\* of the keeper takes most of its 40 actions only in a few cells (a uniform spread over
/// the field reaches about 20), so each belief is built from the policy. A ball cell whose
/// pose cells use the most distinct actions is picked (one with at least 30 when there is
/// one, cycling through them), the ball estimate is a random robot-frame point in it, and the
/// particles cycle through those actions, each uniform in a random regular pose cell where π\*
/// takes that action (so the particles lie all over the keeper's half of the field).
pub fn wide_keeper_beliefs(
    solved: Solved<'_, KeeperTask>,
    n: usize,
    count: usize,
    seed: u64,
) -> BeliefSet {
    let task = solved.task();
    let policy = solved.policy();
    let m = rtqmdp_mdp::Model::n_actions(task);
    let nb = task.n_ball();
    let grid = task.pose_grid();
    let n_pose = grid.len();
    let vis = rtqmdp_mdp::Model::space(task).subspace(0).axes();
    let (ar, ap) = (&vis[3], &vis[4]);
    let regular = |c: usize| rtqmdp_mdp::Model::cell_kind(task, c) == rtqmdp_mdp::CellKind::Regular;
    // Distinct actions per ball cell.
    let distinct: Vec<usize> = (0..nb)
        .map(|b| {
            let mut seen = vec![false; m];
            for p in 0..n_pose {
                let c = p * nb + b;
                if regular(c) && (policy[c] as usize) < m {
                    seen[policy[c] as usize] = true;
                }
            }
            seen.iter().filter(|&&x| x).count()
        })
        .collect();
    let best = distinct.iter().copied().max().unwrap_or(0);
    let threshold = best.min(30);
    let balls: Vec<usize> = (0..nb).filter(|&b| distinct[b] >= threshold).collect();
    let mut particles = Vec::with_capacity(count);
    let mut ball_list = Vec::with_capacity(count);
    let mut lists: Vec<Vec<usize>> = vec![Vec::new(); m];
    for k in 0..count {
        let mut rng = rng_from_seed(seed, (4u64 << 32) + k as u64);
        let b = balls[k % balls.len()];
        for l in &mut lists {
            l.clear();
        }
        for p in 0..n_pose {
            let c = p * nb + b;
            if regular(c) && (policy[c] as usize) < m {
                lists[policy[c] as usize].push(p);
            }
        }
        let actions: Vec<usize> = (0..m).filter(|&a| !lists[a].is_empty()).collect();
        let (ir, ip) = (b / ap.count, b % ap.count);
        let r = ar.lower(ir) + rng.random_range(0.0..ar.width);
        let phi = (ap.lower(ip) + rng.random_range(0.0..ap.width)).to_radians();
        let mut out = Vec::with_capacity(n);
        let mut idx = [0usize; 3];
        let ax = grid.axes();
        for i in 0..n {
            let l = &lists[actions[i % actions.len()]];
            let p = l[rng.random_range(0..l.len())];
            grid.unflat(p, &mut idx);
            let pose = Pose::from_degrees(
                ax[0].lower(idx[0]) + rng.random_range(0.0..ax[0].width),
                ax[1].lower(idx[1]) + rng.random_range(0.0..ax[1].width),
                ax[2].lower(idx[2]) + rng.random_range(0.0..ax[2].width),
            );
            out.push(pose);
        }
        particles.push(out);
        ball_list.push(BallEstimate::RobotFrame { r, phi });
    }
    BeliefSet {
        particles,
        balls: ball_list,
        weights: vec![1.0 / n as f64; n],
    }
}

fn per_decision_seed(seed: u64, belief: usize, repeat: usize) -> u64 {
    rtqmdp_world::splitmix64(
        seed ^ rtqmdp_world::splitmix64(((belief as u64) << 20) | repeat as u64),
    )
}

/// Measures how often deciding within `budget` changes the decision against the full
/// computation, on every belief of `set` (single thread; the same seed for both, so the
/// particles the anytime run evaluates have exactly the successors of the full run).
pub fn anytime_changes<T: ParticleTask<Observation = BallEstimate>>(
    solved: Solved<'_, T>,
    config: RtConfig,
    set: &BeliefSet,
    budget: Duration,
    seed: u64,
) -> Result<AnytimeReport, DecideError> {
    let mut rt = RealTimeQmdp::new(
        solved,
        RtConfig {
            deadline: None,
            ..config
        },
    )?;
    let (mut changed, mut frac) = (0usize, 0.0f64);
    let mut times = Vec::with_capacity(set.len());
    for b in 0..set.len() {
        let belief = set.get(b);
        let s = per_decision_seed(seed, b, 0);
        rt.reseed(s);
        let full = rt.decide(&belief)?.choice;
        rt.reseed(s);
        let t = Instant::now();
        let d = rt.decide_within(&belief, budget)?;
        times.push(t.elapsed().as_secs_f64() * 1e6);
        frac += d.evaluated as f64 / d.particles as f64;
        changed += (d.choice != full) as usize;
    }
    let n = set.len().max(1) as f64;
    Ok(AnytimeReport {
        budget_us: budget.as_secs_f64() * 1e6,
        decisions: set.len(),
        changed,
        changed_fraction: changed as f64 / n,
        evaluated_fraction_mean: frac / n,
        elapsed_us: Percentiles::of(&times),
    })
}

/// Agreement of real-time and exact Q_MDP on every belief of `set` (parallel over beliefs,
/// deterministic): (agreement share, share within 1 of the exact best, mean regret).
pub fn agreement<T: ParticleTask<Observation = BallEstimate>>(
    solved: Solved<'_, T>,
    config: RtConfig,
    set: &BeliefSet,
    seed: u64,
) -> Result<(f64, f64, f64), DecideError>
where
    T::Prep: Send,
{
    RtConfig::check(&config)?;
    let m = rtqmdp_mdp::Model::n_actions(solved.task());
    let rows: Vec<Result<(bool, f64), DecideError>> = (0..set.len())
        .into_par_iter()
        .map_init(
            || {
                (
                    RealTimeQmdp::new(
                        solved,
                        RtConfig {
                            deadline: None,
                            ..config
                        },
                    )
                    .expect("checked"),
                    ExactQmdp::new(solved),
                )
            },
            |(rt, ex), b| {
                let belief = set.get(b);
                rt.reseed(per_decision_seed(seed, b, 0));
                let c = rt.decide(&belief)?.choice;
                let e = ex.decide(&belief)?;
                let q = |ch: Choice| e.options[ch.index(m)].q;
                Ok((c == e.choice, e.value - q(c)))
            },
        )
        .collect();
    let (mut same, mut within, mut regret) = (0usize, 0usize, 0.0f64);
    for r in rows {
        let (s, g) = r?;
        same += s as usize;
        within += (g <= 1.0) as usize;
        regret += g;
    }
    let n = set.len().max(1) as f64;
    Ok((same as f64 / n, within as f64 / n, regret / n))
}

/// The `rtqmdp bench decide` benchmark on the keeper policy: per-decision times of real-time
/// and exact Q_MDP on concentrated, wide and uniform beliefs (single thread), the anytime
/// decision change, and the agreement on random beliefs.
pub fn bench_decide(
    solved: Solved<'_, KeeperTask>,
    opts: &BenchOptions,
) -> Result<BenchReport, DecideError> {
    if opts.particles == 0 || opts.beliefs == 0 || opts.repeats == 0 || opts.rounds == 0 {
        return Err(bad_config(
            "bench",
            "particles, beliefs, repeats and rounds of at least 1",
            format!("{opts:?}"),
        ));
    }
    let machine = MachineStalls::measure(1.0);
    let field = &rtqmdp_tasks::KeeperTask::world(solved.task()).field;
    let n = opts.particles;
    let m = rtqmdp_mdp::Model::n_actions(solved.task());
    let mut scenarios = Vec::new();
    for name in ["concentrated", "wide", "uniform"] {
        let set = match name {
            "wide" => wide_keeper_beliefs(solved, n, opts.beliefs, opts.seed),
            _ => scenario_beliefs(name, field, n, opts.beliefs, opts.seed)?,
        };
        let mut rt = RealTimeQmdp::new(
            solved,
            RtConfig {
                deadline: None,
                ..opts.config
            },
        )?;
        let mut ex = ExactQmdp::new(solved);
        // Warm-up: touch the policy pages and grow the buffers.
        for b in 0..set.len().min(20) {
            rt.decide(&set.get(b))?;
        }
        let pairs = set.len() * opts.repeats;
        let mut times = Vec::with_capacity(pairs * opts.rounds);
        let mut fastest = vec![f64::INFINITY; pairs];
        let (mut cand, mut voted, mut voted_min) = (0usize, 0usize, usize::MAX);
        for round in 0..opts.rounds {
            for r in 0..opts.repeats {
                for b in 0..set.len() {
                    let belief = set.get(b);
                    rt.reseed(per_decision_seed(opts.seed, b, r + 1));
                    let t = Instant::now();
                    let d = rt.decide(&belief)?;
                    let us = t.elapsed().as_secs_f64() * 1e6;
                    times.push(us);
                    let k = r * set.len() + b;
                    fastest[k] = fastest[k].min(us);
                    if round == 0 {
                        cand += d.options.len();
                        let v = d.voted_actions();
                        voted += v;
                        voted_min = voted_min.min(v);
                    }
                }
            }
        }
        let mut ex_times = Vec::new();
        let (mut cells, mut agree) = (0usize, 0usize);
        let ne = opts.exact_beliefs.min(set.len());
        for b in 0..ne {
            let belief = set.get(b);
            let t = Instant::now();
            let e = ex.decide(&belief)?.choice;
            ex_times.push(t.elapsed().as_secs_f64() * 1e6);
            cells += ex.last_cells();
            rt.reseed(per_decision_seed(opts.seed, b, 0));
            agree += (rt.decide(&belief)?.choice == e) as usize;
        }
        let anytime = if opts.anytime_budget_us > 0.0 {
            Some(anytime_changes(
                solved,
                opts.config,
                &set,
                Duration::from_secs_f64(opts.anytime_budget_us * 1e-6),
                opts.seed,
            )?)
        } else {
            None
        };
        let k = pairs as f64;
        scenarios.push(ScenarioReport {
            name: name.to_string(),
            rtqmdp_us: Percentiles::of(&times),
            rtqmdp_min_of_rounds_us: Percentiles::of(&fastest),
            exact_us: Percentiles::of(&ex_times),
            candidates_mean: cand as f64 / k,
            voted_actions_mean: voted as f64 / k,
            voted_actions_min: voted_min,
            cells_mean: cells as f64 / ne.max(1) as f64,
            decisions: pairs,
            exact_decisions: ne,
            agreement: agree as f64 / ne.max(1) as f64,
            anytime,
        });
    }
    let set = scenario_beliefs("random", field, n, opts.agreement_beliefs, opts.seed)?;
    let (agree, within, regret) = agreement(solved, opts.config, &set, opts.seed)?;
    Ok(BenchReport {
        particles: n,
        scenarios,
        agreement: agree,
        agreement_beliefs: set.len(),
        agreement_within_1: within,
        regret_mean: regret,
        machine,
        setup: serde_json::json!({
            "actions": m,
            "concentrated": "N(centre, 50 mm, 5 deg) about random free centres x in [1100, 2050), |y| < 1100",
            "wide": "built from the policy so that >= 30 actions get votes: particles cycle through the actions of a ball cell with the most distinct actions, each uniform in a random pose cell where pi* takes it; ball seen in that cell",
            "uniform": "uniform over free poses x in [1000, 2100), |y| < 1250, theta uniform",
            "random": "N(centre, s_xy in [10, 600) mm, s_theta in [1, 60) deg) about random centres",
            "ball": "half not seen, half robot-frame r in [200, 1900) mm, phi in [-85, 85) deg",
            "timing": "single thread, wall clock per decide() call, after 20 warm-up calls; rtqmdp_us over every call of every round, rtqmdp_min_of_rounds_us the fastest round of each (belief, repeat) pair",
            "rounds": opts.rounds,
            "rt_config": opts.config,
            "beliefs": opts.beliefs,
            "repeats": opts.repeats,
            "seed": opts.seed,
        }),
    })
}
