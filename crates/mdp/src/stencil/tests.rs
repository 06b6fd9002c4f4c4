//! Tests of the stencil and CSR backups against the explicit model, bit for bit.

use super::simd::Simd;
use super::{Collision, CsrBackup, StencilBackup, StencilModel, StencilStep};
use crate::model::CellKind;
use crate::{Backup, Model, SweepMode};
use crate::{ExplicitBackup, ValueIteration};
use rtqmdp_grid::Axis;
use rtqmdp_grid::GridSpace;

/// A small noisy stencil model with walls, a goal column and border exits.
fn model(nx: usize, ny: usize, nt: usize) -> StencilModel {
    let grid = GridSpace::new(
        "pose",
        vec![
            Axis::with_count("x", 0.0, 1.0, nx, false).unwrap(),
            Axis::with_count("y", 0.0, 1.0, ny, false).unwrap(),
            Axis::with_count("theta", 0.0, 1.0, nt, true).unwrap(),
        ],
    )
    .unwrap();
    let m = 5;
    let dirs = [
        (1, 0),
        (1, 1),
        (0, 1),
        (-1, 1),
        (-1, 0),
        (-1, -1),
        (0, -1),
        (1, -1),
    ];
    let mut stencils = Vec::new();
    for it in 0..nt {
        for a in 0..m {
            let d = dirs[(it * 8 / nt + a) % 8];
            let k = if a == 4 { 2 } else { 1 };
            stencils.push(vec![
                StencilStep {
                    dix: d.0 * k,
                    diy: d.1 * k,
                    itheta: it as u32,
                    p: 0.7,
                },
                StencilStep {
                    dix: d.0,
                    diy: 0,
                    itheta: ((it + 1) % nt) as u32,
                    p: 0.1,
                },
                StencilStep {
                    dix: 0,
                    diy: d.1,
                    itheta: ((it + nt - 1) % nt) as u32,
                    p: 0.1,
                },
                StencilStep {
                    dix: 0,
                    diy: 0,
                    itheta: it as u32,
                    p: 0.1,
                },
            ]);
        }
    }
    let kinds = (0..nx * ny * nt)
        .map(|s| {
            let (ix, iy) = (s / (ny * nt), (s / nt) % ny);
            // A wall across x, and blocks of whole vector runs out of the domain in the
            // middle of some rows (runs the Jacobi kernel skips).
            if (ix == nx / 2 && iy > 1) || (ix % 3 == 1 && (8..24).contains(&iy)) {
                CellKind::OutOfDomain
            } else if ix == nx - 1 {
                CellKind::Final(2.0)
            } else {
                CellKind::Regular
            }
        })
        .collect();
    let landing = (0..nx * ny).map(|c| -1.0 - (c % 3) as f32 * 0.25).collect();
    StencilModel::new(grid, m, stencils, kinds, landing, -30.0, 0.97, -5.0).unwrap()
}

/// Asserts that two solves made the same sweeps, values (bit for bit) and policy.
fn same_bits(a: &crate::Solution, b: &crate::Solution, what: &str) {
    assert_eq!(a.sweeps, b.sweeps, "{what}");
    assert!(
        a.values
            .iter()
            .zip(&b.values)
            .all(|(x, y)| x.to_bits() == y.to_bits()),
        "{what}: values differ"
    );
    assert_eq!(a.policy, b.policy, "{what}");
}

#[test]
fn stencil_and_csr_equal_the_explicit_model_bit_for_bit() {
    let m = model(13, 9, 6);
    let explicit = ExplicitBackup::new(&m).unwrap();
    let csr = CsrBackup::new(&m).unwrap();
    let stencil = StencilBackup::new(m.clone()).unwrap();
    for mode in [
        SweepMode::Jacobi,
        SweepMode::BlockGaussSeidel { block: 9 * 6 * 3 },
        SweepMode::BlockGaussSeidel { block: 1 << 20 },
    ] {
        for threads in [1, 2] {
            let vi = ValueIteration::default()
                .tolerance(1e-6)
                .mode(mode)
                .threads(threads);
            let a = vi.solve(&explicit).unwrap();
            let b = vi.solve(&stencil).unwrap();
            let c = vi.solve(&csr).unwrap();
            assert_eq!(a.sweeps, b.sweeps, "{mode:?}");
            assert_eq!(a.values, b.values, "{mode:?}");
            assert_eq!(a.policy, b.policy, "{mode:?}");
            assert_eq!(a.values, c.values, "{mode:?}");
            assert_eq!(a.policy, c.policy, "{mode:?}");
            let (mut qa, mut qb) = (vec![0.0; 5], vec![0.0; 5]);
            for s in (0..m.space().len()).filter(|&s| m.cell_kind(s) == CellKind::Regular) {
                explicit.q_values(s, &a.values, &mut qa);
                stencil.q_values(s, &a.values, &mut qb);
                assert_eq!(qa, qb, "state {s}");
            }
        }
    }
}

