//! Degenerate inputs give a defined decision, never a panic: empty beliefs, weights that are
//! all zero or NaN, particles all out of the domain or far outside the grid, NaN poses, and
//! ball estimates with NaN, infinite or out-of-range numbers — for every decision maker.
mod common;

use common::{keeper_solved, ret_solved};
use rtqmdp_decide::*;
use rtqmdp_tasks::BallEstimate;
use rtqmdp_world::Pose;

/// The four decision makers of the paper over one solved task.
fn makers<T: ParticleTask>(
    solved: Solved<'_, T>,
) -> Vec<Box<dyn BeliefPolicy<T::Observation> + '_>> {
    vec![
        Box::new(RealTimeQmdp::new(solved, RtConfig::default()).unwrap()),
        Box::new(
            RealTimeQmdp::new(
                solved,
                RtConfig {
                    stand_still: StandStillRule::Voted,
                    ..RtConfig::default()
                },
            )
            .unwrap(),
        ),
        Box::new(ExactQmdp::new(solved)),
        Box::new(MeanPosePolicy::impl1(solved)),
        Box::new(MeanPosePolicy::impl2(solved)),
    ]
}

/// Beliefs that carry no usable information: each must be refused with `DecideError::Belief`
/// by `decide` and make `act` stand still.
fn check_refused<O: Copy + Default>(policies: &mut [Box<dyn BeliefPolicy<O> + '_>]) {
    let p = [Pose::new(0.0, 0.0, 0.0), Pose::new(100.0, 0.0, 0.0)];
    let none = O::default();
    let cases: Vec<(&str, Belief<'_, O>)> = vec![
        ("empty", Belief::new(&[], &[], none)),
        ("weights shorter", Belief::new(&p, &[1.0], none)),
        ("all weights zero", Belief::new(&p, &[0.0, 0.0], none)),
        (
            "all weights NaN",
            Belief::new(&p, &[f64::NAN, f64::NAN], none),
        ),
        (
            "all weights negative or infinite",
            Belief::new(&p, &[-1.0, f64::INFINITY], none),
        ),
    ];
    for pol in policies.iter_mut() {
        let name = pol.name();
        for (what, b) in &cases {
            match pol.decide(b) {
                Err(DecideError::Belief { .. }) => {}
                Err(e) => panic!("{}: {what}: wrong error {e}", pol.name()),
                Ok(d) => panic!(
                    "{}: {what}: decided {:?} on an unusable belief",
                    name, d.choice
                ),
            }
            assert_eq!(
                pol.act(b),
                None,
                "{}: {what}: act must stand still",
                pol.name()
            );
        }
    }
}

/// Beliefs that are usable but odd: each must give `Ok` with a choice among the options and a
/// finite value (or a refusal naming the belief), never a panic or a NaN value.
fn check_defined<O: Copy + std::fmt::Debug>(
    policies: &mut [Box<dyn BeliefPolicy<O> + '_>],
    m: usize,
    balls: &[O],
) {
    let far = [
        Pose::new(1e30, -1e30, 0.0),
        Pose::new(-1e300, 0.0, 1e300),
        Pose::new(f64::MAX, f64::MIN, f64::MAX),
    ];
    let nan = [
        Pose::new(f64::NAN, 0.0, 0.0),
        Pose::new(0.0, f64::INFINITY, 0.0),
        Pose::new(0.0, 0.0, f64::NAN),
    ];
    let in_wall = [
        Pose::new(0.0, 1340.0, 0.0),
        Pose::new(-2090.0, 0.0, 1.0),
        Pose::new(2500.0, 1000.0, 2.0),
    ];
    let mixed = [
        Pose::new(1e30, 0.0, 0.0),
        Pose::new(f64::NAN, 0.0, 0.0),
        Pose::new(1800.0, 100.0, 3.0),
        Pose::new(1810.0, 90.0, 3.1),
    ];
    let sets: [(&str, &[Pose]); 4] = [
        ("far outside the grid", &far),
        ("NaN or infinite poses", &nan),
        ("all inside walls", &in_wall),
        ("mixed", &mixed),
    ];
    for pol in policies.iter_mut() {
        let name = pol.name();
        for (what, ps) in sets {
            let w = vec![1.0; ps.len()];
            for ball in balls {
                let b = Belief::new(ps, &w, *ball);
                match pol.decide(&b) {
                    Ok(d) => {
                        match d.choice {
                            Choice::Walk(a) => {
                                assert!(a < m, "{}: {what}: action {a} of {m}", pol.name())
                            }
                            Choice::StandStill => {}
                        }
                        assert!(
                            !d.value.is_nan(),
                            "{}: {what} {ball:?}: NaN value",
                            pol.name()
                        );
                        assert!(
                            d.options.iter().all(|o| !o.q.is_nan()),
                            "{}: {what} {ball:?}: NaN option {:?}",
                            name,
                            d.options
                        );
                    }
                    Err(DecideError::Belief { .. }) => assert_eq!(pol.act(&b), None),
                    Err(e) => panic!("{}: {what} {ball:?}: unexpected error {e}", pol.name()),
                }
            }
        }
    }
}

fn odd_balls() -> Vec<BallEstimate> {
    vec![
        BallEstimate::NotSeen,
        BallEstimate::RobotFrame {
            r: f64::NAN,
            phi: 0.0,
        },
        BallEstimate::RobotFrame {
            r: 300.0,
            phi: f64::INFINITY,
        },
        BallEstimate::RobotFrame {
            r: -300.0,
            phi: 0.0,
        },
        BallEstimate::RobotFrame {
            r: 1e12,
            phi: 100.0,
        },
        BallEstimate::RobotFrame { r: 0.0, phi: 0.0 },
        BallEstimate::Field {
            x: f64::NAN,
            y: 0.0,
        },
        BallEstimate::Field {
            x: 1e300,
            y: -1e300,
        },
        BallEstimate::Field { x: 1800.0, y: 0.0 },
    ]
}

#[test]
fn unusable_beliefs_are_refused_and_stand_still_on_the_return_task() {
    check_refused(&mut makers(ret_solved()));
}

#[test]
fn unusable_beliefs_are_refused_and_stand_still_on_the_keeper() {
    check_refused(&mut makers(keeper_solved()));
}

#[test]
fn odd_beliefs_give_a_defined_decision_on_the_return_task() {
    let s = ret_solved();
    let m = rtqmdp_mdp::Model::n_actions(s.task());
    check_defined(&mut makers(s), m, &[()]);
}

#[test]
fn odd_beliefs_and_odd_ball_estimates_give_a_defined_decision_on_the_keeper() {
    let s = keeper_solved();
    let m = rtqmdp_mdp::Model::n_actions(s.task());
    check_defined(&mut makers(s), m, &odd_balls());
}

#[test]
fn a_belief_entirely_out_of_the_domain_stands_still_at_the_out_of_domain_value() {
    // Every particle out of the domain: no walking action has a usable estimate, so every
    // maker stands still, valued at the out-of-domain reward (-250 by default).
    let s = keeper_solved();
    let ps = [Pose::new(0.0, 1340.0, 0.0), Pose::new(5000.0, 0.0, 0.0)];
    let w = [1.0, 1.0];
    for pol in makers(s).iter_mut() {
        let b = Belief::new(&ps, &w, BallEstimate::NotSeen);
        let name = pol.name();
        let d = pol.decide(&b).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(d.choice, Choice::StandStill, "{name}");
        assert_eq!(d.value, -250.0, "{name}");
    }
}
