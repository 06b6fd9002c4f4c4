//! A solve folder opened for decisions, whatever its task.

use crate::error::{ServeError, bad};
use crate::registry::{self, ServedTask, TaskEntry};
use crate::request::{Query, Reply, ReplyOption, RobotBall, STAND, finite};
use rtqmdp_decide::{
    Belief, BoxedPolicy, Choice, Decision, Method, MethodEntry, MethodOptions, Methods,
    ParticleTask, Solved,
};
use rtqmdp_policy::{Manifest, PolicyFile, PolicyHeader, SolveFolder};
use rtqmdp_world::Pose;
use std::mem::ManuallyDrop;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The key of the policy header's `solve` object under which `rtqmdp solve` records the
/// task's configuration as TOML (so that a folder opens with the configuration it was solved
/// with).
pub const CONFIG_KEY: &str = "config_toml";

/// The default seed of the decisions' random streams.
pub const DEFAULT_SEED: u64 = 0;

/// How to open a folder ([`DecisionPolicy::open_with`]).
#[derive(Debug, Clone, Default)]
pub struct OpenOptions {
    /// The task's configuration as TOML, overriding the one the folder records (a folder
    /// written before configurations were recorded was solved with the defaults, or needs
    /// this).
    pub config_toml: Option<String>,
    /// The seed of the random streams ([`DEFAULT_SEED`] by default).
    pub seed: u64,
    /// The decision method, a name of the registry ([`rtqmdp_decide::Methods::builtin`]):
    /// real-time Q_MDP by default ([`Method::RTQMDP`]; `Method::named("exact")?` for exact
    /// Q_MDP, which samples the task's transition tables on its first decision).
    pub method: Method,
}

/// The task-erased decision maker behind a [`DecisionPolicy`].
pub(crate) trait Decider: Send {
    fn decide(
        &mut self,
        poses: &[Pose],
        weights: &[f64],
        ball: Option<RobotBall>,
        seed: u64,
        k: u64,
    ) -> Result<Decision<'_>, ServeError>;
    fn fork(&self) -> Result<Box<dyn Decider>, ServeError>;
    fn file(&self) -> &PolicyFile;
    fn action_names(&self) -> Vec<String>;
    fn shrink_to(&mut self, particles: usize);
    fn capacity(&self) -> usize;
    /// The same task and policy bytes with another decision method (of the registry).
    fn with_method(&self, method: Method) -> Result<Box<dyn Decider>, ServeError>;
    fn method(&self) -> Method;
}

/// A decision method of the registry (real-time Q_MDP by default) on a task and a policy
/// read into memory it owns (shared with its forks).
///
/// `policy` borrows `*task` and `*file`: both live in `Arc`s that this value keeps (so they
/// do not move and outlive the borrow), `policy` is dropped first ([`Drop`]), and neither
/// is ever accessed mutably.
pub(crate) struct Served<T: ServedTask> {
    policy: ManuallyDrop<BoxedPolicy<'static, T>>,
    entry: MethodEntry<T>,
    task: Arc<T>,
    file: Arc<PolicyFile>,
}

impl<T: ServedTask> Drop for Served<T> {
    fn drop(&mut self) {
        // SAFETY: dropped once, here, before the `Arc`s it borrows from.
        unsafe { ManuallyDrop::drop(&mut self.policy) }
    }
}

impl<T: ServedTask> Served<T> {
    fn new(task: Arc<T>, file: Arc<PolicyFile>, entry: MethodEntry<T>) -> Result<Self, ServeError> {
        // SAFETY: see the type's comment: the pointees live as long as `self` and outlive
        // `policy`, and are only read.
        let (t, f): (&'static T, &'static PolicyFile) =
            unsafe { (&*Arc::as_ptr(&task), &*Arc::as_ptr(&file)) };
        let solved = Solved::from_file(t, f)?;
        // the seed is set per decision (`reseed_at`)
        let policy = entry.build(solved, &MethodOptions::default())?;
        Ok(Self {
            policy: ManuallyDrop::new(policy),
            entry,
            task,
            file,
        })
    }

