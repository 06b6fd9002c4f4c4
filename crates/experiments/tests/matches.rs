//! Matches (`keeper_match`): the same attack for every keeper until it touches the ball, the
//! oracle against no keeper, determinism across thread counts.
mod common;

use common::keeper_solved;
use rtqmdp_experiments::keeper_match::{MatchConfig, MatchMethod, run_all, run_match};
use rtqmdp_sim::PlayEvent;

fn cfg(minutes: f64, particles: usize) -> MatchConfig {
    MatchConfig {
        minutes,
        particles,
        ..MatchConfig::default()
    }
}

/// Index of the first event by which the keeper changed the play (a touch or a secure).
fn first_keeper_event(events: &[PlayEvent]) -> usize {
    events
        .iter()
        .position(|e| matches!(e, PlayEvent::KeeperTouch { .. } | PlayEvent::Secure { .. }))
        .unwrap_or(events.len())
}

#[test]
fn every_keeper_faces_the_same_attack_until_it_touches_the_ball() {
    let solved = keeper_solved();
    let world = solved.task().world();
    let c = cfg(2.0, 200);
    for seed in [3, 4] {
        let none = run_match(solved, world, MatchMethod::NoKeeper, seed, &c).unwrap();
        assert!(none.shots >= 5, "seed {seed}: {} shots", none.shots);
        for m in [MatchMethod::Oracle, MatchMethod::RTQMDP, MatchMethod::IMPL1] {
            let r = run_match(solved, world, m, seed, &c).unwrap();
            let k = first_keeper_event(&r.events);
            assert!(k > 0, "{m:?}: the first event is a restart");
            assert_eq!(
                r.events[..k],
                none.events[..k.min(none.events.len())],
                "{m:?}, seed {seed}: the attack differs before the keeper touched the ball"
            );
        }
    }
}

#[test]
fn the_oracle_concedes_fewer_goals_than_no_keeper() {
    let solved = keeper_solved();
    let world = solved.task().world();
    let c = cfg(3.0, 1);
    let seeds: Vec<u64> = (10..18).collect();
    let rs = run_all(
        solved,
        world,
        &[MatchMethod::Oracle, MatchMethod::NoKeeper],
        &seeds,
        &c,
        &|| {},
    )
    .unwrap();
    let goals = |m| -> u64 { rs.iter().filter(|r| r.method == m).map(|r| r.goals).sum() };
    let (oracle, none) = (goals(MatchMethod::Oracle), goals(MatchMethod::NoKeeper));
    assert!(none > 20, "no keeper conceded only {none}");
    assert!(
        (oracle as f64) < 0.8 * none as f64,
        "oracle {oracle} goals, no keeper {none}"
    );
    // the outcomes add up
    for r in &rs {
        let by = |o: &str| r.shot_list.iter().filter(|s| s.outcome == o).count() as u64;
        assert_eq!(r.shots, r.shot_list.len() as u64);
        assert!(
            by("goal") <= r.goals,
            "{}: goals from shots",
            r.method.as_str()
        );
        if r.method == MatchMethod::NoKeeper {
            assert_eq!((r.saves, r.secures, by("save")), (0, 0, 0));
            assert_eq!(r.final_i_s + r.final_ii_s + r.final_iii_s, 0.0);
        }
    }
}

#[test]
fn matches_do_not_depend_on_the_thread_count() {
    let solved = keeper_solved();
    let world = solved.task().world();
    let c = cfg(1.0, 150);
    let methods = [MatchMethod::RTQMDP, MatchMethod::IMPL2, MatchMethod::Oracle];
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut rs = pool
            .install(|| run_all(solved, world, &methods, &[5, 6], &c, &|| {}))
            .unwrap();
        for r in &mut rs {
            r.wall_s = 0.0;
        }
        rs
    };
    assert_eq!(run(1), run(2));
}

/// Watches a match from outside the referee: the ball's position and the attacker's distance
/// to it after every decision.
struct StillBall {
    step_s: f64,
    /// Where the ball lay, and for how long it has lain there while the attacker was not
    /// walking towards it.
    anchor: Option<(f64, f64)>,
    previous_distance: f64,
    still_s: f64,
    longest_still_s: f64,
}

impl rtqmdp_sim::closed_loop::LoopObserver<rtqmdp_tasks::BallEstimate> for StillBall {
    fn after_step(
        &mut self,
        _step: u64,
        _action: Option<usize>,
        sim: &rtqmdp_sim::Simulator,
        _belief: &dyn rtqmdp_sim::closed_loop::BeliefSource,
    ) {
        let play = sim.play().expect("a match");
        let (b, a) = (play.ball(), play.attacker());
        let d = (b.x - a.0).hypot(b.y - a.1);
        let closing = d < self.previous_distance - 1e-9;
        self.previous_distance = d;
        let at_rest_here = b.speed() == 0.0
            && self
                .anchor
                .is_some_and(|(x, y)| (b.x - x).hypot(b.y - y) < 1e-9);
        if at_rest_here && !closing {
            self.still_s += self.step_s;
        } else {
            self.still_s = 0.0;
        }
        self.longest_still_s = self.longest_still_s.max(self.still_s);
        self.anchor = Some((b.x, b.y));
    }
}

/// Play never stalls, whatever the keeper does: over 20 seeds × 5 methods × 5 minutes the time
/// without a shot or a restart stays below 30 s, and a ball at rest that the attacker is not
/// walking towards lies there no longer than the stall rule allows (plus one decision step,
/// the granularity at which it is watched here).
#[test]
fn play_never_stalls() {
    let solved = keeper_solved();
    let world = solved.task().world();
    let c = cfg(5.0, 200);
    let stall_s = world.play.attacker.stall_s;
    let step_s = world.action_duration;
    let specs: Vec<(MatchMethod, u64)> = MatchMethod::DEFAULT
        .into_iter()
        .flat_map(|m| (100..120).map(move |s| (m, s)))
        .collect();
    use rayon::prelude::*;
    let rows: Vec<(MatchMethod, u64, f64, f64, u64)> = specs
        .par_iter()
        .map(|&(m, seed)| {
            let mut watch = StillBall {
                step_s,
                anchor: None,
                previous_distance: f64::INFINITY,
                still_s: 0.0,
                longest_still_s: 0.0,
            };
            let r = rtqmdp_experiments::keeper_match::run_match_with(
                solved,
                world,
                m,
                seed,
                &c,
                &mut [&mut watch],
            )
            .unwrap();
            (m, seed, r.longest_quiet_s, watch.longest_still_s, r.shots)
        })
        .collect();
    for &(m, seed, quiet, still, shots) in &rows {
        assert!(
            quiet < 30.0,
            "{m:?} seed {seed}: {quiet:.1} s without a shot or a restart"
        );
        assert!(
            still <= stall_s + step_s + 1e-9,
            "{m:?} seed {seed}: the ball lay still for {still:.1} s"
        );
        assert!(
            shots >= 20,
            "{m:?} seed {seed}: only {shots} shots in 5 min"
        );
    }
}