#[test]
fn every_jacobi_kernel_equals_the_explicit_model_on_awkward_sizes() {
    // ny not a multiple of the lane width (and below it, and spanning wide runs plus a
    // tail), a single heading, a grid narrower than the stencil's reach.
    for (nx, ny, nt) in [(13, 9, 6), (7, 37, 1), (5, 3, 4), (4, 70, 2), (9, 8, 3)] {
        let m = model(nx, ny, nt);
        let explicit = ExplicitBackup::new(&m).unwrap();
        let mut stencil = StencilBackup::new(m.clone()).unwrap();
        for threads in [1, 2] {
            let vi = ValueIteration::default()
                .tolerance(1e-6)
                .mode(SweepMode::Jacobi)
                .threads(threads);
            let a = vi.solve(&explicit).unwrap();
            for simd in Simd::supported() {
                stencil.simd = simd;
                let b = vi.solve(&stencil).unwrap();
                same_bits(
                    &a,
                    &b,
                    &format!("{nx}x{ny}x{nt}, {simd:?}, {threads} threads"),
                );
            }
        }
    }
}

#[test]
fn stay_collisions_equal_the_explicit_model_bit_for_bit() {
    // A landing out of the domain returns to the state itself (the map task's collisions):
    // every kernel, sweep mode, instruction set and thread count against the explicit model,
    // whose successor is then the state itself.
    for (nx, ny, nt) in [(13, 9, 6), (7, 37, 1), (4, 70, 2), (9, 8, 3)] {
        let m = model(nx, ny, nt).with_collision(Collision::Stay);
        let explicit = ExplicitBackup::new(&m).unwrap();
        let csr = CsrBackup::new(&m).unwrap();
        let mut stencil = StencilBackup::new(m.clone()).unwrap();
        for mode in [
            SweepMode::Jacobi,
            SweepMode::BlockGaussSeidel { block: ny * nt * 3 },
            SweepMode::BlockGaussSeidel { block: 1 << 20 },
        ] {
            for threads in [1, 2] {
                let vi = ValueIteration::default()
                    .tolerance(1e-6)
                    .mode(mode)
                    .threads(threads);
                let a = vi.solve(&explicit).unwrap();
                let c = vi.solve(&csr).unwrap();
                assert_eq!(a.values, c.values, "csr {mode:?}");
                for simd in Simd::supported() {
                    stencil.simd = simd;
                    let b = vi.solve(&stencil).unwrap();
                    let what = format!("{nx}x{ny}x{nt}, {mode:?}, {simd:?}, {threads} threads");
                    same_bits(&a, &b, &what);
                }
                let (mut qa, mut qb) = (vec![0.0; 5], vec![0.0; 5]);
                for s in (0..m.space().len()).filter(|&s| m.cell_kind(s) == CellKind::Regular) {
                    explicit.q_values(s, &a.values, &mut qa);
                    stencil.q_values(s, &a.values, &mut qb);
                    assert_eq!(qa, qb, "state {s}");
                }
            }
        }
        // Stay differs from Terminal where some landing leaves the domain.
        let terminal = ValueIteration::default()
            .tolerance(1e-6)
            .solve(&StencilBackup::new(model(nx, ny, nt)).unwrap())
            .unwrap();
        let stay = ValueIteration::default()
            .tolerance(1e-6)
            .solve(&stencil)
            .unwrap();
        assert_ne!(terminal.values, stay.values);
    }
}

