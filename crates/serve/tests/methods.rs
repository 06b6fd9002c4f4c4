//! Serving other decision methods of the registry than real-time Q_MDP: exact Q_MDP and
//! impl 1 answer as the library's `ExactQmdp` and `MeanPosePolicy::impl1` do, forks keep the
//! method, and an unknown name is refused.

use rtqmdp_decide::{Belief, ExactQmdp, MeanPosePolicy, Method, Solved, open_policy};
use rtqmdp_serve::solve::{SolveRequest, solve};
use rtqmdp_serve::{DecisionPolicy, OpenOptions, Query, Units, serve};
use rtqmdp_tasks::ReturnTask;
use rtqmdp_world::Pose;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A return task with few stencil samples, solved once per test binary.
const SMALL_RETURN: &str = "[transitions]\npose_samples = 2000\n";

fn return_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("rtqmdp-serve-methods-{}", std::process::id()));
        solve(&SolveRequest {
            task: "return",
            config_toml: Some(SMALL_RETURN),
            out: &dir,
            tolerance: 0.01,
            threads: 0,
            force: false,
            written_by: "test",
        })
        .unwrap();
        dir
    })
}

/// Clouds of particles (mm, degrees), deterministic.
fn clouds() -> Vec<Vec<[f64; 3]>> {
    let cloud = |n: usize, x: f64, y: f64, t: f64| -> Vec<[f64; 3]> {
        (0..n)
            .map(|i| {
                let f = i as f64 / n as f64 - 0.5;
                [x + 300.0 * f, y - 200.0 * f, t + 20.0 * f]
            })
            .collect()
    };
    vec![
        cloud(300, -2000.0, 1000.0, 30.0),
        cloud(100, 0.0, -1500.0, -120.0),
        cloud(20, 1500.0, 300.0, 170.0),
    ]
}

fn open(method: Method) -> DecisionPolicy {
    DecisionPolicy::open_with(
        return_dir(),
        &OpenOptions {
            method,
            ..OpenOptions::default()
        },
    )
    .unwrap()
}

/// The library's decisions of `method` (exact Q_MDP or impl 1) on the full task, per cloud:
/// the action and the value bits.
fn library(method: Method) -> Vec<(Option<usize>, u64)> {
    let config = rtqmdp_tasks::parse_toml(SMALL_RETURN, "test").unwrap();
    let task = ReturnTask::new(config).unwrap();
    let file = open_policy(&task, return_dir()).unwrap();
    let solved = Solved::from_file(&task, &file).unwrap();
    let mut exact = ExactQmdp::new(solved);
    let mut impl1 = MeanPosePolicy::impl1(solved);
    clouds()
        .iter()
        .map(|c| {
            let poses: Vec<Pose> = c
                .iter()
                .map(|p| Pose::from_degrees(p[0], p[1], p[2]))
                .collect();
            let w = vec![1.0; poses.len()];
            let b = Belief::poses(&poses, &w);
            let d = if method == Method::EXACT {
                exact.decide(&b).unwrap()
            } else {
                impl1.decide(&b).unwrap()
            };
            (d.choice.action(), d.value.to_bits())
        })
        .collect()
}

fn served(policy: &mut DecisionPolicy) -> Vec<(Option<usize>, u64, String)> {
    clouds()
        .iter()
        .map(|c| {
            let r = policy
                .decide(&Query {
                    particles: c,
                    weights: None,
                    ball: None,
                    units: Units::MmDeg,
                })
                .unwrap();
            (r.index, r.value.to_bits(), r.action)
        })
        .collect()
}

#[test]
fn exact_and_impl1_are_served_as_the_library_decides() {
    for method in [Method::EXACT, Method::IMPL1] {
        let mut policy = open(method);
        assert_eq!(policy.method(), method);
        let expected = library(method);
        let got = served(&mut policy);
        for ((index, value, action), (e_index, e_value)) in got.iter().zip(&expected) {
            assert_eq!(index, e_index, "{method}");
            assert_eq!(value, e_value, "{method}");
            assert!(!action.is_empty());
        }
        // a fork (a worker of `--listen`) serves the same method and the same replies
        let mut fork = policy.fork().unwrap();
        assert_eq!(fork.method(), method);
        let again: Vec<_> = served(&mut fork).into_iter().map(|x| (x.0, x.1)).collect();
        assert_eq!(again, expected, "{method}");
        // shrinking the buffers changes no reply
        policy.shrink_to(0);
        let shrunk: Vec<_> = served(&mut policy)
            .into_iter()
            .map(|x| (x.0, x.1))
            .collect();
        assert_eq!(shrunk, expected, "{method}");
    }
}

#[test]
fn the_json_lines_server_replies_with_an_action_for_exact_and_impl1() {
    let line = serde_json::json!({ "particles": clouds()[0], "units": "mm-deg" }).to_string();
    let input = format!("{line}\n{line}\n");
    for method in [Method::EXACT, Method::IMPL1] {
        let mut policy = open(method);
        let mut out = Vec::new();
        let stats = serve(&mut policy, &mut input.as_bytes(), &mut out).unwrap();
        assert_eq!(stats.decided, 2, "{method}");
        for l in String::from_utf8(out).unwrap().lines() {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            assert!(v["action"].is_string(), "{method}: {l}");
            assert!(v["value"].is_number(), "{method}: {l}");
        }
    }
}

#[test]
fn the_default_method_is_real_time_qmdp_and_unknown_names_are_refused() {
    assert_eq!(OpenOptions::default().method, Method::RTQMDP);
    assert_eq!(open(Method::default()).method().name(), "rtqmdp");
    let err = Method::named("oracle").unwrap_err().to_string();
    assert!(
        err.contains("\"oracle\"") && err.contains("rtqmdp, exact, impl1, impl2"),
        "{err}"
    );
}
