//! The cases of the hostile-user review (issue #30) that concern opening and solving: each
//! reproduces what once went wrong and checks that it is now refused with a clear message or
//! handled, with nothing lost and no crash.

use rtqmdp_serve::solve::{SolveRequest, solve};
use rtqmdp_serve::{DecisionPolicy, OpenOptions, Query, Units};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn solve_return(dir: &Path, config: Option<&str>, threads: usize) -> Result<(), String> {
    solve(&SolveRequest {
        task: "return",
        config_toml: config,
        out: dir,
        tolerance: 0.01,
        threads,
        force: true,
        written_by: "test",
    })
    .map(|_| ())
    .map_err(|e| e.to_string())
}

/// The return task solved once per test binary.
fn base_return() -> &'static Path {
    static DIR: std::sync::OnceLock<(tempfile::TempDir, PathBuf)> = std::sync::OnceLock::new();
    let (_, dir) = DIR.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("return");
        solve_return(&dir, None, 0).unwrap();
        (tmp, dir)
    });
    dir
}

/// A copy of the solved return folder in a fresh temporary folder, to damage.
fn fresh_return() -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("return");
    std::fs::create_dir(&dir).unwrap();
    for entry in std::fs::read_dir(base_return()).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), dir.join(entry.file_name())).unwrap();
    }
    (tmp, dir)
}

fn reply(policy: &mut DecisionPolicy) -> (String, f64) {
    let particles = [[-1000.0, 300.0, 20.0], [-1100.0, 250.0, 30.0]];
    let r = policy
        .decide_at(
            &Query {
                particles: &particles,
                weights: None,
                ball: None,
                units: Units::MmDeg,
            },
            0,
        )
        .unwrap();
    (r.action, r.value)
}

/// Case 1: the library's solve applies the CLI's limits before allocating or spawning.
#[test]
fn a_library_solve_applies_the_limits_before_allocating_or_spawning() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x");
    let max = rtqmdp_mdp::limits::max_threads();
    for threads in [max + 1, 100_000] {
        let e = solve_return(&out, None, threads).unwrap_err();
        assert!(e.starts_with("threads: expected at most"), "{e}");
    }
    if rtqmdp_mdp::limits::available_memory().is_some() {
        // 2.187e9 states: grew to 24 GB from Python before; refused at once now
        let t = Instant::now();
        let e = solve_return(
            &out,
            Some("[grid.x]\nlo = -2100.0\nhi = 2400.0\nwidth = 0.001\n"),
            1,
        )
        .unwrap_err();
        assert!(
            e.contains("2187000000 states") && e.contains("available"),
            "{e}"
        );
        assert!(t.elapsed() < Duration::from_secs(20), "{:?}", t.elapsed());
    }
    assert!(!out.join("manifest.json").exists(), "nothing written");
}

/// Case 4: the manifest binds `policy.rtqp`: a valid policy file of the same size but other
/// contents (its own trailer CRC correct, as any solve's is) does not verify — under the
/// manifest's old CRC-32 it passed, since a file ending with its own CRC-32 always has the
/// same CRC-32 — and a manifest edited to vouch for a file of another solve is caught by the
/// header's stop reason.
#[test]
fn a_swapped_policy_file_does_not_verify() {
    let (_tmp, dir) = fresh_return();
    let path = dir.join("policy.rtqp");
    let original = rtqmdp_policy::PolicyFile::open(&path, None).unwrap();
    let header = original.header().clone();
    let n = original.values().len();
    let size = std::fs::metadata(&path).unwrap().len();
    // another policy: V* all -6, pi* all action 0; same header, so the same size
    rtqmdp_policy::write_policy(&path, &header, &vec![-6.0; n], &vec![0; n]).unwrap();
    assert_eq!(std::fs::metadata(&path).unwrap().len(), size);
    rtqmdp_policy::PolicyFile::open(&path, None).expect("a valid policy file by itself");
    let e = rtqmdp_policy::SolveFolder::new(&dir)
        .verify()
        .unwrap_err()
        .to_string();
    assert!(e.contains("policy.rtqp") && e.contains("SHA-256"), "{e}");
    let e = DecisionPolicy::open(&dir).unwrap_err().to_string();
    assert!(e.contains("SHA-256"), "{e}");

    // a policy of a solve that stopped at its sweep limit, and a manifest rewritten to vouch
    // for its bytes: the header's record of the stop disagrees with the manifest's
    let mut short = header.clone();
    short.solve["stop_reason"] = "sweep_limit".into();
    short.solve["sweeps"] = 5.into();
    rtqmdp_policy::write_policy(&path, &short, &vec![-6.0; n], &vec![0; n]).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let mpath = dir.join("manifest.json");
    let mut m: serde_json::Value = serde_json::from_slice(&std::fs::read(&mpath).unwrap()).unwrap();
    for f in m["files"].as_array_mut().unwrap() {
        if f["name"] == "policy.rtqp" {
            f["sha256"] = rtqmdp_policy::sha256_hex(&bytes).into();
            f["bytes"] = bytes.len().into();
        }
    }
    std::fs::write(&mpath, serde_json::to_vec(&m).unwrap()).unwrap();
    let e = rtqmdp_policy::SolveFolder::new(&dir)
        .verify()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("header records stop sweep_limit after 5 sweeps"),
        "{e}"
    );
}

