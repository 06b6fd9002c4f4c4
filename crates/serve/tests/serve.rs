//! The decision server and `DecisionPolicy` against the library, on the return task and a
//! coarse keeper (both solve in seconds).

use rtqmdp_decide::{Belief, RealTimeQmdp, RtConfig, Solved, open_policy};
use rtqmdp_mdp::Model;
use rtqmdp_serve::server::{Line, read_line_bounded};
use rtqmdp_serve::solve::{SolveRequest, solve};
use rtqmdp_serve::{DecisionPolicy, OpenOptions, Query, Reply, Units, serve};
use rtqmdp_tasks::{BallEstimate, KeeperTask, ReturnTask, parse_toml};
use rtqmdp_world::Pose;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The `reproduce --quick` keeper: a coarse ball grid, solved in a few seconds.
const QUICK_KEEPER: &str = "[grid.r]\nlo = 120.0\nhi = 2020.0\nwidth = 380.0\n\n[grid.phi]\nlo = -92.0\nhi = 92.0\nwidth = 46.0\n\n[transitions]\npose_samples = 4000\nball_samples = 1000\nseed = 2003\n";

fn solved(task: &'static str, config: Option<&'static str>) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rtqmdp-serve-test-{}-{task}", std::process::id()));
    solve(&SolveRequest {
        task,
        config_toml: config,
        out: &dir,
        tolerance: 0.01,
        threads: 0,
        force: false,
        written_by: "test",
    })
    .unwrap();
    dir
}

fn return_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| solved("return", None))
}

fn keeper_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| solved("keeper", Some(QUICK_KEEPER)))
}

/// A cloud of `n` particles around (x mm, y mm, θ deg), deterministic.
fn cloud(n: usize, x: f64, y: f64, t: f64) -> Vec<[f64; 3]> {
    (0..n)
        .map(|i| {
            let f = i as f64 / n as f64 - 0.5;
            [x + 300.0 * f, y - 200.0 * f, t + 20.0 * f]
        })
        .collect()
}

