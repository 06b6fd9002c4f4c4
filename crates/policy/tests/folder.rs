//! The solve folder as one unit: manifest, verification, interrupted writes (by fault
//! injection into the atomic writer) and the reuse / refuse / solve decision.
use rtqmdp_grid::{Axis, GridSpace, StateSpace};
use rtqmdp_mdp::ActionInfo;
use rtqmdp_policy::faults::{self, Fault};
use rtqmdp_policy::{
    Contents, MANIFEST_FILE, Plan, PolicyError, PolicyHeader, Request, SolveFolder, SolveRecord,
};
use std::path::Path;

fn header(task: &str, hash: &str, subspace: &str) -> PolicyHeader {
    let pose = GridSpace::new(
        subspace,
        vec![
            Axis::new("x", 0.0, 300.0, 100.0, false).unwrap(),
            Axis::new("y", 0.0, 200.0, 100.0, false).unwrap(),
            Axis::new("theta", -180.0, 180.0, 90.0, true).unwrap(),
        ],
    )
    .unwrap();
    PolicyHeader {
        task: task.into(),
        space: StateSpace::new(vec![pose]).unwrap(),
        actions: vec![ActionInfo::named("a"), ActionInfo::named("b")],
        config_hash: hash.into(),
        solve: serde_json::json!({"task": task, "sweeps": 3}),
    }
}

/// Writes a solve whose values are all `fill`; returns the number of atomic writes it took.
fn write(
    dir: &Path,
    task: &str,
    hash: &str,
    subspace: &str,
    fill: f32,
    stop: &str,
    by: &str,
) -> Result<(), PolicyError> {
    let h = header(task, hash, subspace);
    let n = h.space.len();
    let values = vec![fill; n];
    let policy = vec![1u8; n];
    SolveFolder::new(dir)
        .write(&SolveRecord {
            header: &h,
            states: &rtqmdp_policy::DenseArrays {
                values: &values,
                policy: &policy,
            },
            stop_reason: stop,
            sweeps: 7,
            written_by: by,
            task_files: &[],
        })
        .map(|_| ())
}

fn req<'a>(task: &'a str, hash: &'a str, command: &'a str) -> Request<'a> {
    Request {
        task,
        config_hash: hash,
        command,
        explicit: false,
        force: false,
        allow_unconverged: false,
    }
}

const H1: &str = "1111111111111111";
const H2: &str = "2222222222222222";

fn refused_message(r: Result<Plan, PolicyError>) -> String {
    match r {
        Err(e @ PolicyError::Refused { .. }) => e.to_string(),
        other => panic!("expected a refusal, got {other:?}"),
    }
}

#[test]
fn a_written_solve_verifies_and_lists_every_file() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "keeper", H1, "pose", -1.0, "converged", "solve").unwrap();
    let m = SolveFolder::new(dir.path()).verify().unwrap();
    assert!(m.complete && m.converged());
    assert_eq!((m.task.as_str(), m.config_hash.as_str()), ("keeper", H1));
    let names: Vec<&str> = m.files.iter().map(|f| f.name.as_str()).collect();
    for f in [
        "policy.rtqp",
        "value_pose.npy",
        "policy_pose.npy",
        "grid.json",
        "solve.json",
    ] {
        assert!(names.contains(&f), "{f} not in the manifest: {names:?}");
        let len = std::fs::metadata(dir.path().join(f)).unwrap().len();
        assert_eq!(m.files.iter().find(|e| e.name == f).unwrap().bytes, len);
    }
}

#[test]
fn a_truncated_or_bit_flipped_npy_is_named_by_verify() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "keeper", H1, "pose", -1.0, "converged", "solve").unwrap();
    let npy = dir.path().join("value_pose.npy");
    let good = std::fs::read(&npy).unwrap();
    let folder = SolveFolder::new(dir.path());

    std::fs::write(&npy, &good[..good.len() - 3]).unwrap();
    let e = folder.verify().unwrap_err().to_string();
    assert!(e.contains("value_pose.npy") && e.contains("bytes"), "{e}");

    let mut flipped = good.clone();
    let last = flipped.len() - 1;
    flipped[last] ^= 0x10; // a value, not the header: it would load fine
    std::fs::write(&npy, &flipped).unwrap();
    let e = folder.verify().unwrap_err().to_string();
    assert!(e.contains("value_pose.npy") && e.contains("SHA-256"), "{e}");

    std::fs::write(&npy, &good).unwrap();
    folder.verify().unwrap();
    // …and a command that did not write it refuses to use it while damaged.
    std::fs::write(&npy, &flipped).unwrap();
    let msg = refused_message(folder.plan_use(&req("keeper", H1, "bench decide")));
    assert!(msg.contains("value_pose.npy"), "{msg}");
}