/// Case 5: an open policy keeps the bytes it verified: replacing, rewriting or truncating the
/// file under it changes no reply and cannot fault it (it used to SIGBUS).
#[test]
fn a_policy_changed_under_an_open_reader_changes_nothing() {
    let (_tmp, dir) = fresh_return();
    let mut policy = DecisionPolicy::open(&dir).unwrap();
    let before = reply(&mut policy);
    let path = dir.join("policy.rtqp");
    let mut bytes = std::fs::read(&path).unwrap();
    let at = bytes.len() / 2;
    for b in &mut bytes[at..] {
        *b = !*b;
    }
    std::fs::write(&path, &bytes).unwrap(); // rewritten in place
    assert_eq!(reply(&mut policy), before);
    std::fs::OpenOptions::new()
        .write(true)
        .open(&path)
        .unwrap()
        .set_len(0)
        .unwrap(); // truncate -s 0
    assert_eq!(reply(&mut policy), before);
    assert_eq!(policy.values().len(), policy.policy().len());
    // a new reader sees the damage
    assert!(DecisionPolicy::open(&dir).is_err());
}

/// Case 6: a file of the folder that is not a regular file is refused at once instead of
/// hanging the reader (a symlink to /dev/zero spun for ever; a FIFO blocked).
#[cfg(unix)]
#[test]
fn non_regular_files_are_refused_without_hanging() {
    let (_tmp, dir) = fresh_return();
    let policy = dir.join("policy.rtqp");
    std::fs::remove_file(&policy).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &policy).unwrap();
    let e = DecisionPolicy::open(&dir).unwrap_err().to_string();
    assert!(
        e.contains("character device") && e.contains("not a regular file"),
        "{e}"
    );
    let e = rtqmdp_policy::SolveFolder::new(&dir)
        .verify()
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a regular file"), "{e}");

    let (_tmp2, dir) = fresh_return();
    let grid = dir.join("grid.json");
    std::fs::remove_file(&grid).unwrap();
    let status = std::process::Command::new("mkfifo")
        .arg(&grid)
        .status()
        .unwrap();
    assert!(status.success());
    // a reader that blocked would hang the test: do it on a thread with a deadline
    let (tx, rx) = std::sync::mpsc::channel();
    let d = dir.clone();
    std::thread::spawn(move || {
        let _ = tx.send(
            DecisionPolicy::open(&d)
                .map(|_| ())
                .map_err(|e| e.to_string()),
        );
    });
    let got = rx
        .recv_timeout(Duration::from_secs(30))
        .expect("opening a folder with a FIFO in it returned");
    let e = got.unwrap_err();
    assert!(e.contains("grid.json") && e.contains("FIFO"), "{e}");
}