/// A corridor `len` cells long in x (one y cell, one heading): action 0 steps +x, action 1
/// steps −x, each with probability 0.8 (else it stays); the goal at the +x end; a wall of
/// out-of-domain cells at `wall` (if any). Step −1, collision −101, discount 1.
fn corridor(len: usize, wall: Option<usize>) -> StencilModel {
    let grid = GridSpace::new(
        "pose",
        vec![
            Axis::with_count("x", 0.0, 1.0, len, false).unwrap(),
            Axis::with_count("y", 0.0, 1.0, 1, false).unwrap(),
            Axis::with_count("theta", 0.0, 1.0, 1, true).unwrap(),
        ],
    )
    .unwrap();
    let step = |dix| StencilStep {
        dix,
        diy: 0,
        itheta: 0,
        p: 0.8,
    };
    let still = StencilStep {
        dix: 0,
        diy: 0,
        itheta: 0,
        p: 0.2,
    };
    let kinds = (0..len)
        .map(|ix| {
            if Some(ix) == wall {
                CellKind::OutOfDomain
            } else if ix == len - 1 {
                CellKind::Final(0.0)
            } else {
                CellKind::Regular
            }
        })
        .collect();
    StencilModel::new(
        grid,
        2,
        vec![vec![step(1), still], vec![step(-1), still]],
        kinds,
        vec![-1.0; len],
        -101.0,
        1.0,
        0.0,
    )
    .unwrap()
    .with_collision(Collision::Stay)
}

#[test]
fn with_stay_collisions_no_path_length_makes_crashing_optimal() {
    // 400 cells: with a terminal collision of cost 100, every cell more than ~80 steps from
    // the goal would rather step into the wall at x = −1.
    let m = corridor(400, None);
    let terminal = StencilBackup::new(m.clone().with_collision(Collision::Terminal)).unwrap();
    let vi = ValueIteration::default().tolerance(1e-4).max_sweeps(20_000);
    let t = vi.solve(&terminal).unwrap();
    assert_eq!(
        t.policy[0], 1,
        "the terminal model crashes from the far end"
    );
    let stay = vi.solve(&StencilBackup::new(m.clone()).unwrap()).unwrap();
    assert_eq!(stay.stop_reason, crate::StopReason::Converged);
    for ix in 0..399 {
        assert_eq!(stay.policy[ix], 0, "cell {ix} heads for the goal");
        assert!(m.collision_probability(ix, stay.policy[ix] as usize) < 0.5);
    }
    // V* decreases away from the goal: 1.25 s per cell (0.8 per step).
    for ix in 1..399 {
        assert!(stay.values[ix - 1] < stay.values[ix], "cell {ix}");
    }
    assert!(
        (stay.values[0] + 399.0 * 1.25).abs() < 0.1,
        "{}",
        stay.values[0]
    );
}

#[test]
fn states_that_cannot_reach_a_final_state_are_blocked() {
    // A wall at x = 100 cuts cells 0..100 off the goal: with stay collisions and discount 1
    // their value would fall forever; blocked, the solve converges.
    let mut m = corridor(300, Some(100));
    let before = ValueIteration::default()
        .tolerance(1e-4)
        .max_sweeps(3000)
        .solve(&StencilBackup::new(m.clone()).unwrap())
        .unwrap();
    assert_ne!(before.stop_reason, crate::StopReason::Converged);
    assert_eq!(m.block_unreachable(), 100);
    assert_eq!(m.block_unreachable(), 0, "a second pass finds nothing");
    for ix in 0..300 {
        let blocked = m.cell_kind(ix) == CellKind::OutOfDomain;
        assert_eq!(blocked, ix <= 100, "cell {ix}");
    }
    let after = ValueIteration::default()
        .tolerance(1e-4)
        .max_sweeps(3000)
        .solve(&StencilBackup::new(m).unwrap())
        .unwrap();
    assert_eq!(after.stop_reason, crate::StopReason::Converged);
}

#[test]
fn bad_stencils_are_refused() {
    let m = model(4, 4, 2);
    let mut st = m.stencils.clone();
    st[0][0].p = 0.2;
    let e = StencilModel::new(
        m.space.subspace(0).clone(),
        5,
        st,
        m.kinds.clone(),
        m.landing_reward.clone(),
        -1.0,
        0.9,
        0.0,
    )
    .unwrap_err();
    assert!(e.to_string().contains("sum to"), "{e}");
}
