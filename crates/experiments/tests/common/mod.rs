//! Small solved tasks shared by the tests (built once per test binary).
#![allow(dead_code)]
use rtqmdp_decide::Solved;
use rtqmdp_mdp::{ExplicitBackup, Solution, ValueIteration};
use rtqmdp_tasks::config::{AxisConfig, TransitionConfig};
use rtqmdp_tasks::{KeeperConfig, KeeperTask, ReturnConfig, ReturnTask};
use std::sync::OnceLock;

/// The return task with 8,000 pose samples per stencil, solved.
pub fn ret() -> (&'static ReturnTask, &'static Solution) {
    static T: OnceLock<(ReturnTask, Solution)> = OnceLock::new();
    let (t, s) = T.get_or_init(|| {
        let c = ReturnConfig {
            transitions: TransitionConfig {
                pose_samples: 8000,
                ball_samples: 10,
                seed: 11,
            },
            ..ReturnConfig::default()
        };
        let t = ReturnTask::new(c).unwrap();
        let s = ValueIteration::default()
            .solve(&ExplicitBackup::new(&t).unwrap())
            .unwrap();
        (t, s)
    });
    (t, s)
}

/// The solved return task as a [`Solved`].
pub fn ret_solved() -> Solved<'static, ReturnTask> {
    let (t, s) = ret();
    Solved::new(t, &s.values, &s.policy).unwrap()
}

/// The keeper's default pose grid with a coarse ball grid (r in [120, 720) by 100, φ by 46°),
/// as in the tasks crate's tests, solved.
pub fn keeper() -> (&'static KeeperTask, &'static Solution) {
    static T: OnceLock<(KeeperTask, Solution)> = OnceLock::new();
    let (t, s) = T.get_or_init(|| {
        let mut c = KeeperConfig {
            transitions: TransitionConfig {
                pose_samples: 6000,
                ball_samples: 2000,
                seed: 5,
            },
            ..KeeperConfig::default()
        };
        c.grid.r = AxisConfig {
            lo: 120.0,
            hi: 720.0,
            width: 100.0,
        };
        c.grid.phi = AxisConfig {
            lo: -92.0,
            hi: 92.0,
            width: 46.0,
        };
        let t = KeeperTask::new(c).unwrap();
        let s = ValueIteration::default().solve(&t).unwrap();
        (t, s)
    });
    (t, s)
}

/// The solved coarse keeper as a [`Solved`].
pub fn keeper_solved() -> Solved<'static, KeeperTask> {
    let (t, s) = keeper();
    Solved::new(t, &s.values, &s.policy).unwrap()
}