/// Case 7: a configuration is compared with the policy's by hash before the task is built: a
/// configuration of 2.2·10⁹ states (it tried to allocate 17.5 GB and aborted) is refused
/// as "solved for configuration …" at once.
#[test]
fn configuration_hashes_are_compared_before_the_task_is_built() {
    let (_tmp, dir) = fresh_return();
    let t = Instant::now();
    let e = DecisionPolicy::open_with(
        &dir,
        &OpenOptions {
            config_toml: Some("[grid.x]\nlo = -2100.0\nhi = 2400.0\nwidth = 0.001\n".into()),
            ..OpenOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("solved for configuration"), "{e}");
    assert!(t.elapsed() < Duration::from_secs(20), "{:?}", t.elapsed());
}

/// Case 10: weights are scaled by their largest (by a power of two, exactly) before deciding:
/// a lone subnormal weight decides as a weight of 1 (it gave -14.0 against -13.51), weights
/// near 1e±300 keep their standard errors (they were null beyond about 1e±154), and two
/// weights of 1e308 are accepted (their sum overflowed: "no positive finite weight").
#[test]
fn weights_of_any_magnitude_decide_as_their_normalised_form() {
    let mut policy = DecisionPolicy::open(base_return()).unwrap();
    let particles = [
        [-1000.0, 300.0, 20.0],
        [-1100.0, 250.0, 30.0],
        [-900.0, -200.0, -40.0],
    ];
    let mut decide = |w: &[f64]| {
        let r = policy
            .decide_at(
                &Query {
                    particles: &particles,
                    weights: Some(w),
                    ball: None,
                    units: Units::MmDeg,
                },
                3,
            )
            .unwrap();
        (r.action, r.value, r.std_error)
    };
    let lone = decide(&[1.0, 0.0, 0.0]);
    assert_eq!(decide(&[5e-324, 0.0, 0.0]), lone);
    let reference = decide(&[1.0, 2.0, 0.5]);
    assert!(reference.2.is_some(), "{reference:?}");
    for scale in [1e-300, 1e-160, 1e160, 1e300] {
        let got = decide(&[scale, 2.0 * scale, 0.5 * scale]);
        assert_eq!(got.0, reference.0, "{scale:e}");
        assert!((got.1 - reference.1).abs() < 1e-9, "{scale:e}: {got:?}");
        let (g, r) = (got.2.unwrap(), reference.2.unwrap());
        assert!((g - r).abs() < 1e-9 * r.max(1.0), "{scale:e}: {got:?}");
    }
    // equal weights: the same decision as equal weights of 1, up to rounding (1e308 is not a
    // power of two times 1)
    let (big, one) = (decide(&[1e308, 1e308, 1e308]), decide(&[1.0, 1.0, 1.0]));
    assert_eq!(big.0, one.0);
    assert!((big.1 - one.1).abs() < 1e-9 && (big.2.unwrap() - one.2.unwrap()).abs() < 1e-9);
}

/// Cases 8 and 9: a navigation folder keeps its map (it recorded the map path as typed, so
/// it did not open from another folder, or opened against another map of that name), and a
/// goal unreachable from part of the map is reported (it "converged" silently, with π\*
/// driving into the wall there; now those states are blocked, counted and warned about when
/// the folder is solved and when it is opened).
#[test]
fn a_navigate_folder_keeps_its_map_and_reports_an_unreachable_goal() {
    use rtqmdp_map::{Occupancy, OccupancyMap};
    let tmp = tempfile::tempdir().unwrap();
    // a 3 m x 1 m room at 5 cm, split by a wall at x = 1.5 m; the goal in the east half
    let map = OccupancyMap::from_fn(60, 20, 0.05, [0.0, 0.0], |ix, iy| {
        if ix == 0 || iy == 0 || ix == 59 || iy == 19 || ix == 30 {
            Occupancy::Occupied
        } else {
            Occupancy::Free
        }
    });
    let yaml = tmp.path().join("split.yaml");
    map.save(&yaml).unwrap();
    let out = tmp.path().join("nav");
    let config = format!(
        "map = {:?}\ngoal = [2.5, 0.5, 0.0]\nheading_cells = 8\n[transitions]\npose_samples = 500\n",
        yaml.display().to_string()
    );
    solve(&SolveRequest {
        task: "navigate",
        config_toml: Some(&config),
        out: &out,
        tolerance: 0.01,
        threads: 0,
        force: false,
        written_by: "test",
    })
    .unwrap();
    let solve_json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("solve.json")).unwrap()).unwrap();
    let r = &solve_json["task_facts"]["reachability"];
    let (unreachable, regular) = (
        r["unreachable_states"].as_u64().unwrap(),
        r["regular_states"].as_u64().unwrap(),
    );
    // the west half (x cells 1-29 against 31-58 of free space) cannot reach the goal
    assert!(
        unreachable > regular / 3 && unreachable < regular * 2 / 3,
        "{r}"
    );
    // the map the folder was solved with is gone: the folder's own copy is used
    std::fs::remove_file(&yaml).unwrap();
    std::fs::remove_file(tmp.path().join("split.pgm")).unwrap();
    let mut p = DecisionPolicy::open(&out).unwrap();
    assert_eq!(p.task(), "navigate");
    // opening it repeats the solve's warning (for the server and Python)
    let warnings = p.warnings();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains("cannot be reached"), "{warnings:?}");
    assert_eq!(r["collision_preferring_states"].as_u64(), Some(0), "{r}");
    let manifest = rtqmdp_policy::SolveFolder::new(&out).verify().unwrap();
    assert!(manifest.files.iter().any(|f| f.name == "map.pgm"));
    let reply = p
        .decide_at(
            &Query {
                particles: &[[2.4, 0.5, 0.0]],
                weights: None,
                ball: None,
                units: Units::MRad,
            },
            0,
        )
        .unwrap();
    assert!(!reply.action.is_empty());
    // a changed copy is caught
    std::fs::write(out.join("map.pgm"), b"P5\n1 1\n255\n\0").unwrap();
    assert!(DecisionPolicy::open(&out).is_err());
}

/// Minor case: a request quoting a 10 MB unknown key got a 20 MB error reply; replies now
/// quote at most `MAX_MESSAGE_CHARS` characters of the field and of the message.
#[test]
fn an_error_reply_does_not_echo_a_huge_request() {
    let mut policy = DecisionPolicy::open(base_return()).unwrap();
    let key = "k".repeat(10 << 20);
    let line = format!(r#"{{"particles": [[0, 0, 0]], "units": "m-rad", "{key}": 1}}"#);
    let (reply, ok) = rtqmdp_serve::server::reply_to_line(&mut policy, line.as_bytes(), 0);
    assert!(!ok);
    assert!(reply.len() < 1000, "{} bytes", reply.len());
    assert!(
        reply.contains("unknown field") || reply.contains('…'),
        "{reply}"
    );
}
