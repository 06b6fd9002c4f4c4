//! Traces that show *why* a run went as it did: per decision, the true pose, the cloud's
//! spread and the option values, and for the action that the optimal policy would take at the
//! true state (what a robot that knew its pose would do — at the goal mouth, walk in) its value
//! in the decision and the share of particles for which its nominal motion ends in a wall.

use crate::ExperimentError;
use crate::fig6::{self, Fig6Spec};
use crate::return_trials::{self, Method, TrialConfig, TrialSpec};
use rtqmdp_decide::{Belief, Choice, Decision, MeanPosePolicy, ParticleTask, Solved};
use rtqmdp_filter::PoseEstimate;
use rtqmdp_tasks::{KeeperTask, ReturnTask};
use rtqmdp_world::{Pose, World};
use serde::Serialize;

/// One traced decision (a row of `mechanism.csv`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TraceRow {
    /// `s34` (a return-to-goal trial) or `fig6a`.
    pub case: &'static str,
    /// The world the run was in: `defaults` or a sensitivity variant's name.
    pub variant: &'static str,
    /// Method (`rtqmdp`, `impl1`, `impl2`).
    pub method: &'static str,
    /// Index of the start pose (§3.4) or 0 (Fig. 6).
    pub start_index: usize,
    /// Seed of the run.
    pub seed: u64,
    /// Δ of the Fig. 6 belief \[mm\] (NaN for §3.4).
    pub delta: f64,
    /// Step.
    pub step: usize,
    /// Simulated time \[s\].
    pub t_s: f64,
    /// True x \[mm\].
    pub x: f64,
    /// True y \[mm\].
    pub y: f64,
    /// True heading \[deg\].
    pub theta_deg: f64,
    /// Standard deviation of the particles in x \[mm\].
    pub std_x: f64,
    /// In y \[mm\].
    pub std_y: f64,
    /// In θ \[deg\].
    pub std_theta_deg: f64,
    /// The chosen option (an action name or `stand`).
    pub chosen: String,
    /// Its value in the decision (real-time Q_MDP: eq. 5; the baselines: V\* of the mean's cell).
    pub q_chosen: f64,
    /// The action π\* takes at the true state (empty when the true state is final or out).
    pub informed: String,
    /// Its value in the decision (NaN when it was not a candidate or the method is a baseline).
    pub q_informed: f64,
    /// Share of the particles for which the informed action's nominal motion leaves free space.
    pub informed_wall_share: f64,
    /// The five best options as `name=q (votes)`, best first (real-time Q_MDP only).
    pub top_options: String,
}

fn choice_name(world: &World, c: Choice) -> String {
    match c {
        Choice::Walk(a) => world.actions.get(a).name.clone(),
        Choice::StandStill => "stand".into(),
    }
}

#[allow(clippy::too_many_arguments)]
fn row<T: ParticleTask>(
    (case, variant): (&'static str, &'static str),
    method: &'static str,
    (start_index, seed, delta): (usize, u64, f64),
    step: usize,
    t_s: f64,
    truth: &Pose,
    particles: &[Pose],
    weights: &[f64],
    decision: Option<&Decision<'_>>,
    informed: &mut MeanPosePolicy<'_, T>,
    world: &World,
) -> TraceRow {
    let e = PoseEstimate::from_particles(particles, weights);
    let informed_choice = informed
        .decide(&Belief::new(
            std::slice::from_ref(truth),
            &[1.0],
            T::Observation::default(),
        ))
        .ok()
        .map(|d| d.choice);
    let (informed_name, q_informed, wall) = match informed_choice {
        Some(Choice::Walk(a)) => {
            let motion = world.actions.get(a).motion;
            let blocked = particles
                .iter()
                .filter(|p| !world.field.is_pose_free(&p.compose(&motion)))
                .count();
            let q = decision
                .and_then(|d| d.q_of(Choice::Walk(a)))
                .unwrap_or(f64::NAN);
            (
                world.actions.get(a).name.clone(),
                q,
                blocked as f64 / particles.len().max(1) as f64,
            )
        }
        _ => (String::new(), f64::NAN, f64::NAN),
    };
    let (chosen, q_chosen, top) = match decision {
        Some(d) => {
            let mut o = d.options.to_vec();
            o.sort_by(|a, b| b.q.total_cmp(&a.q));
            let top = o
                .iter()
                .take(5)
                .map(|o| {
                    format!(
                        "{}={:.1} ({:.0})",
                        choice_name(world, o.choice),
                        o.q,
                        o.votes * particles.len() as f64
                    )
                })
                .collect::<Vec<_>>()
                .join(" ");
            (
                choice_name(world, d.choice),
                d.value,
                if method == "rtqmdp" {
                    top
                } else {
                    String::new()
                },
            )
        }
        None => ("stand".into(), f64::NAN, String::new()),
    };
    TraceRow {
        case,
        variant,
        method,
        start_index,
        seed,
        delta,
        step,
        t_s,
        x: truth.x,
        y: truth.y,
        theta_deg: truth.theta_deg(),
        std_x: e.map_or(f64::NAN, |e| e.std_x),
        std_y: e.map_or(f64::NAN, |e| e.std_y),
        std_theta_deg: e.map_or(f64::NAN, |e| e.std_theta.to_degrees()),
        chosen,
        q_chosen,
        informed: informed_name,
        q_informed,
        informed_wall_share: wall,
        top_options: top,
    }
}