    /// Builds the task for decisions from `config_toml` (or the defaults) and checks that
    /// the policy file was solved for it.
    pub(crate) fn open_boxed(
        file: PolicyFile,
        config_toml: Option<&str>,
        source: &str,
        recorded_in: Option<&Path>,
    ) -> Result<Box<dyn Decider>, ServeError> {
        let config = match config_toml {
            Some(text) => rtqmdp_tasks::parse_toml::<T::Config>(text, source)?,
            None => T::Config::default(),
        };
        let config = match recorded_in {
            Some(dir) => T::resolved_in(config, dir),
            None => config,
        };
        // compared before the task is built: a policy for another configuration is refused
        // before anything of the size of that configuration is allocated
        let wanted = <T as ServedTask>::config_hash_of(&config)?;
        let found = &file.header().config_hash;
        if &wanted != found {
            return Err(ServeError::Folder {
                dir: file.path().to_path_buf(),
                what: format!(
                    "solved for configuration {found}, but the {source} is configuration {wanted}{}",
                    if config_toml.is_none() {
                        " (the folder does not record its configuration: give the one it was solved with)"
                    } else {
                        ""
                    }
                ),
            });
        }
        let task = T::for_decisions(config)?;
        debug_assert_eq!(ParticleTask::config_hash(&task), wanted);
        let entry = Methods::<T>::builtin().entry(Method::RTQMDP)?;
        Ok(Box::new(Self::new(Arc::new(task), Arc::new(file), entry)?))
    }
}

impl<T: ServedTask> Decider for Served<T> {
    fn decide(
        &mut self,
        poses: &[Pose],
        weights: &[f64],
        ball: Option<RobotBall>,
        seed: u64,
        k: u64,
    ) -> Result<Decision<'_>, ServeError> {
        let observation = T::observation(ball)?;
        self.policy.reseed_at(seed, k);
        Ok(self
            .policy
            .decide(&Belief::new(poses, weights, observation))?)
    }

    fn fork(&self) -> Result<Box<dyn Decider>, ServeError> {
        Ok(Box::new(Self::new(
            self.task.clone(),
            self.file.clone(),
            self.entry,
        )?))
    }

    fn with_method(&self, method: Method) -> Result<Box<dyn Decider>, ServeError> {
        let entry = Methods::<T>::builtin().entry(method)?;
        Ok(Box::new(Self::new(
            self.task.clone(),
            self.file.clone(),
            entry,
        )?))
    }

    fn method(&self) -> Method {
        self.entry.method()
    }

    fn file(&self) -> &PolicyFile {
        &self.file
    }

    fn action_names(&self) -> Vec<String> {
        ParticleTask::world(&*self.task)
            .actions
            .iter()
            .map(|a| a.name.clone())
            .collect()
    }

    fn shrink_to(&mut self, particles: usize) {
        self.policy.shrink_to(particles);
    }

    fn capacity(&self) -> usize {
        self.policy.capacity()
    }
}

/// A solve folder opened for decisions, whatever its task ([`registry::TASKS`]): the verified,
/// V\* and π\* (read once into memory and verified: its own copy), the task built for decisions (its grid, cell kinds and
/// rewards; never its sampled transition tables), a decision method of the registry
/// ([`OpenOptions::method`]: real-time Q_MDP (eqs. 4–5) with the library's defaults unless
/// asked otherwise), and buffers reused from one decision to the next.
///
/// **Random streams.** Decision `k` (the `k`-th call of [`decide`](Self::decide), counting
/// from 0, refused queries included; or the `k` given to [`decide_at`](Self::decide_at))
/// draws its successors from `rng_from_seed(seed, k)`, exactly as decision `k` of a
/// [`RealTimeQmdp`] with that seed: a reply depends on the seed, the index and the query
/// only.
pub struct DecisionPolicy {
    decider: Box<dyn Decider>,
    entry: TaskEntry,
    dir: PathBuf,
    manifest: Manifest,
    names: Vec<String>,
    seed: u64,
    next: u64,
    poses: Vec<Pose>,
    weights: Vec<f64>,
}

impl std::fmt::Debug for DecisionPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DecisionPolicy")
            .field("task", &self.entry.name)
            .field("dir", &self.dir)
            .field("method", &self.decider.method())
            .field("seed", &self.seed)
            .finish()
    }
}

impl DecisionPolicy {
    /// Opens the solve folder `dir` for decisions with the default options.
    pub fn open(dir: &Path) -> Result<Self, ServeError> {
        Self::open_with(dir, &OpenOptions::default())
    }

    /// Opens the solve folder `dir` for decisions: verifies it against its manifest (every
    /// file's size and SHA-256, as `rtqmdp verify`), keeps the verified bytes of
    /// `policy.rtqp` as its own copy (a file changed under a running server changes nothing),
    /// compares configuration hashes, and only then builds the
    /// manifest's task for decisions from the configuration the folder records (or
    /// `options.config_toml`), refusing a policy solved for another configuration.
    pub fn open_with(dir: &Path, options: &OpenOptions) -> Result<Self, ServeError> {
        Self::open_in(&registry::Catalog::builtin(), dir, options)
    }

