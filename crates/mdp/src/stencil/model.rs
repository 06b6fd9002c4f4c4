//! [`StencilModel`]: a translation-invariant pose-grid task given by one stencil of
//! [`StencilStep`]s per (heading cell, action), and its [`Model`] view.

use super::kinds::StateKinds;
use crate::MdpError;
use crate::model::{CellKind, MAX_ACTIONS, Model, Successor};
use rtqmdp_grid::{GridSpace, StateSpace};

/// One entry of a pose stencil: the destination's x-y cell offset and heading cell, with its
/// probability.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StencilStep {
    /// Offset in x cells.
    pub dix: i32,
    /// Offset in y cells.
    pub diy: i32,
    /// Destination heading cell (absolute index).
    pub itheta: u32,
    /// Probability.
    pub p: f32,
}

/// What a transition that lands out of the domain (off the grid, or on a cell out of the
/// domain) does: its reward is always [`StencilModel::out_reward`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Collision {
    /// The episode ends there with [`StencilModel::out_value`](Model::out_of_domain_value)
    /// (the paper's tasks: Table 1's cost (4), the return task's −250).
    #[default]
    Terminal,
    /// The robot stays in the state it left (heading included) and the episode goes on: the
    /// landing's value is that state's own value (a bump on a map; the navigation task, see
    /// `docs/world.md`, "What a collision costs on a map").
    Stay,
}

/// A translation-invariant MDP over a 3-axis pose grid (x, y, heading, heading fastest).
///
/// It is a [`Model`] itself (successors visited with bounds checks, for checking and export);
/// [`StencilBackup`] is its fast Bellman operator.
#[derive(Debug, Clone)]
pub struct StencilModel {
    pub(super) space: StateSpace,
    pub(super) dims: [usize; 3],
    pub(super) n_actions: usize,
    /// `stencils[it * m + a]`.
    pub(super) stencils: Vec<Vec<StencilStep>>,
    pub(super) kinds: StateKinds,
    pub(super) landing_reward: Vec<f32>,
    pub(super) out_reward: f32,
    pub(super) discount: f64,
    pub(super) out_value: f32,
    pub(super) collision: Collision,
}

/// The cell counts `[nx, ny, nt]` of a 3-axis grid.
fn dims_of(grid: &GridSpace) -> Result<[usize; 3], MdpError> {
    let shape = grid.shape();
    match shape.as_slice() {
        &[nx, ny, nt] => Ok([nx, ny, nt]),
        _ => Err(MdpError::BadParameter {
            field: "grid",
            expected: "a grid of three axes (x, y, heading)",
            got: format!("{} axes", shape.len()),
        }),
    }
}