/// Traces one §3.4 trial (`spec`) in the world named `variant`, every decision.
pub fn trace_trial(
    variant: &'static str,
    solved: Solved<'_, ReturnTask>,
    world: &World,
    spec: &TrialSpec,
    cfg: &TrialConfig,
) -> Result<Vec<TraceRow>, ExperimentError> {
    let mut informed = MeanPosePolicy::impl1(solved);
    let mut rows = Vec::new();
    let method = spec.method.as_str();
    return_trials::run_trial_observed(solved, world, spec, cfg, &mut |r| {
        rows.push(row(
            ("s34", variant),
            method,
            (spec.start_index, spec.seed, f64::NAN),
            r.step,
            r.t_s,
            &r.true_pose,
            r.particles,
            r.weights,
            r.decision,
            &mut informed,
            world,
        ));
    })?;
    Ok(rows)
}

/// Traces one Fig. 6 run, every decision.
pub fn trace_fig6(
    solved: Solved<'_, KeeperTask>,
    world: &World,
    spec: &Fig6Spec,
    particles: usize,
) -> Result<Vec<TraceRow>, ExperimentError> {
    let mut informed = MeanPosePolicy::impl1(solved);
    let mut rows = Vec::new();
    let mut weights = Vec::new();
    fig6::run_observed(solved, world, spec, particles, &mut |s| {
        weights.clear();
        weights.resize(s.particles.len(), 1.0 / s.particles.len().max(1) as f64);
        rows.push(row(
            ("fig6a", "defaults"),
            Method::RTQMDP.as_str(),
            (0, spec.seed, spec.delta),
            s.step,
            s.step as f64 * world.action_duration,
            &s.true_pose,
            s.particles,
            &weights,
            s.decision,
            &mut informed,
            world,
        ));
    })?;
    Ok(rows)
}

use crate::table::two_decimals_or_empty as num;

/// `mechanism.csv`: one row per traced decision (columns as [`TraceRow`]'s fields).
pub fn to_csv(rows: &[TraceRow]) -> String {
    let mut t = crate::table::CsvText::new(&[
        "case",
        "variant",
        "method",
        "start_index",
        "seed",
        "delta",
        "step",
        "t_s",
        "x",
        "y",
        "theta_deg",
        "std_x",
        "std_y",
        "std_theta_deg",
        "chosen",
        "q_chosen",
        "informed",
        "q_informed",
        "informed_wall_share",
        "top_options",
    ]);
    for r in rows {
        t.row([
            r.case.to_string(),
            r.variant.to_string(),
            r.method.to_string(),
            r.start_index.to_string(),
            r.seed.to_string(),
            num(r.delta),
            r.step.to_string(),
            format!("{:.1}", r.t_s),
            format!("{:.1}", r.x),
            format!("{:.1}", r.y),
            format!("{:.1}", r.theta_deg),
            format!("{:.1}", r.std_x),
            format!("{:.1}", r.std_y),
            format!("{:.1}", r.std_theta_deg),
            r.chosen.to_string(),
            num(r.q_chosen),
            r.informed.to_string(),
            num(r.q_informed),
            num(r.informed_wall_share),
            r.top_options.to_string(),
        ]);
    }
    t.finish()
}
