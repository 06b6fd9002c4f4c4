//! A reused policy that did not converge is reported (`SolveFolder::unconverged_note`).

use rtqmdp_grid::{Axis, GridSpace, StateSpace};
use rtqmdp_policy::PolicyHeader;
use rtqmdp_policy::{SolveFolder, SolveRecord};
use std::path::Path;

fn write(dir: &Path, stop: &str) {
    let space = StateSpace::single(
        GridSpace::new("pose", vec![Axis::new("x", 0.0, 2.0, 1.0, false).unwrap()]).unwrap(),
    );
    let header = PolicyHeader {
        task: "return".into(),
        space,
        actions: vec![rtqmdp_mdp::ActionInfo::named("a")],
        config_hash: "0123456789abcdef".into(),
        solve: serde_json::json!({}),
    };
    SolveFolder::new(dir)
        .write(&SolveRecord {
            header: &header,
            states: &rtqmdp_policy::DenseArrays {
                values: &[0.0, 1.0],
                policy: &[0, 0],
            },
            stop_reason: stop,
            sweeps: 1,
            written_by: "solve",
            task_files: &[],
        })
        .unwrap();
}

#[test]
fn the_report_says_when_a_reused_policy_did_not_converge() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "sweep_limit");
    let note = SolveFolder::new(dir.path()).unconverged_note();
    assert!(
        note.contains("NOT converged") && note.contains("sweep_limit"),
        "{note}"
    );
    write(dir.path(), "converged");
    assert_eq!(SolveFolder::new(dir.path()).unconverged_note(), "");
    assert_eq!(
        SolveFolder::new(dir.path().join("none")).unconverged_note(),
        ""
    );
}
