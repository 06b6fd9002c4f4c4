//! The return task on the compiled stencil backup gives the same solution as its explicit
//! model, bit for bit, in both sweep modes, one block or several, 1 or 2 threads.

use rtqmdp_mdp::{Backup, ExplicitBackup, StencilBackup, SweepMode, ValueIteration};
use rtqmdp_tasks::{ReturnConfig, ReturnTask};

#[test]
fn the_stencil_backup_equals_the_explicit_return_model() {
    let mut config = ReturnConfig {
        discount: 0.99,
        ..ReturnConfig::default()
    };
    config.transitions.pose_samples = 2000;
    let task = ReturnTask::new(config).unwrap();
    let explicit = ExplicitBackup::new(&task).unwrap();
    let stencil = StencilBackup::new(task.stencil_model().unwrap()).unwrap();
    for (mode, threads) in [
        (SweepMode::BlockGaussSeidel { block: 1 << 18 }, 1),
        (SweepMode::BlockGaussSeidel { block: 27 * 18 * 5 }, 2),
        (SweepMode::Jacobi, 2),
    ] {
        {
            let vi = ValueIteration::default()
                .tolerance(1e-3)
                .mode(mode)
                .threads(threads);
            let a = vi.solve(&explicit).unwrap();
            let b = vi.solve(&stencil).unwrap();
            assert_eq!(a.sweeps, b.sweeps, "{mode:?}");
            // the stencil backup's compact index of the states in the domain, expanded
            let (values, policy) = stencil.to_dense(&b.values, &b.policy);
            assert!(
                a.values
                    .iter()
                    .zip(&values)
                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                "{mode:?}: values differ"
            );
            assert_eq!(a.policy, policy, "{mode:?}");
        }
    }
}