fn serve_lines(policy: &mut DecisionPolicy, input: &str) -> Vec<serde_json::Value> {
    let mut out = Vec::new();
    serve(policy, &mut input.as_bytes(), &mut out).unwrap();
    String::from_utf8(out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn without_time(mut v: serde_json::Value) -> serde_json::Value {
    v.as_object_mut().unwrap().remove("elapsed_us");
    v
}

#[test]
fn the_server_answers_as_the_library_for_the_same_seed() {
    let dir = return_dir();
    let seed = 17;
    // the library: the full task (transition tables sampled), its policy file, RealTimeQmdp
    let config = rtqmdp_tasks::ReturnConfig::default();
    let task = ReturnTask::new(config).unwrap();
    let file = open_policy(&task, dir).unwrap();
    let solved = Solved::from_file(&task, &file).unwrap();
    let mut lib = RealTimeQmdp::new(
        solved,
        RtConfig {
            seed,
            ..RtConfig::default()
        },
    )
    .unwrap();
    let clouds = [
        cloud(1000, -2000.0, 1000.0, 30.0),
        cloud(200, 0.0, -1500.0, -120.0),
        cloud(50, 1500.0, 300.0, 170.0),
    ];
    let mut lines = String::new();
    let mut expected = Vec::new();
    for c in &clouds {
        let poses: Vec<Pose> = c
            .iter()
            .map(|p| Pose::from_degrees(p[0], p[1], p[2]))
            .collect();
        let w = vec![1.0; poses.len()];
        let d = lib.decide(&Belief::poses(&poses, &w)).unwrap();
        expected.push((d.choice.action(), d.value, d.options.to_vec()));
        lines.push_str(&serde_json::json!({ "particles": c, "units": "mm-deg" }).to_string());
        lines.push('\n');
    }
    let mut policy = DecisionPolicy::open_with(
        dir,
        &OpenOptions {
            seed,
            ..OpenOptions::default()
        },
    )
    .unwrap();
    let replies = serve_lines(&mut policy, &lines);
    assert_eq!(replies.len(), clouds.len());
    for (r, (action, value, options)) in replies.iter().zip(&expected) {
        let r: Reply = serde_json::from_value(r.clone()).unwrap();
        assert_eq!(r.index, *action);
        assert_eq!(r.value.to_bits(), value.to_bits());
        assert_eq!(r.options.len(), options.len());
        for (a, b) in r.options.iter().zip(options) {
            assert_eq!(a.q.to_bits(), b.q.to_bits());
            assert_eq!(a.votes.to_bits(), b.votes.to_bits());
        }
    }
    // the same seed and lines again: the same replies; a reply does not depend on the lines
    // before it (request k is decision k of the seed)
    let again = serve_lines(&mut policy.fork().unwrap(), &lines);
    let a: Vec<_> = replies.into_iter().map(without_time).collect();
    let b: Vec<_> = again.into_iter().map(without_time).collect();
    assert_eq!(a, b);
    let with_junk = format!("junk\n{{}}\n{}", lines.lines().nth(2).unwrap());
    let third = serve_lines(&mut policy.fork().unwrap(), &with_junk);
    assert_eq!(without_time(third[2].clone()), a[2]);
}

#[test]
fn every_particle_in_one_cell_gives_pi_star_of_the_cell() {
    let dir = return_dir();
    let mut policy = DecisionPolicy::open(dir).unwrap();
    let task = ReturnTask::for_decisions(Default::default()).unwrap();
    let space = Model::space(&task);
    let pi = policy.policy().to_vec();
    let m = policy.action_names().len();
    let mut c = [0.0; 3];
    let (mut checked, mut agree) = (0, 0);
    for s in (0..space.len()).step_by(37) {
        if pi[s] as usize >= m {
            continue;
        }
        space.subspace(0).centre(s, &mut c);
        let particles = vec![[c[0], c[1], c[2]]; 100];
        let r = policy
            .decide(&Query {
                particles: &particles,
                weights: None,
                ball: None,
                units: Units::MmDeg,
            })
            .unwrap();
        checked += 1;
        agree += (r.index == Some(pi[s] as usize)) as usize;
    }
    assert!(checked > 300, "{checked}");
    assert_eq!(agree, checked, "{agree} of {checked} cells");
}

#[test]
fn bad_lines_do_not_stop_the_server() {
    let mut policy = DecisionPolicy::open(return_dir()).unwrap();
    let good = r#"{"particles": [[-1.0, 0.5, 0.1]], "units": "m-rad"}"#;
    let input = [
        good,
        "not json",
        r#"{"particles": [], "units": "m-rad"}"#,
        r#"{"particles": [[1, 2]], "units": "m-rad"}"#,
        r#"{"particles": [[1, 2, 3]]}"#,
        r#"{"particles": [[1, 2, 3]], "units": "mm"}"#,
        r#"{"particles": [[1, 2, 3]], "units": "m-rad", "weights": [1, 2]}"#,
        r#"{"particles": [[1, 2, 3]], "units": "m-rad", "weights": [-1]}"#,
        r#"{"particles": [[1, 2, 3]], "units": "m-rad", "weights": [0]}"#,
        r#"{"particles": [[1, 2, 3]], "units": "m-rad", "ball": {"r": 1, "phi": 0}}"#,
        r#"{"particles": [[1, 2, 3]], "units": "m-rad", "speed": 3}"#,
        r#"{"particles": [[1e999, 2, 3]], "units": "m-rad"}"#,
        r#"{"particles": [[NaN, 2, 3]], "units": "m-rad"}"#,
        "[1, 2, 3]",
        "\u{7f}\u{80}",
        "",
        good,
    ]
    .join("\n");
    let replies = serve_lines(&mut policy, &input);
    let fields: Vec<String> = replies
        .iter()
        .map(|r| match r.get("error") {
            Some(e) => e.as_str().unwrap().split(':').next().unwrap().to_string(),
            None => "ok".to_string(),
        })
        .collect();
    assert_eq!(
        fields,
        [
            "ok",
            "request",
            "particles",
            "particles[0]",
            "units",
            "units",
            "weights",
            "weights[0]",
            "weights",
            "ball",
            "speed",
            "particles[0][0]",
            "particles",
            "request",
            "request",
            "ok"
        ]
    );
    // a NaN given through the library interface (Python) is refused, naming the particle
    let nan = [[1.0, f64::NAN, 0.0]];
    let e = policy
        .decide(&Query {
            particles: &nan,
            weights: None,
            ball: None,
            units: Units::MRad,
        })
        .unwrap_err();
    assert!(e.to_string().starts_with("particles[0]: not finite"), "{e}");
}

/// An endless line of `n` bytes without a newline, then a newline and a good request.
struct Huge {
    left: usize,
    tail: &'static [u8],
}

impl Read for Huge {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.left > 0 {
            let k = self.left.min(buf.len());
            buf[..k].fill(b' ');
            self.left -= k;
            return Ok(k);
        }
        let k = self.tail.len().min(buf.len());
        buf[..k].copy_from_slice(&self.tail[..k]);
        self.tail = &self.tail[k..];
        Ok(k)
    }
}

#[test]
fn a_line_over_the_limit_is_refused_without_keeping_it() {
    let mut policy = DecisionPolicy::open(return_dir()).unwrap();
    let n = rtqmdp_serve::MAX_LINE_BYTES + 10;
    let mut input = BufReader::new(Huge {
        left: n,
        tail: b"\n{\"particles\": [[-1.0, 0.5, 0.1]], \"units\": \"m-rad\"}\n",
    });
    let mut out = Vec::new();
    let stats = serve(&mut policy, &mut input, &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2, "{text}");
    assert!(
        lines[0].contains(&format!("a line of {n} bytes")),
        "{}",
        lines[0]
    );
    assert!(lines[1].contains("\"action\""), "{}", lines[1]);
    assert_eq!((stats.decided, stats.refused), (1, 1));
    // the reader keeps at most the limit
    let mut buf = Vec::new();
    let mut r = BufReader::with_capacity(16, &b"0123456789abcdef0123\nok\n"[..]);
    assert_eq!(
        read_line_bounded(&mut r, &mut buf, 8).unwrap(),
        Line::TooLong(20)
    );
    assert!(buf.capacity() <= 64);
    assert_eq!(
        read_line_bounded(&mut r, &mut buf, 8).unwrap(),
        Line::Complete
    );
    assert_eq!(buf, b"ok");
    assert_eq!(read_line_bounded(&mut r, &mut buf, 8).unwrap(), Line::End);
}

#[test]
fn metres_and_radians_decide_as_millimetres_and_degrees() {
    let mut policy = DecisionPolicy::open(keeper_dir()).unwrap();
    assert_eq!(policy.task(), "keeper");
    let mm = cloud(300, 3500.0, 200.0, 180.0);
    let m: Vec<[f64; 3]> = mm
        .iter()
        .map(|p| [p[0] / 1000.0, p[1] / 1000.0, p[2].to_radians()])
        .collect();
    let q = |particles, units, ball| Query {
        particles,
        weights: None,
        ball,
        units,
    };
    let ball_mm = rtqmdp_serve::BallInput {
        r: 800.0,
        phi: 20.0,
    };
    let ball_m = rtqmdp_serve::BallInput {
        r: 0.8,
        phi: 20f64.to_radians(),
    };
    let a = policy
        .decide_at(&q(&mm, Units::MmDeg, Some(ball_mm)), 3)
        .unwrap();
    let b = policy
        .decide_at(&q(&m, Units::MRad, Some(ball_m)), 3)
        .unwrap();
    assert_eq!(a.action, b.action);
    assert!((a.value - b.value).abs() < 1e-6 * a.value.abs().max(1.0));
    // the ball reaches the keeper's decision: the library with the same belief agrees
    let config = parse_toml(QUICK_KEEPER, "quick").unwrap();
    let task = KeeperTask::for_decisions(config).unwrap();
    let file = open_policy(&task, keeper_dir()).unwrap();
    let mut lib = RealTimeQmdp::new(
        Solved::from_file(&task, &file).unwrap(),
        RtConfig::default(),
    )
    .unwrap();
    lib.reseed_at(0, 3);
    let poses: Vec<Pose> = mm
        .iter()
        .map(|p| Pose::from_degrees(p[0], p[1], p[2]))
        .collect();
    let w = vec![1.0; poses.len()];
    let ball = BallEstimate::RobotFrame {
        r: 800.0,
        phi: 20f64.to_radians(),
    };
    let d = lib.decide(&Belief::new(&poses, &w, ball)).unwrap();
    assert_eq!(d.choice.action(), a.index);
    assert_eq!(d.value.to_bits(), a.value.to_bits());
}

#[test]
fn a_folder_opens_with_the_configuration_it_records_and_refuses_another() {
    let dir = keeper_dir();
    // the folder records the quick configuration: no configuration needed to open it
    let p = DecisionPolicy::open(dir).unwrap();
    assert!(p.header().solve.get(rtqmdp_serve::CONFIG_KEY).is_some());
    // a configuration other than the solved one is refused, naming both hashes
    let e = DecisionPolicy::open_with(
        dir,
        &OpenOptions {
            config_toml: Some(String::new()),
            ..OpenOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("solved for configuration"), "{e}");
    // not a solve folder
    let e = DecisionPolicy::open(Path::new("/nonexistent/rtqmdp")).unwrap_err();
    assert!(e.to_string().contains("manifest.json"), "{e}");
}