    /// [`open_with`](Self::open_with) for a folder of any task of `catalog` (a task of your
    /// own registered with [`Catalog::register`](registry::Catalog::register)).
    pub fn open_in(
        catalog: &registry::Catalog,
        dir: &Path,
        options: &OpenOptions,
    ) -> Result<Self, ServeError> {
        let folder = SolveFolder::new(dir);
        let (manifest, file) = folder.open_verified()?;
        let entry = *catalog
            .find(&manifest.task)
            .ok_or_else(|| ServeError::Folder {
                dir: dir.to_path_buf(),
                what: format!(
                    "a solve of task {:?}, which is not served (served: {})",
                    manifest.task,
                    catalog.names()
                ),
            })?;
        let recorded = file
            .header()
            .solve
            .get(CONFIG_KEY)
            .and_then(|v| v.as_str())
            .map(str::to_owned);
        let (text, source, recorded_in) = match (&options.config_toml, recorded) {
            (Some(t), _) => (Some(t.clone()), "given configuration".to_string(), None),
            (None, Some(t)) => (
                Some(t),
                format!(
                    "configuration recorded in {}",
                    folder.policy_path().display()
                ),
                Some(dir),
            ),
            (None, None) => (None, "default configuration".to_string(), None),
        };
        let mut decider = (entry.open)(file, text.as_deref(), &source, recorded_in)?;
        if decider.method() != options.method {
            decider = decider.with_method(options.method)?;
        }
        let names = decider.action_names();
        Ok(Self {
            decider,
            entry,
            dir: dir.to_path_buf(),
            manifest,
            names,
            seed: options.seed,
            next: 0,
            poses: Vec::new(),
            weights: Vec::new(),
        })
    }

    /// A second decision maker on the same policy bytes and task (for another thread or
    /// connection), with the same seed and its own decision index from 0.
    pub fn fork(&self) -> Result<Self, ServeError> {
        Ok(Self {
            decider: self.decider.fork()?,
            entry: self.entry,
            dir: self.dir.clone(),
            manifest: self.manifest.clone(),
            names: self.names.clone(),
            seed: self.seed,
            next: 0,
            poses: Vec::new(),
            weights: Vec::new(),
        })
    }

    /// The task's name (`keeper`, `return`).
    pub fn task(&self) -> &'static str {
        self.entry.name
    }

    /// Whether queries may carry a ball.
    pub fn has_ball(&self) -> bool {
        self.entry.has_ball
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Warnings about the solve this folder holds, as the solve printed them (the map task:
    /// the goal unreachable from, or a collision preferred by, more than 2 % of the states;
    /// read from `task_facts` in the policy file's header). Empty when there is nothing to
    /// warn about; the server and Python print them when they open the folder.
    pub fn warnings(&self) -> Vec<String> {
        let facts = &self.decider.file().header().solve["task_facts"];
        if facts.is_null() {
            Vec::new()
        } else {
            (self.entry.facts_warnings)(facts)
        }
    }

    /// The folder's verified manifest (its `stop_reason` says whether the solve converged).
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// The policy file's header: the state space (sub-spaces and axes), the actions, the
    /// configuration hash and the solve's facts.
    pub fn header(&self) -> &PolicyHeader {
        self.decider.file().header()
    }

    /// V\* by global cell.
    pub fn values(&self) -> &[f32] {
        self.decider.file().values()
    }

    /// π\* codes by global cell: `0..m` an action, 254 final, 255 out of the
    /// domain.
    pub fn policy(&self) -> &[u8] {
        self.decider.file().policy()
    }

    /// The walking actions' names, by index.
    pub fn action_names(&self) -> &[String] {
        &self.names
    }

    /// The decision method (a name of the registry).
    pub fn method(&self) -> Method {
        self.decider.method()
    }

    /// The seed of the random streams.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Restarts the random streams: the next [`decide`](Self::decide) is decision 0 of `seed`.
    pub fn reseed(&mut self, seed: u64) {
        self.seed = seed;
        self.next = 0;
    }

    /// The index of the next [`decide`](Self::decide).
    pub fn next_index(&self) -> u64 {
        self.next
    }

    /// Decides for `query` as decision [`next_index`](Self::next_index) (then advances it,
    /// whether the query is accepted or not).
    pub fn decide(&mut self, query: &Query<'_>) -> Result<Reply, ServeError> {
        let k = self.next;
        self.next += 1;
        self.decide_at(query, k)
    }

    /// Decides for `query` as decision `k` of the seed (does not touch
    /// [`next_index`](Self::next_index)).
    pub fn decide_at(&mut self, query: &Query<'_>, k: u64) -> Result<Reply, ServeError> {
        let d = decide_into(
            &mut *self.decider,
            &mut self.poses,
            &mut self.weights,
            &self.entry,
            self.seed,
            query,
            k,
        )?;
        let names = &self.names;
        let name = |c: Choice| match c {
            Choice::Walk(a) => names[a].clone(),
            Choice::StandStill => STAND.to_string(),
        };
        Ok(Reply {
            action: name(d.choice),
            index: d.choice.action(),
            value: d.value,
            std_error: finite(d.std_error),
            options: d
                .options
                .iter()
                .map(|o| ReplyOption {
                    action: name(o.choice),
                    q: o.q,
                    std_error: finite(o.std_error),
                    votes: o.votes,
                })
                .collect(),
            elapsed_us: d.elapsed.as_secs_f64() * 1e6,
        })
    }

    /// Gives back the memory of the reused buffers (the converted poses and weights, the
    /// decision maker's per-particle scratch) beyond room for `particles` particles, so that
    /// one large query does not keep its memory for the life of the policy. Replies are
    /// unchanged (the buffers are refilled from every query).
    pub fn shrink_to(&mut self, particles: usize) {
        self.poses.clear();
        self.poses.shrink_to(particles);
        self.weights.clear();
        self.weights.shrink_to(particles);
        self.decider.shrink_to(particles);
    }

    /// Particles the reused buffers hold without allocating: the largest capacity among them
    /// (what [`shrink_to`](Self::shrink_to) bounds).
    pub fn buffer_capacity(&self) -> usize {
        self.poses
            .capacity()
            .max(self.weights.capacity())
            .max(self.decider.capacity())
    }

    /// The library's [`Decision`] for `query` as decision `k` (no allocation once the buffers
    /// have seen a query of the size): the query is checked, its poses converted to mm and
    /// radians into a reused buffer.
    pub fn decide_raw(&mut self, query: &Query<'_>, k: u64) -> Result<Decision<'_>, ServeError> {
        decide_into(
            &mut *self.decider,
            &mut self.poses,
            &mut self.weights,
            &self.entry,
            self.seed,
            query,
            k,
        )
    }
}

/// [`DecisionPolicy::decide_raw`] over the policy's fields (so that a reply can borrow the
/// action names while the decision borrows the decider).
fn decide_into<'d>(
    decider: &'d mut dyn Decider,
    poses: &mut Vec<Pose>,
    weights: &mut Vec<f64>,
    entry: &TaskEntry,
    seed: u64,
    query: &Query<'_>,
    k: u64,
) -> Result<Decision<'d>, ServeError> {
    let ball = query.check()?;
    if ball.is_some() && !entry.has_ball {
        return Err(bad(
            "ball",
            format!(
                "the {} task has no ball observation: send null or leave the field out",
                entry.name
            ),
        ));
    }
    poses.clear();
    poses.extend(query.particles.iter().map(|p| query.units.pose(p)));
    weights.clear();
    match query.weights {
        Some(w) => {
            // scaled so that the largest is in [1, 2): by a power of two, which is exact, so
            // the decision is the same as for the weights given whenever their sums and
            // squares do not overflow or underflow — and stays right where they would
            // (unnormalised likelihood products of 1e-300, a lone subnormal weight, 1e308s)
            let (a, b) = power_of_two_scale(w.iter().copied().fold(0.0, f64::max));
            weights.extend(w.iter().map(|&x| x * a * b));
        }
        None => weights.resize(query.particles.len(), 1.0),
    }
    decider.decide(poses, weights, ball, seed, k)
}

