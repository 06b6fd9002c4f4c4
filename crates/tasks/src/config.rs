//! Typed, validated configurations of the tasks (TOML), with the paper's and the spec's
//! defaults. Lengths in mm, angles in degrees.

use crate::error::{TaskError, invalid};
use rtqmdp_grid::Axis;
use rtqmdp_world::WorldConfig;
use serde::{Deserialize, Serialize};

/// One grid axis in a configuration: the domain `[lo, hi)` and the cell width.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisConfig {
    /// Lower end of the domain (inclusive).
    pub lo: f64,
    /// Upper end of the domain (exclusive).
    pub hi: f64,
    /// Cell width.
    pub width: f64,
}

impl AxisConfig {
    /// A checked [`Axis`] named `name`; `field` is the config path for errors.
    pub fn to_axis(&self, name: &str, field: &str, periodic: bool) -> Result<Axis, TaskError> {
        for (k, v) in [("lo", self.lo), ("hi", self.hi), ("width", self.width)] {
            if !v.is_finite() {
                return Err(invalid(format!("{field}.{k}"), "a finite number", v));
            }
        }
        if self.width <= 0.0 {
            return Err(invalid(
                format!("{field}.width"),
                "a positive cell width",
                self.width,
            ));
        }
        if self.hi <= self.lo {
            return Err(invalid(
                format!("{field}.hi"),
                format!("a number greater than lo = {}", self.lo),
                self.hi,
            ));
        }
        // Cells narrower than this are below the resolution of f64 at the axis' magnitude:
        // their edges round together and a cell can be empty.
        let min_width = MIN_RELATIVE_WIDTH * self.lo.abs().max(self.hi.abs());
        if self.width < min_width {
            return Err(invalid(
                format!("{field}.width"),
                format!(
                    "a width of at least 1e-12 × max(|lo|, |hi|) = {min_width:e} (narrower cells are below f64 resolution)"
                ),
                self.width,
            ));
        }
        Axis::new(name, self.lo, self.hi, self.width, periodic).map_err(|e| match e {
            rtqmdp_grid::GridError::TooLarge(_) => invalid(
                format!("{field}.width"),
                format!("a width giving at most {} cells (the grid is too large for 32-bit state indices)", u32::MAX),
                self.width,
            ),
            _ => invalid(format!("{field}.width"), format!("a width dividing hi - lo = {} into whole cells", self.hi - self.lo), self.width),
        })
    }
}

/// Smallest cell width relative to the largest magnitude of an axis' domain (about 4,500 ulp).
const MIN_RELATIVE_WIDTH: f64 = 1e-12;

fn ax(lo: f64, hi: f64, width: f64) -> AxisConfig {
    AxisConfig { lo, hi, width }
}

/// How P^a_{ss'} and R^a_{ss'} are estimated: Monte Carlo samples per cell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransitionConfig {
    /// Samples per (heading cell, action) for the pose stencil, spread uniformly over the cell.
    pub pose_samples: usize,
    /// Samples per (ball cell, action) for the ball transition, uniform over the (r, φ) cell.
    pub ball_samples: usize,
    /// Seed of the sampling; every stencil has its own stream derived from it.
    pub seed: u64,
}

impl Default for TransitionConfig {
    fn default() -> Self {
        Self {
            pose_samples: 20_000,
            ball_samples: 4_000,
            seed: 2003,
        }
    }
}

impl TransitionConfig {
    pub(crate) fn check(&self, field: &str) -> Result<(), TaskError> {
        if self.pose_samples == 0 {
            return Err(invalid(format!("{field}.pose_samples"), "at least 1", 0));
        }
        if self.ball_samples == 0 {
            return Err(invalid(format!("{field}.ball_samples"), "at least 1", 0));
        }
        Ok(())
    }
}

/// Table 1(a): the keeper's grid. θ is periodic.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KeeperGridConfig {
    /// Robot x in the field frame \[mm\].
    pub x: AxisConfig,
    /// Robot y \[mm\].
    pub y: AxisConfig,
    /// Robot heading θ \[deg\]; must span 360°.
    pub theta: AxisConfig,
    /// Ball distance r in the robot frame \[mm\]; `[lo, hi)` is where the ball is visible.
    pub r: AxisConfig,
    /// Ball bearing φ in the robot frame \[deg\].
    pub phi: AxisConfig,
}

impl Default for KeeperGridConfig {
    fn default() -> Self {
        Self {
            x: ax(1000.0, 2400.0, 100.0),
            y: ax(-1350.0, 1350.0, 100.0),
            theta: ax(-180.0, 180.0, 20.0),
            r: ax(120.0, 2020.0, 100.0),
            phi: ax(-92.0, 92.0, 8.0),
        }
    }
}

