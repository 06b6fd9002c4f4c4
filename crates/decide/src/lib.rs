//! Decision making under uncertainty of state estimation: policies over particle beliefs.
//!
//! The online half of the real-time Q_MDP method (paper §3; POMDPs.jl's `action(policy, b)`):
//! given the particles of a pose filter (and the task's own observation, such as the keeper's
//! ball estimate), choose a walking action or standing still from a solved MDP's V\* and π\*.
//! This crate knows no concrete task: the paper's tasks implement [`ParticleTask`] in
//! `rtqmdp-tasks` (`rtqmdp_tasks::particle`).
//!
//! * [`ParticleTask`] — what a task must offer: classify a particle ([`ParticleClass`]: out of
//!   the domain, final, regular with its cell) and draw a continuous successor with its reward
//!   and cell ([`Landing`]); its [`Observation`](ParticleTask::Observation) is what a belief
//!   carries besides the poses.
//! * [`ValueTable`] — the task-free view of V\*, π\* and γ the successor kernels read;
//!   [`Solved`] — a task with its value table (from a verified policy file read into memory:
//!   [`open_policy`]).
//! * [`BeliefPolicy`] — the interface: `decide(&mut self, &Belief) -> Decision` (choice, value
//!   of every option considered, votes g, elapsed time), no allocation per call.
//! * [`RealTimeQmdp`] — eqs. 4 and 5: voting, then Q from one successor per particle and
//!   candidate; [`Candidates`] top-c or every voted option; an anytime mode with a deadline
//!   ([`RealTimeQmdp::decide_within`]).
//! * [`ExactQmdp`] — eq. 1 on the particle histogram with the discrete P and R.
//! * [`MeanPosePolicy`] — the §3.4 baselines impl 1 and impl 2 ([`StopRule`]).
//! * [`Methods`] — **the one registry of decision methods** ([`Method`] names one,
//!   [`DecisionMethod`] is what a new one implements).
//! * [`FastPoseGrid`] — locating successors on an (x, y, θ) grid fast, for tasks' kernels.
//!
//! # Final states at decision time
//!
//! As `docs/world.md` fixes: a final particle contributes its final value to standing still
//! and `R + γV*(s')` to each walking action; any other particle contributes `step + γV*(s)`
//! to standing still; a final particle votes for standing still; an out-of-domain particle
//! contributes the out-of-domain reward (−250) to every option and votes for nothing.
//!
//! # Choices where the spec is silent
//!
//! * **Particle classes** come from the continuous state first (the task's own final and
//!   domain tests), then from its cell: a regular particle in a cell the discrete model treats
//!   as final (π\* = 254) or out of the domain (a pose cell whose centre is not free) takes the
//!   cell's kind, as the keeper's rollouts do.
//! * **Successor values** follow the discrete model's reward convention, evaluated on the
//!   successor's *cell*: a pose cell that is not free at its centre is out of the domain;
//!   reward (3) is judged at the cell centre; `R + γV*(cell)` (γ = 1 by default).
//! * **Common random numbers**: a particle's six motion-noise draws are shared by all
//!   candidates (each candidate still gets one successor drawn from its own p^a).
//! * **Standing still** is always a candidate by default (its value costs N additions, no
//!   sampling); [`StandStillRule::Voted`] keeps it only when voted for (a final particle votes
//!   for it), as a literal reading of the paper. Exact Q_MDP always evaluates all m actions and
//!   standing still.
//! * **Ties** go to standing still, then to the lowest action index. With no candidate at all
//!   (every particle out of the domain) the decision is to stand still.
//! * **Weights** need not be normalised; non-finite or negative weights count as 0.
//! * **The successor loop** runs per candidate over the walking particles in the task's own
//!   batch form ([`ParticleTask::batch_values`]), which must give every successor value bit
//!   for bit as [`ParticleTask::successor`] does (the keeper's kernels and their choices are
//!   described in `rtqmdp_tasks::particle`).
//! * **Noise draws**: one stream per decision, `rng_from_seed(seed, k)` for decision k, six
//!   standard normals per usable particle in particle order, drawn while voting (so they do not
//!   depend on the candidates or on the anytime order).
//!
//! # Decide from my own particles
//!
//! A robot with its own localisation (AMCL, emcl2, its own filter) hands its particles over
//! in the library's units — millimetres and radians, field frame — with one weight each:
//!
//! ```
//! use rtqmdp_decide::{Belief, Choice, RealTimeQmdp, RtConfig, Solved};
//! use rtqmdp_tasks::{ReturnConfig, ReturnTask};
//! use rtqmdp_world::Pose;
//! # use rtqmdp_mdp::{ExplicitBackup, ValueIteration};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let quick = "[transitions]\npose_samples = 2000\n";
//! # let config: ReturnConfig = rtqmdp_tasks::parse_toml(quick, "example")?;
//! # let full = ReturnTask::new(config.clone())?;
//! # let solution = ValueIteration::default().tolerance(0.01).run(&ExplicitBackup::new(&full)?, None, &mut [])?;
//! # let (values, policy) = (solution.values, solution.policy);
//! // The task for decisions: its grid, cell kinds and rewards, no sampled transition tables.
//! let task = ReturnTask::for_decisions(config)?;
//! // V* and π*: from a solve folder, `open_policy(&task, dir)?` maps them and
//! // `Solved::from_file(&task, &file)?` checks them against the task; here they were just solved.
//! let solved = Solved::new(&task, &values, &policy)?;
//! let mut decider = RealTimeQmdp::new(solved, RtConfig { seed: 7, ..RtConfig::default() })?;
//!
//! // The filter's particles in metres and radians (ROS), converted to mm and radians.
//! let cloud = [(-1.00, 0.50, 0.10), (-1.02, 0.48, 0.12), (-0.98, 0.52, 0.08)];
//! let particles: Vec<Pose> = cloud
//!     .iter()
//!     .map(|&(x, y, theta)| Pose::new(x * 1000.0, y * 1000.0, theta))
//!     .collect();
//! let weights = [0.5, 0.3, 0.2];
//! let d = decider.decide(&Belief::poses(&particles, &weights))?;
//! match d.choice {
//!     Choice::Walk(a) => println!("walk {} (Q = {:.1})", task.world().actions.get(a).name, d.value),
//!     Choice::StandStill => println!("stand still (Q = {:.1})", d.value),
//! }
//! assert!(d.value.is_finite() && d.options.iter().any(|o| o.choice == d.choice));
//! # Ok(())
//! # }
//! ```
//!
//! (`rtqmdp_serve::DecisionPolicy` does the same for a solve folder of any task, with the
//! units of the request, and is what `rtqmdp decide` and the Python package call.)

pub mod baseline;
pub mod belief;
pub mod decision;
mod error;
pub mod exact;
pub mod methods;
mod normals;
pub mod pose_grid;
pub mod realtime;
pub mod solved;
pub mod task;
pub mod values;

pub use baseline::{MeanPosePolicy, StopRule};
pub use belief::Belief;
pub use decision::{BeliefPolicy, Choice, Decision, OptionValue, OwnedDecision};
pub use error::DecideError;
pub use exact::ExactQmdp;
pub use methods::{
    BoxedPolicy, DecisionMethod, Method, MethodEntry, MethodOptions, Methods, builtin_entries,
    entry,
};
pub use pose_grid::{FastAxis, FastPoseGrid};
pub use realtime::{Candidates, RealTimeQmdp, RtConfig, StandStillRule};
pub use solved::{POLICY_FILE, Solved, open_policy};
pub use task::{
    Landing, MotionFactors, ParticleBatch, ParticleClass, ParticleTask, PrepBatch, realise_motion,
};
pub use values::ValueTable;