/// A write killed before any rename (1), before each file's rename (2..), or before the final
/// manifest: the folder never verifies as a mixture of the old and the new solve.
#[test]
fn a_write_killed_at_any_rename_never_leaves_a_verified_mixture() {
    // Count the atomic writes of one solve: the first k for which nothing fails.
    let mut writes = 0;
    for k in 1..50 {
        let dir = tempfile::tempdir().unwrap();
        let armed = faults::inject(k, Fault::Crash);
        let ok = write(dir.path(), "return", H1, "pose", -2.0, "converged", "solve").is_ok();
        drop(armed);
        if ok {
            writes = k - 1;
            break;
        }
    }
    assert!(
        writes >= 6,
        "a solve takes at least 6 atomic writes, found {writes}"
    );
    for k in 1..=writes {
        let dir = tempfile::tempdir().unwrap();
        write(
            dir.path(),
            "keeper",
            H1,
            "old",
            -1.0,
            "max sweeps",
            "reproduce",
        )
        .unwrap();
        let armed = faults::inject(k, Fault::Crash);
        let e = write(
            dir.path(),
            "return",
            H2,
            "pose",
            -2.0,
            "converged",
            "reproduce",
        );
        drop(armed);
        assert!(e.is_err(), "the crash at write {k} stops the writer");
        let folder = SolveFolder::new(dir.path());
        match folder.verify() {
            Ok(m) => {
                // Only possible when nothing was renamed yet: the old solve, intact.
                assert_eq!(
                    k, 1,
                    "write {k}: a manifest vouches for a half-written folder"
                );
                assert_eq!((m.task.as_str(), m.config_hash.as_str()), ("keeper", H1));
                assert!(dir.path().join("value_old.npy").exists());
            }
            Err(e) => {
                let e = e.to_string();
                assert!(
                    e.contains(MANIFEST_FILE) && e.contains("interrupted"),
                    "{e}"
                );
                // reproduce wrote it and may solve again; a command given it explicitly,
                // or another command, refuses.
                assert!(matches!(
                    folder.plan_use(&req("return", H2, "reproduce")).unwrap(),
                    Plan::Solve { .. }
                ));
                let msg = refused_message(folder.plan_use(&Request {
                    explicit: true,
                    ..req("return", H2, "reproduce")
                }));
                assert!(
                    msg.contains("interrupted") && msg.contains("--force"),
                    "{msg}"
                );
                refused_message(folder.plan_use(&req("return", H2, "bench decide")));
            }
        }
        // The crash left its temporary file, as a kill would; it is not a solve file.
        let after = write(
            dir.path(),
            "return",
            H2,
            "pose",
            -2.0,
            "converged",
            "reproduce",
        );
        after.unwrap();
        let m = folder.verify().unwrap();
        assert_eq!(m.task, "return");
        assert!(
            !dir.path().join("value_old.npy").exists(),
            "the old solve's export is removed by the new one"
        );
    }
}

#[test]
fn an_injected_error_leaves_the_old_file_and_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.csv");
    rtqmdp_policy::write_bytes_atomically(&path, b"old").unwrap();
    let armed = faults::inject(1, Fault::Error);
    assert!(rtqmdp_policy::write_bytes_atomically(&path, b"new").is_err());
    drop(armed);
    assert_eq!(std::fs::read(&path).unwrap(), b"old");
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().flatten().collect();
    assert_eq!(names.len(), 1, "the temporary file is removed");
}

#[test]
fn another_task_or_configuration_is_refused_unless_this_command_wrote_it() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "return", H1, "pose", -1.0, "converged", "solve").unwrap();
    let folder = SolveFolder::new(dir.path());
    let msg = refused_message(folder.plan_use(&req("keeper", H2, "bench decide")));
    assert!(
        msg.contains("`return`") && msg.contains(H1) && msg.contains("--force"),
        "{msg}"
    );
    let msg = refused_message(folder.plan_use(&req("return", H2, "reproduce")));
    assert!(msg.contains("written by `rtqmdp solve`"), "{msg}");
    // Nothing was touched.
    folder.verify().unwrap();
    // --force solves over it.
    assert!(matches!(
        folder
            .plan_use(&Request {
                force: true,
                ..req("keeper", H2, "bench decide")
            })
            .unwrap(),
        Plan::Solve { .. }
    ));
    // A folder reproduce wrote is re-solved by reproduce when its configuration changed …
    write(
        dir.path(),
        "return",
        H1,
        "pose",
        -1.0,
        "converged",
        "reproduce",
    )
    .unwrap();
    assert!(matches!(
        folder.plan_use(&req("return", H2, "reproduce")).unwrap(),
        Plan::Solve { .. }
    ));
    // … but not when it was named explicitly.
    refused_message(folder.plan_use(&Request {
        explicit: true,
        ..req("return", H2, "reproduce")
    }));
    // The same configuration is reused.
    assert!(matches!(
        folder.plan_use(&req("return", H1, "bench decide")).unwrap(),
        Plan::Reuse(_)
    ));
}

