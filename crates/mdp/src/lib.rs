//! The discrete MDP interface and the offline solver of the real-time Q_MDP method.
//!
//! * [`Model`] — a task as an MDP over a [`StateSpace`](rtqmdp_grid::StateSpace): actions,
//!   successor distributions with rewards R(s, a, s'), terminal cells (final states with their
//!   values, cells out of the domain) and a discount. Successors are *visited*, never stored, so
//!   a model can compute them from a shared structure (a stencil) instead of explicit lists.
//! * [`Backup`] — the Bellman operator the solver drives. [`ExplicitBackup`] derives it from any
//!   [`Model`]; a structured task (the keeper's factorised pose × ball transitions) implements
//!   it directly for speed. [`StencilBackup`] is the compiled operator of any translation-
//!   invariant pose-grid task ([`StencilModel`]: stencils of flat offsets and weights over a
//!   padded value array); [`CsrBackup`] compiles any [`Model`] once into successor lists.
//! * [`ValueIteration`] — parallel value iteration (rayon, caller's thread count) to a
//!   max-change tolerance, a sweep limit, a time limit or a cancel, with [`Observer`] hooks
//!   (progress, log lines, [`Checkpointer`]) and resumable checkpoints. Results are V\* as
//!   `f32` and π\* as `u8` codes (`0..m` an action, [`FINAL_CODE`], [`OUT_OF_DOMAIN_CODE`]).
//!   The same inputs give bit-identical V\* whatever the thread count.
//!
//! # Examples
//!
//! A three-cell corridor: walking right costs 1 per step, the right end is final with value 0.
//!
//! ```
//! use rtqmdp_grid::{Axis, GridSpace, StateSpace};
//! use rtqmdp_mdp::{CellKind, ExplicitBackup, Model, Successor, ValueIteration};
//!
//! struct Corridor(StateSpace);
//! impl Model for Corridor {
//!     fn space(&self) -> &StateSpace { &self.0 }
//!     fn n_actions(&self) -> usize { 1 }
//!     fn cell_kind(&self, s: usize) -> CellKind {
//!         if s == 2 { CellKind::Final(0.0) } else { CellKind::Regular }
//!     }
//!     fn successors(&self, s: usize, _a: usize, visit: &mut dyn FnMut(Successor, f32, f32)) {
//!         visit(Successor::State(s + 1), 1.0, -1.0);
//!     }
//! }
//! let space = StateSpace::single(
//!     GridSpace::new("x", vec![Axis::new("x", 0.0, 3.0, 1.0, false).unwrap()]).unwrap());
//! let model = Corridor(space);
//! let solution = ValueIteration::default().solve(&ExplicitBackup::new(&model).unwrap()).unwrap();
//! assert_eq!(solution.values, vec![-2.0, -1.0, 0.0]);
//! ```

mod backup;
mod checkpoint;
mod csr;
mod error;
pub mod limits;
mod model;
mod observe;
mod solver;
pub mod stencil;
pub mod synthetic;

pub use backup::{Backup, ExplicitBackup, SweepMode};
pub use checkpoint::{Checkpoint, Checkpointer};
pub use csr::CsrBackup;
pub use error::MdpError;
pub use model::{
    ActionInfo, CellKind, FINAL_CODE, MAX_ACTIONS, Model, OUT_OF_DOMAIN_CODE, Successor,
};
pub use observe::{LogObserver, Observer, SweepReport};
pub use solver::{Solution, StopReason, ValueIteration};
pub use stencil::{
    Collision, StateKinds, StateKindsBuilder, StencilBackup, StencilModel, StencilStep,
};