impl StencilModel {
    /// A stencil model over `grid` (three axes: x, y, heading) with `n_actions` actions;
    /// `stencils[it * n_actions + a]` is the stencil of action `a` from heading cell `it`,
    /// `kinds` the kind of every state (a `Vec<CellKind>` or a [`StateKinds`] built state by
    /// state, which a large map needs: 1.1 bits per state), `landing_reward[ix * ny + iy]` the reward of a
    /// transition landing in x-y cell `(ix, iy)`, `out_reward` that of one landing out of the
    /// domain, `out_value` the value of being out of the domain.
    ///
    /// Checks the sizes, the discount, that every stencil's probabilities lie in \[0, 1\] and sum
    /// to 1 within 1e-4, that heading targets exist, and that rewards and terminal values are
    /// finite.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        grid: GridSpace,
        n_actions: usize,
        stencils: Vec<Vec<StencilStep>>,
        kinds: impl Into<StateKinds>,
        landing_reward: Vec<f32>,
        out_reward: f32,
        discount: f64,
        out_value: f32,
    ) -> Result<Self, MdpError> {
        let kinds = kinds.into();
        let dims = dims_of(&grid)?;
        let [nx, ny, nt] = dims;
        let bad = |field, expected, got: String| MdpError::BadParameter {
            field,
            expected,
            got,
        };
        if n_actions == 0 || n_actions > MAX_ACTIONS {
            return Err(MdpError::ActionCount {
                max: MAX_ACTIONS,
                got: n_actions,
            });
        }
        if !(discount > 0.0 && discount <= 1.0) {
            return Err(bad("discount", "a number in (0, 1]", discount.to_string()));
        }
        if stencils.len() != nt * n_actions {
            return Err(bad(
                "stencils",
                "one stencil per (heading cell, action)",
                stencils.len().to_string(),
            ));
        }
        if kinds.len() != nx * ny * nt {
            return Err(bad("kinds", "one kind per state", kinds.len().to_string()));
        }
        if landing_reward.len() != nx * ny {
            return Err(bad(
                "landing_reward",
                "one reward per x-y cell",
                landing_reward.len().to_string(),
            ));
        }
        if !out_reward.is_finite() || !out_value.is_finite() {
            return Err(bad(
                "out_reward",
                "finite out-of-domain reward and value",
                format!("{out_reward}, {out_value}"),
            ));
        }
        if let Some(r) = landing_reward.iter().find(|r| !r.is_finite()) {
            return Err(bad("landing_reward", "finite rewards", r.to_string()));
        }
        for &(i, v) in kinds.finals() {
            if !v.is_finite() {
                return Err(MdpError::BadModel {
                    state: kinds.dense(i),
                    action: 0,
                    what: format!("final value {v} is not finite"),
                });
            }
        }
        for (k, st) in stencils.iter().enumerate() {
            let what = if st.iter().any(|e| e.itheta as usize >= nt) {
                Some("a heading target is not a heading cell".to_string())
            } else if st.iter().any(|e| !(0.0..=1.0).contains(&e.p)) {
                Some("a probability is outside [0, 1]".to_string())
            } else {
                let total: f64 = st.iter().map(|e| e.p as f64).sum();
                ((total - 1.0).abs() > 1e-4).then(|| format!("probabilities sum to {total}, not 1"))
            };
            if let Some(what) = what {
                return Err(MdpError::BadModel {
                    state: k / n_actions,
                    action: k % n_actions,
                    what: format!("stencil of heading cell {}: {what}", k / n_actions),
                });
            }
        }
        Ok(Self {
            space: StateSpace::single(grid),
            dims,
            n_actions,
            stencils,
            kinds,
            landing_reward,
            out_reward,
            discount,
            out_value,
            collision: Collision::Terminal,
        })
    }

    /// This model with `collision` as what a landing out of the domain does
    /// ([`Collision::Terminal`] unless set).
    pub fn with_collision(mut self, collision: Collision) -> Self {
        self.collision = collision;
        self
    }

    /// What a landing out of the domain does.
    pub fn collision(&self) -> Collision {
        self.collision
    }

    /// Classifies as out of the domain every regular state from which no final state can be
    /// reached under any policy, and returns how many there were: a backward search from the
    /// final states through every stencil entry of positive probability (a state is kept when
    /// some action lands, with positive probability, in a kept or final state). A landing out
    /// of the domain never helps: with [`Collision::Stay`] it returns to the state itself.
    ///
    /// With [`Collision::Stay`] and discount 1 this is what makes value iteration converge:
    /// from every remaining regular state, the policy that always takes a step of positive
    /// probability towards a final state reaches one with probability 1, and every other
    /// policy that never reaches one costs forever (a stochastic shortest-path problem in the
    /// sense of Bertsekas and Tsitsiklis, 1991).
    pub fn block_unreachable(&mut self) -> u64 {
        let [nx, ny, nt] = self.dims;
        let m = self.n_actions;
        // Per destination heading: the (source heading, dix, diy) of every entry of positive
        // probability, without repeats.
        let mut preds: Vec<Vec<(u32, i32, i32)>> = vec![Vec::new(); nt];
        for it in 0..nt {
            for a in 0..m {
                for e in &self.stencils[it * m + a] {
                    if e.p > 0.0 {
                        preds[e.itheta as usize].push((it as u32, e.dix, e.diy));
                    }
                }
            }
        }
        for p in &mut preds {
            p.sort_unstable();
            p.dedup();
        }
        // a bit per state: reached (can reach a final state)
        let n = self.kinds.len();
        let mut reached = vec![0u64; n.div_ceil(64)];
        let is = |r: &[u64], s: usize| r[s / 64] >> (s % 64) & 1 == 1;
        let mut stack: Vec<usize> = Vec::new();
        for &(i, _) in self.kinds.finals() {
            let s = self.kinds.dense(i);
            reached[s / 64] |= 1 << (s % 64);
            stack.push(s);
        }
        while let Some(q) = stack.pop() {
            let (jx, jy, jt) = ((q / (ny * nt)) as i64, ((q / nt) % ny) as i64, q % nt);
            for &(it, dix, diy) in &preds[jt] {
                let (ix, iy) = (jx - dix as i64, jy - diy as i64);
                if ix < 0 || iy < 0 || ix >= nx as i64 || iy >= ny as i64 {
                    continue;
                }
                let s = (ix as usize * ny + iy as usize) * nt + it as usize;
                // finals are all reached already: in the domain and not reached is regular
                if !is(&reached, s) && self.kinds.is_in_domain(s) {
                    reached[s / 64] |= 1 << (s % 64);
                    stack.push(s);
                }
            }
        }
        let blocked = (0..n)
            .filter(|&s| self.kinds.is_in_domain(s) && !is(&reached, s))
            .count() as u64;
        if blocked > 0 {
            let mut b = super::StateKindsBuilder::with_capacity(n);
            for s in 0..n {
                b.push(if is(&reached, s) {
                    self.kinds.kind(s)
                } else {
                    CellKind::OutOfDomain
                });
            }
            self.kinds = b.finish();
        }
        blocked
    }

    /// The probability that action `a` from state `s` lands out of the domain (a collision).
    pub fn collision_probability(&self, s: usize, a: usize) -> f64 {
        let nt = self.dims[2];
        self.stencil(s % nt, a)
            .iter()
            .filter(|e| self.target(s, e).is_none())
            .map(|e| e.p as f64)
            .sum()
    }

    /// `[nx, ny, nt]`.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The stencil of action `a` from heading cell `it`.
    pub fn stencil(&self, it: usize, a: usize) -> &[StencilStep] {
        &self.stencils[it * self.n_actions + a]
    }

    /// The kinds of the states.
    pub fn kinds(&self) -> &StateKinds {
        &self.kinds
    }

    /// Reward of a transition landing out of the domain.
    pub fn out_reward(&self) -> f32 {
        self.out_reward
    }

    /// Reward of a transition landing in x-y cell `(ix, iy)`.
    pub fn landing_reward(&self, ix: usize, iy: usize) -> f32 {
        self.landing_reward[ix * self.dims[1] + iy]
    }

    /// The landing state of entry `e` from state `s`, or `None` when it is out of the domain.
    #[inline]
    pub(super) fn target(&self, s: usize, e: &StencilStep) -> Option<usize> {
        let [nx, ny, nt] = self.dims;
        let (ix, iy) = ((s / (ny * nt)) as i64, ((s / nt) % ny) as i64);
        let (jx, jy) = (ix + e.dix as i64, iy + e.diy as i64);
        if jx < 0 || jy < 0 || jx >= nx as i64 || jy >= ny as i64 {
            return None;
        }
        let q = (jx as usize * ny + jy as usize) * nt + e.itheta as usize;
        self.kinds.is_in_domain(q).then_some(q)
    }
}

impl Model for StencilModel {
    fn space(&self) -> &StateSpace {
        &self.space
    }
    fn n_actions(&self) -> usize {
        self.n_actions
    }
    fn discount(&self) -> f64 {
        self.discount
    }
    fn cell_kind(&self, s: usize) -> CellKind {
        self.kinds.kind(s)
    }
    fn out_of_domain_value(&self) -> f32 {
        self.out_value
    }
    fn successors(&self, s: usize, a: usize, visit: &mut dyn FnMut(Successor, f32, f32)) {
        let [_, ny, nt] = self.dims;
        for e in self.stencil(s % nt, a) {
            match self.target(s, e) {
                Some(q) => visit(
                    Successor::State(q),
                    e.p,
                    self.landing_reward[q / (ny * nt) * ny + (q / nt) % ny],
                ),
                None => match self.collision {
                    Collision::Terminal => visit(Successor::OutOfDomain, e.p, self.out_reward),
                    Collision::Stay => visit(Successor::State(s), e.p, self.out_reward),
                },
            }
        }
    }
}