/// Two powers of two whose product `a · b` takes the positive finite `max` into [1, 2)
/// (split in two because 2¹⁰⁷⁴, the factor a subnormal needs, is not an `f64`). `(1, 1)`
/// for anything else (zero, not finite).
pub(crate) fn power_of_two_scale(max: f64) -> (f64, f64) {
    if !(max.is_finite() && max > 0.0) {
        return (1.0, 1.0);
    }
    let bits = max.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let exponent = if biased > 0 {
        biased - 1023
    } else {
        // subnormal: the exponent of its highest mantissa bit
        -1074 + (63 - bits.leading_zeros() as i32)
    };
    let k = -exponent; // in -1023..=1074
    let a = k.clamp(-1022, 1023);
    let b = k - a;
    let pow2 = |e: i32| f64::from_bits(((e + 1023) as u64) << 52);
    (pow2(a), pow2(b))
}

#[cfg(test)]
mod tests {
    use super::power_of_two_scale;

    #[test]
    fn the_scale_takes_any_positive_weight_into_one_to_two() {
        for max in [
            5e-324,
            1e-310,
            f64::MIN_POSITIVE,
            1e-200,
            0.37,
            1.0,
            1.999,
            2.0,
            3e150,
            1e308,
            f64::MAX,
        ] {
            let (a, b) = power_of_two_scale(max);
            let s = max * a * b;
            assert!((1.0..2.0).contains(&s), "{max:e} -> {s}");
            // powers of two: exact
            assert_eq!(a.to_bits() & ((1 << 52) - 1), 0);
            assert_eq!(b.to_bits() & ((1 << 52) - 1), 0);
        }
        assert_eq!(power_of_two_scale(0.0), (1.0, 1.0));
        assert_eq!(power_of_two_scale(f64::NAN), (1.0, 1.0));
    }
}
