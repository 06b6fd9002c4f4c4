//! The stencil model of translation-invariant pose-grid tasks and its compiled Bellman
//! operator: [`StencilModel`] (in `model.rs`), [`StencilBackup`] (the padded array and the
//! scalar Gauss–Seidel kernel, in `backup.rs`) and its vectorised Jacobi kernel (`simd.rs`).
//! [`CsrBackup`], for any [`Model`](crate::Model) compiled once into successor lists, lives in
//! its own module and is re-exported here for the old path.
//!
//! Both backups accumulate every Q in `f64` in the model's successor order, computing each
//! term as `p · (r + γ V(s'))` exactly as [`ExplicitBackup`](crate::ExplicitBackup) does, so on
//! the same model and sweep mode they give **bit-identical** values and policies (the tests
//! check it).
//!
//! # The stencil kernel
//!
//! A [`StencilModel`] is a grid `nx × ny × nt` (x, y, heading; row-major, heading fastest)
//! whose transitions do not depend on the x-y cell: from heading cell `it` action `a` lands at
//! offset `(dix, diy)` in heading cell `itheta` with probability `p`, one stencil per
//! `(it, a)`. The reward of a transition is a function of where it lands: the landing reward of
//! the destination x-y cell, or [`StencilModel::out_reward`] when it lands out of the domain
//! (off the grid or on a cell that is out of the domain).
//!
//! Each sweep first writes `u(s') = r(s') + γ V(s')` into a value array **padded** by the
//! stencil's reach on every x-y border, whose padding and out-of-domain cells hold the constant
//! `r_out + γ V_out` ([`Collision::Terminal`], the paper's tasks). With [`Collision::Stay`] (a
//! collision keeps the robot in the state it left: the navigation task) they hold the sentinel
//! NaN instead, and the kernels add `p · (r_out + γ V(s))` of the source state `s` for a lane
//! that reads it — a compare and a select per lane, the same term in the same order as the
//! explicit model's self-transition, so still bit for bit. A stencil entry is then a (flat offset, weight) pair and
//! `Q(s, a) = Σ_e p_e · u(base(s) + offset_e)` runs with no bounds or domain checks. The padded
//! buffers are allocated once in [`StencilBackup::new`] (the Gauss–Seidel blocks' working
//! copies on the first sweep with a given block size); a sweep allocates nothing.
//!
//! Two layouts of the padded array serve the two sweep modes:
//!
//! * **Gauss–Seidel** keeps the state order (heading fastest) and backs up one state at a
//!   time in that order, four actions in lockstep, as its semantics require (a backup reads the
//!   values already updated in its block).
//! * **Jacobi** uses a heading-major copy: one padded x-y plane per heading cell, y fastest,
//!   rows rounded up to the vector width. Since the stencil does not depend on the x-y cell,
//!   one entry `(offset, p)` applies to a whole run of consecutive y cells of one heading and
//!   reads them with one contiguous load: the kernel vectorises across states (runs of 8 or
//!   32 y cells, two actions in lockstep), not across entries. Each lane sums its own Q in the
//!   same entry order with separate IEEE multiplies and adds (no fused multiply-add), so the
//!   values are those of the scalar kernel bit for bit, on AVX-512, AVX2 (detected at run time)
//!   or the portable build alike.
//!
//! Gauss–Seidel blocks are whole x-slices (`ny · nt` states): a block of `block` states is
//! rounded down to whole slices (at least one). Blocks are fixed by the mode, never by the
//! thread count, so results do not depend on it.

mod backup;
mod model;
mod simd;
#[cfg(test)]
mod tests;

pub use crate::csr::CsrBackup;
pub use backup::StencilBackup;
pub use model::{Collision, StencilModel, StencilStep};