/// Table 1(b): rewards (costs are negative).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KeeperRewards {
    /// (1) every action.
    pub step: f64,
    /// (2) the ball was in sight in s and is not in s'.
    pub ball_lost: f64,
    /// (3) s' has the ball out of sight while the goal bearing exceeds
    /// `unseen_goal_bearing` and x < `unseen_x_below`.
    pub ball_unseen_off_goal: f64,
    /// Threshold of |φ_G| for (3) \[deg\].
    pub unseen_goal_bearing: f64,
    /// Threshold of x for (3) \[mm\].
    pub unseen_x_below: f64,
    /// (4) s' is out of the domain (walls, careless ball contact, leaving the grid).
    pub out_of_domain: f64,
}

impl Default for KeeperRewards {
    fn default() -> Self {
        Self {
            step: -1.0,
            ball_lost: -5.0,
            ball_unseen_off_goal: -5.0,
            unseen_goal_bearing: 30.0,
            unseen_x_below: 2100.0,
            out_of_domain: -250.0,
        }
    }
}

/// Final state (i), wait in the goal: ball invisible, |x − x| < half_x, |y| < half_y,
/// |θ| > min_abs_theta.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WaitInGoal {
    /// Final value.
    pub value: f64,
    /// Centre x \[mm\].
    pub x: f64,
    /// Half-extent in x \[mm\].
    pub half_x: f64,
    /// Half-extent in y about 0 \[mm\].
    pub half_y: f64,
    /// |θ| must exceed this \[deg\].
    pub min_abs_theta: f64,
}

/// Final state (ii), close the goal post: x_min < x < x_max, |θ| > min_abs_theta and
/// { |φ| < max_abs_phi or (φ < 0 and y > y_offset) or (φ > 0 and y < −y_offset) }.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClosePost {
    /// Final value.
    pub value: f64,
    /// x must exceed this \[mm\].
    pub x_min: f64,
    /// x must stay below this \[mm\].
    pub x_max: f64,
    /// |θ| must exceed this \[deg\].
    pub min_abs_theta: f64,
    /// Ball bearing limit of the central case \[deg\].
    pub max_abs_phi: f64,
    /// |y| beyond which the robot covers the post on the ball's side \[mm\].
    pub y_offset: f64,
}

/// Final state (iii), secure the ball: |φ| < max_abs_phi, r < max_r and
/// { |θ| > min_abs_theta or |φ_G| > min_abs_goal_bearing }.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SecureBall {
    /// Final value.
    pub value: f64,
    /// Ball bearing limit \[deg\].
    pub max_abs_phi: f64,
    /// Ball distance limit \[mm\].
    pub max_r: f64,
    /// |θ| must exceed this (facing the opponent's half) \[deg\] ...
    pub min_abs_theta: f64,
    /// ... or the own goal must lie behind the robot by more than this \[deg\].
    pub min_abs_goal_bearing: f64,
}

/// Table 1(c): the three kinds of final state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KeeperFinals {
    /// (i) wait in the goal.
    pub wait_in_goal: WaitInGoal,
    /// (ii) close the goal post.
    pub close_post: ClosePost,
    /// (iii) secure the ball.
    pub secure_ball: SecureBall,
}

impl Default for WaitInGoal {
    fn default() -> Self {
        KeeperFinals::default().wait_in_goal
    }
}

impl Default for ClosePost {
    fn default() -> Self {
        KeeperFinals::default().close_post
    }
}

impl Default for SecureBall {
    fn default() -> Self {
        KeeperFinals::default().secure_ball
    }
}

impl Default for KeeperFinals {
    fn default() -> Self {
        Self {
            wait_in_goal: WaitInGoal {
                value: -15.0,
                x: 2200.0,
                half_x: 100.0,
                half_y: 100.0,
                min_abs_theta: 150.0,
            },
            close_post: ClosePost {
                value: -10.0,
                x_min: 2100.0,
                x_max: 2200.0,
                min_abs_theta: 150.0,
                max_abs_phi: 12.0,
                y_offset: 50.0,
            },
            secure_ball: SecureBall {
                value: 0.0,
                max_abs_phi: 45.0,
                max_r: 200.0,
                min_abs_theta: 135.0,
                min_abs_goal_bearing: 135.0,
            },
        }
    }
}

/// The whole keeper task (paper §4, Table 1, in the world of `docs/world.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KeeperConfig {
    /// Discount γ in (0, 1]; the paper uses 1.
    #[serde(default = "one")]
    pub discount: f64,
    /// Table 1(a).
    #[serde(default)]
    pub grid: KeeperGridConfig,
    /// Table 1(b).
    #[serde(default)]
    pub rewards: KeeperRewards,
    /// Table 1(c).
    #[serde(default)]
    pub finals: KeeperFinals,
    /// Monte Carlo estimation of P and R.
    #[serde(default)]
    pub transitions: TransitionConfig,
    /// The world: field, actions, motion noise, camera, filter.
    #[serde(default)]
    pub world: WorldConfig,
}