#[test]
fn the_solve_command_refuses_to_overwrite_another_configuration() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "keeper", H1, "pose", -1.0, "converged", "solve").unwrap();
    let folder = SolveFolder::new(dir.path());
    let r = Request {
        explicit: true,
        ..req("keeper", H2, "solve")
    };
    let e = folder.check_writable(&r).unwrap_err().to_string();
    assert!(e.contains(H1) && e.contains("--force"), "{e}");
    folder
        .check_writable(&Request { force: true, ..r })
        .unwrap();
    folder.check_writable(&req("keeper", H1, "solve")).unwrap();
    SolveFolder::new(dir.path().join("new"))
        .check_writable(&r)
        .unwrap();
}

#[test]
fn an_unconverged_solve_is_reused_only_when_allowed() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "keeper",
        H1,
        "pose",
        -1.0,
        "max sweeps",
        "solve",
    )
    .unwrap();
    let folder = SolveFolder::new(dir.path());
    let msg = refused_message(folder.plan_use(&req("keeper", H1, "bench decide")));
    assert!(
        msg.contains("did not converge") && msg.contains("--allow-unconverged"),
        "{msg}"
    );
    let plan = folder
        .plan_use(&Request {
            allow_unconverged: true,
            ..req("keeper", H1, "bench decide")
        })
        .unwrap();
    let Plan::Reuse(m) = plan else {
        panic!("expected reuse")
    };
    assert!(!m.converged());
    let mut lines = Vec::new();
    let reused = folder
        .use_or_solve::<PolicyError>(
            &Request {
                allow_unconverged: true,
                ..req("keeper", H1, "bench decide")
            },
            &mut |l| lines.push(l.to_string()),
            || panic!("must not solve"),
        )
        .unwrap();
    assert!(!reused.solved_now);
    let w = reused.unconverged_warning().unwrap();
    assert!(
        w.contains("NOT converged") && w.contains("max sweeps"),
        "{w}"
    );
}

#[test]
fn policy_files_without_a_manifest_are_refused_as_unverified() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "keeper", H1, "pose", -1.0, "converged", "solve").unwrap();
    std::fs::remove_file(dir.path().join(MANIFEST_FILE)).unwrap();
    let folder = SolveFolder::new(dir.path());
    assert!(matches!(
        folder.contents().unwrap(),
        Contents::Unvouched { .. }
    ));
    let msg = refused_message(folder.plan_use(&req("keeper", H1, "reproduce")));
    assert!(
        msg.contains("no manifest.json") && msg.contains("--force"),
        "{msg}"
    );
    let e = folder.verify().unwrap_err().to_string();
    assert!(e.contains(MANIFEST_FILE), "{e}");
    // The solve command may replace a legacy folder of the same configuration.
    folder.check_writable(&req("keeper", H1, "solve")).unwrap();
}

#[test]
fn an_npy_the_manifest_does_not_list_fails_verification() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "keeper", H1, "pose", -1.0, "converged", "solve").unwrap();
    std::fs::copy(
        dir.path().join("value_pose.npy"),
        dir.path().join("value_stale.npy"),
    )
    .unwrap();
    let e = SolveFolder::new(dir.path())
        .verify()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("value_stale.npy") && e.contains("not listed"),
        "{e}"
    );
}

#[test]
fn use_or_solve_solves_an_empty_folder_and_verifies_the_result() {
    let dir = tempfile::tempdir().unwrap();
    let folder = SolveFolder::new(dir.path().join("k"));
    let mut solved = 0;
    let r = folder
        .use_or_solve::<PolicyError>(&req("keeper", H1, "plot rollouts"), &mut |_| {}, || {
            solved += 1;
            write(
                folder.dir(),
                "keeper",
                H1,
                "pose",
                -3.0,
                "converged",
                "plot rollouts",
            )
        })
        .unwrap();
    assert_eq!(solved, 1);
    assert!(r.solved_now && r.unconverged_warning().is_none());
    assert_eq!(r.file.values()[0], -3.0);
}