fn one() -> f64 {
    1.0
}

impl Default for KeeperConfig {
    fn default() -> Self {
        Self {
            discount: 1.0,
            grid: KeeperGridConfig::default(),
            rewards: KeeperRewards::default(),
            finals: KeeperFinals::default(),
            transitions: TransitionConfig::default(),
            world: WorldConfig::default(),
        }
    }
}

/// The return-to-goal task grid (paper §3.4): the whole field, pose only.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReturnGridConfig {
    /// Robot x \[mm\].
    pub x: AxisConfig,
    /// Robot y \[mm\].
    pub y: AxisConfig,
    /// Robot heading θ \[deg\], periodic, spanning 360°.
    pub theta: AxisConfig,
}

impl Default for ReturnGridConfig {
    fn default() -> Self {
        Self {
            x: ax(-2100.0, 2400.0, 100.0),
            y: ax(-1350.0, 1350.0, 100.0),
            theta: ax(-180.0, 180.0, 20.0),
        }
    }
}

/// The return-to-goal task: reach x > `final_x_above` (inside the goal mouth) from anywhere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReturnConfig {
    /// Discount γ in (0, 1].
    #[serde(default = "one")]
    pub discount: f64,
    /// The grid.
    #[serde(default)]
    pub grid: ReturnGridConfig,
    /// A free cell whose centre has x above this is final \[mm\].
    pub final_x_above: f64,
    /// Value of the final cells.
    pub final_value: f64,
    /// Reward of every action.
    pub step: f64,
    /// Reward of leaving free space.
    pub out_of_domain: f64,
    /// Monte Carlo estimation of P.
    #[serde(default)]
    pub transitions: TransitionConfig,
    /// The world.
    #[serde(default)]
    pub world: WorldConfig,
}

impl Default for ReturnConfig {
    fn default() -> Self {
        Self {
            discount: 1.0,
            grid: ReturnGridConfig::default(),
            final_x_above: 2100.0,
            final_value: 0.0,
            step: -1.0,
            out_of_domain: -250.0,
            transitions: TransitionConfig::default(),
            world: WorldConfig::default(),
        }
    }
}

pub(crate) fn check_finite(field: &str, v: f64) -> Result<f64, TaskError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(field, "a finite number", v))
    }
}

/// Largest magnitude of a reward or final value: V\* is stored as f32, whose resolution at
/// 10⁶ is 0.06 — beyond it a step cost of 1 would be lost in rounding.
pub const MAX_REWARD_MAGNITUDE: f64 = 1e6;

/// A reward or final value: finite, with magnitude at most [`MAX_REWARD_MAGNITUDE`].
pub(crate) fn check_reward(field: &str, v: f64) -> Result<f64, TaskError> {
    if v.is_finite() && v.abs() <= MAX_REWARD_MAGNITUDE {
        Ok(v)
    } else {
        Err(invalid(
            field,
            format!(
                "a finite number in [-{MAX_REWARD_MAGNITUDE:e}, {MAX_REWARD_MAGNITUDE:e}] (V* is stored as f32)"
            ),
            v,
        ))
    }
}

/// A finite number `> 0`.
pub(crate) fn check_positive(field: &str, v: f64) -> Result<f64, TaskError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(field, "a finite number > 0", v))
    }
}

/// An angle threshold in degrees within `[0, 180]`.
pub(crate) fn check_angle(field: &str, v: f64) -> Result<f64, TaskError> {
    if (0.0..=180.0).contains(&v) {
        Ok(v)
    } else {
        Err(invalid(field, "an angle in [0, 180] degrees", v))
    }
}

/// The conditions under which value iteration has a meaningful fixed point.
///
/// With γ = 1 (the paper's setting) the recurring `step` reward must be < 0 and every other
/// per-transition reward ≤ 0: then every cycle costs, a policy that never finishes is worth
/// −∞ and value iteration converges to the values of reaching a final state. Every final value
/// must lie above the out-of-domain value, or leaving the domain would be worth at least as much
/// as the final state and the task would be solved by walking into a wall.
pub(crate) fn check_reward_structure(
    discount: f64,
    step: (&str, f64),
    others: &[(&str, f64)],
    finals: &[(&str, f64)],
    out_of_domain: (&str, f64),
) -> Result<(), TaskError> {
    if discount == 1.0 {
        if step.1 >= 0.0 {
            return Err(invalid(
                step.0,
                "a negative reward when discount = 1 (otherwise a policy that never finishes costs nothing and value iteration does not converge)",
                step.1,
            ));
        }
        for &(k, v) in others {
            if v > 0.0 {
                return Err(invalid(
                    k,
                    "a reward <= 0 when discount = 1 (a positive reward could be collected forever in a cycle)",
                    v,
                ));
            }
        }
    }
    for &(k, v) in finals {
        if v <= out_of_domain.1 {
            return Err(invalid(
                k,
                format!(
                    "a final value above {} = {} (otherwise leaving the domain is worth at least as much as finishing)",
                    out_of_domain.0, out_of_domain.1
                ),
                v,
            ));
        }
    }
    Ok(())
}

pub(crate) fn check_discount(v: f64) -> Result<f64, TaskError> {
    if v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        Err(invalid("discount", "a number in (0, 1]", v))
    }
}

pub(crate) fn check_theta(axis: &AxisConfig, field: &str) -> Result<(), TaskError> {
    if (axis.hi - axis.lo - 360.0).abs() > 1e-9 {
        return Err(invalid(
            format!("{field}.hi"),
            "a periodic heading axis spanning exactly 360 degrees",
            axis.hi - axis.lo,
        ));
    }
    Ok(())
}

/// Longest excerpt of the input an error message quotes.
pub const MAX_EXCERPT_CHARS: usize = 200;

/// Parses a TOML configuration, naming `source_name` (a file) and the offending key in errors.
/// The message quotes at most [`MAX_EXCERPT_CHARS`] characters of the input around the error,
/// however long its line.
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    text: &str,
    source_name: &str,
) -> Result<T, TaskError> {
    toml::from_str(text).map_err(|e| TaskError::Parse {
        source_name: source_name.to_string(),
        message: short_toml_error(&e, text),
    })
}

/// The parser's message with its quote of the input cut to an excerpt around the error.
fn short_toml_error(e: &toml::de::Error, text: &str) -> String {
    let full = e.to_string();
    if full.lines().all(|l| l.chars().count() <= MAX_EXCERPT_CHARS) {
        return full;
    }
    let Some(span) = e.span() else {
        return e.message().chars().take(MAX_EXCERPT_CHARS).collect();
    };
    let at = span.start.min(text.len());
    let line = text[..at].matches('\n').count() + 1;
    let line_start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    let column = text[line_start..at].chars().count() + 1;
    let half = MAX_EXCERPT_CHARS / 2;
    let before: String = {
        let mut v: Vec<char> = text[line_start..at].chars().rev().take(half).collect();
        v.reverse();
        v.into_iter().collect()
    };
    let after: String = text[at..]
        .chars()
        .take_while(|&c| c != '\n')
        .take(half)
        .collect();
    let message: String = e.message().chars().take(MAX_EXCERPT_CHARS).collect();
    format!("TOML parse error at line {line}, column {column}: {message} (near `{before}{after}`)")
}

/// The number of states of a grid with these axes, or the error of the first bad axis.
fn grid_states(axes: &[(&AxisConfig, &str, bool)]) -> Result<u64, TaskError> {
    let mut n = 1u64;
    for &(a, field, periodic) in axes {
        let count = a.to_axis(field, field, periodic)?.count as u64;
        n = n.saturating_mul(count);
    }
    Ok(n)
}

impl KeeperConfig {
    /// The number of states of the keeper's grid (ball-visible plus pose-only cells), checking
    /// the axes; for a memory estimate before anything is allocated.
    pub fn state_count(&self) -> Result<u64, TaskError> {
        let g = &self.grid;
        let pose = grid_states(&[
            (&g.x, "grid.x", false),
            (&g.y, "grid.y", false),
            (&g.theta, "grid.theta", true),
        ])?;
        let ball = grid_states(&[(&g.r, "grid.r", false), (&g.phi, "grid.phi", false)])?;
        Ok(pose.saturating_mul(ball).saturating_add(pose))
    }
}

impl ReturnConfig {
    /// The number of states of the grid, checking the axes; for a memory estimate before
    /// anything is allocated.
    pub fn state_count(&self) -> Result<u64, TaskError> {
        let g = &self.grid;
        grid_states(&[
            (&g.x, "grid.x", false),
            (&g.y, "grid.y", false),
            (&g.theta, "grid.theta", true),
        ])
    }
}

/// Bytes per state a solve needs at its peak, an upper estimate: the cell kinds (8), the
/// solver's terminal values and kinds (5), the values and their double buffer (8), the
/// policy codes (1), the checkpoint copy and its file buffer (8), rounded up for the
/// exports.
pub const BYTES_PER_STATE: u64 = 32;

/// A stable hash of the parts of a configuration that change the MDP, as 16 hex digits.
pub(crate) fn config_hash<T: Serialize>(task: &str, parts: &T) -> String {
    let json = serde_json::to_vec(&(task, parts)).expect("configurations serialise");
    format!("{:016x}", rtqmdp_world::fnv1a64(&json))
}
