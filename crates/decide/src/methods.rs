//! **The one registry of decision methods**: [`Method`] names a decision maker (its name in
//! files, CSVs and flags, a one-line description), [`DecisionMethod`] is what a method type
//! implements (a constructor generic over the task), and [`Methods`] is the registry a
//! protocol, the CLI or the server builds decision makers from ([`Methods::builtin`]: real-time
//! Q_MDP, exact Q_MDP, impl 1, impl 2 — in the style of `rtqmdp_filter::FilterKind::ALL`).
//!
//! The protocols add their own extras beside the registry's methods (the keeper match's
//! oracle and *no keeper*, the navigation trials' oracle): those are not decision makers over
//! a particle belief.
//!
//! # Adding a decision method
//!
//! Write a type implementing [`BeliefPolicy`] (in its own file), a unit type implementing
//! [`DecisionMethod`] that builds it, and either add one line to [`builtin_entries`] (every
//! tool then accepts its name: `--methods NAME`, `rtqmdp decide --method NAME`) or, for a
//! method of your own, register it with one line, `methods.register::<MyMethod>()?`, on a
//! [`Methods`] handed to a protocol (`crates/experiments/tests/recipe_method.rs` is the
//! recipe).
//!
//! ```
//! use rtqmdp_decide::{Method, Methods};
//! use rtqmdp_tasks::ReturnTask;
//! assert_eq!(Method::named("impl1").unwrap(), Method::IMPL1);
//! assert_eq!(Method::default().name(), "rtqmdp");
//! assert!(Method::named("oracle").is_err());
//! let methods = Methods::<ReturnTask>::builtin();
//! assert_eq!(methods.names(), "rtqmdp, exact, impl1, impl2");
//! ```

use crate::baseline::{MeanPosePolicy, StopRule};
use crate::decision::BeliefPolicy;
use crate::error::DecideError;
use crate::exact::ExactQmdp;
use crate::realtime::{RealTimeQmdp, RtConfig, StandStillRule};
use crate::solved::Solved;
use crate::task::ParticleTask;

/// A decision maker built by the registry: boxed, `Send` (so that a server's worker can own
/// it), borrowing the solved task for `'a`.
pub type BoxedPolicy<'a, T> = Box<dyn BeliefPolicy<<T as ParticleTask>::Observation> + Send + 'a>;

/// What the constructors of the registry are given besides the solved task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MethodOptions {
    /// Real-time Q_MDP's configuration (its seed seeds the per-decision streams of any method
    /// that draws random numbers).
    pub rt: RtConfig,
    /// Impl 2's stop rule ([`StopRule::PAPER`] by default).
    pub stop: StopRule,
}

impl Default for MethodOptions {
    fn default() -> Self {
        Self {
            rt: RtConfig::default(),
            stop: StopRule::PAPER,
        }
    }
}

impl MethodOptions {
    /// The defaults with real-time Q_MDP seeded with `seed` and standing still ruled by
    /// `stand_still` (what the protocols set).
    pub fn seeded(seed: u64, stand_still: StandStillRule) -> Self {
        Self {
            rt: RtConfig {
                seed,
                stand_still,
                ..RtConfig::default()
            },
            ..Self::default()
        }
    }
}

/// A decision method: its name, a description, and a constructor for any task. Implemented
/// by a unit type; registered with [`Methods::register`] (or one line in
/// [`builtin_entries`]).
pub trait DecisionMethod {
    /// The name in files, CSVs, flags and replies (`"rtqmdp"`, `"impl1"`): lower case, no
    /// comma.
    const NAME: &'static str;
    /// A one-line description.
    const ABOUT: &'static str;
    /// A label for charts and prose (the name by default).
    const LABEL: &'static str = Self::NAME;

    /// The decision maker on `solved` with `options`.
    ///
    /// # Errors
    /// An option out of range for the method.
    fn build<'a, T: ParticleTask>(
        solved: Solved<'a, T>,
        options: &MethodOptions,
    ) -> Result<BoxedPolicy<'a, T>, DecideError>;
}

/// Real-time Q_MDP (eqs. 4 and 5): [`RealTimeQmdp`] with `options.rt`.
#[derive(Debug, Clone, Copy)]
pub struct RealTime;

impl DecisionMethod for RealTime {
    const NAME: &'static str = "rtqmdp";
    const ABOUT: &'static str = "real-time Q_MDP: voting, then Q from one successor per particle";
    const LABEL: &'static str = "real-time Q_MDP";
    fn build<'a, T: ParticleTask>(
        solved: Solved<'a, T>,
        options: &MethodOptions,
    ) -> Result<BoxedPolicy<'a, T>, DecideError> {
        Ok(Box::new(RealTimeQmdp::new(solved, options.rt)?))
    }
}

/// Exact Q_MDP (eq. 1) on the particle histogram: [`ExactQmdp`].
#[derive(Debug, Clone, Copy)]
pub struct Exact;

impl DecisionMethod for Exact {
    const NAME: &'static str = "exact";
    const ABOUT: &'static str = "exact Q_MDP on the particle histogram with the discrete P and R";
    const LABEL: &'static str = "exact Q_MDP";
    fn build<'a, T: ParticleTask>(
        solved: Solved<'a, T>,
        _options: &MethodOptions,
    ) -> Result<BoxedPolicy<'a, T>, DecideError> {
        Ok(Box::new(ExactQmdp::new(solved)))
    }
}

/// Impl 1 of §3.4: π\* of the weighted mean pose ([`MeanPosePolicy::impl1`]).
#[derive(Debug, Clone, Copy)]
pub struct Impl1;

impl DecisionMethod for Impl1 {
    const NAME: &'static str = "impl1";
    const ABOUT: &'static str = "impl 1: pi* of the weighted mean pose";
    const LABEL: &'static str = "impl 1 (mean pose)";
    fn build<'a, T: ParticleTask>(
        solved: Solved<'a, T>,
        _options: &MethodOptions,
    ) -> Result<BoxedPolicy<'a, T>, DecideError> {
        Ok(Box::new(MeanPosePolicy::impl1(solved)))
    }
}

/// Impl 2 of §3.4: impl 1, standing still while the belief is too wide (`options.stop`).
#[derive(Debug, Clone, Copy)]
pub struct Impl2;

impl DecisionMethod for Impl2 {
    const NAME: &'static str = "impl2";
    const ABOUT: &'static str = "impl 2: impl 1, standing still while the belief is too wide";
    const LABEL: &'static str = "impl 2 (mean pose, waits)";
    fn build<'a, T: ParticleTask>(
        solved: Solved<'a, T>,
        options: &MethodOptions,
    ) -> Result<BoxedPolicy<'a, T>, DecideError> {
        Ok(Box::new(MeanPosePolicy::with_stop_rule(
            solved,
            Some(options.stop),
        )?))
    }
}

/// A decision method's identity: its registered name, description and label. Cheap to copy;
/// equal when the names are; serialised as the name (deserialised among the built-in
/// methods).
#[derive(Clone, Copy)]
pub struct Method {
    name: &'static str,
    about: &'static str,
    label: &'static str,
}

impl Method {
    /// Real-time Q_MDP ([`RealTime`]), `"rtqmdp"`.
    pub const RTQMDP: Method = Method::of::<RealTime>();
    /// Exact Q_MDP ([`Exact`]), `"exact"`.
    pub const EXACT: Method = Method::of::<Exact>();
    /// Impl 1 ([`Impl1`]), `"impl1"`.
    pub const IMPL1: Method = Method::of::<Impl1>();
    /// Impl 2 ([`Impl2`]), `"impl2"`.
    pub const IMPL2: Method = Method::of::<Impl2>();

    /// The built-in methods, in the order tools list them (those of [`builtin_entries`]).
    pub const BUILTIN: &'static [Method] =
        &[Method::RTQMDP, Method::EXACT, Method::IMPL1, Method::IMPL2];

    /// The three methods the paper compares (§3.4, §3.3), in its order: the protocols'
    /// default.
    pub const PAPER: [Method; 3] = [Method::RTQMDP, Method::IMPL1, Method::IMPL2];

    /// The identity of the method type `M`.
    pub const fn of<M: DecisionMethod>() -> Method {
        Method {
            name: M::NAME,
            about: M::ABOUT,
            label: M::LABEL,
        }
    }

    /// The built-in method named `name`.
    ///
    /// # Errors
    /// [`DecideError::UnknownMethod`] listing the built-in names.
    pub fn named(name: &str) -> Result<Method, DecideError> {
        find(Self::BUILTIN.iter().copied(), name)
    }

    /// The built-in names, comma-separated.
    pub fn names() -> String {
        join(Self::BUILTIN.iter().copied())
    }

    /// Its name (`"rtqmdp"`, `"exact"`, `"impl1"`, `"impl2"`), as written in CSVs and flags.
    pub fn name(self) -> &'static str {
        self.name
    }

    /// The same as [`name`](Self::name) (the protocols' spelling).
    pub fn as_str(self) -> &'static str {
        self.name
    }

    /// A one-line description.
    pub fn about(self) -> &'static str {
        self.about
    }

    /// A label for charts and prose (`"real-time Q_MDP"`).
    pub fn label(self) -> &'static str {
        self.label
    }

    /// The built-in decision maker of this method on `solved` ([`Methods::builtin`]'s).
    ///
    /// # Errors
    /// [`DecideError::UnknownMethod`] for a method that is not built in (build it from the
    /// [`Methods`] it is registered in), or the constructor's error.
    pub fn build<'a, T: ParticleTask>(
        self,
        solved: Solved<'a, T>,
        options: &MethodOptions,
    ) -> Result<BoxedPolicy<'a, T>, DecideError> {
        let entries = builtin_entries::<T>();
        match entries.iter().find(|e| e.method == self) {
            Some(e) => (e.build)(solved, options),
            None => Err(unknown(self.name, Self::names())),
        }
    }
}

fn unknown(name: &str, known: String) -> DecideError {
    DecideError::UnknownMethod {
        name: name.chars().take(40).collect(),
        known,
    }
}

fn find(mut methods: impl Iterator<Item = Method>, name: &str) -> Result<Method, DecideError> {
    let all: Vec<Method> = methods.by_ref().collect();
    all.iter()
        .copied()
        .find(|m| m.name == name)
        .ok_or_else(|| unknown(name, join(all.into_iter())))
}

fn join(methods: impl Iterator<Item = Method>) -> String {
    methods.map(|m| m.name).collect::<Vec<_>>().join(", ")
}

impl Default for Method {
    fn default() -> Self {
        Method::RTQMDP
    }
}

impl PartialEq for Method {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
    }
}

impl Eq for Method {}

impl std::hash::Hash for Method {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.name.hash(state)
    }
}

impl std::fmt::Debug for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Method({})", self.name)
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

impl std::str::FromStr for Method {
    type Err = DecideError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::named(s)
    }
}

impl serde::Serialize for Method {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name)
    }
}

impl<'de> serde::Deserialize<'de> for Method {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        Method::named(&name).map_err(serde::de::Error::custom)
    }
}

/// The constructor of a registered method for task `T`.
pub type Build<T> =
    for<'a> fn(Solved<'a, T>, &MethodOptions) -> Result<BoxedPolicy<'a, T>, DecideError>;

/// A registered method for task `T`: its identity and its constructor.
pub struct MethodEntry<T: ParticleTask> {
    method: Method,
    build: Build<T>,
}

impl<T: ParticleTask> Clone for MethodEntry<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T: ParticleTask> Copy for MethodEntry<T> {}

impl<T: ParticleTask> std::fmt::Debug for MethodEntry<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "MethodEntry({}, {})", self.method.name, T::NAME)
    }
}

impl<T: ParticleTask> MethodEntry<T> {
    /// The method.
    pub fn method(&self) -> Method {
        self.method
    }

    /// Its constructor.
    pub fn constructor(&self) -> Build<T> {
        self.build
    }

    /// Its decision maker on `solved`.
    ///
    /// # Errors
    /// The constructor's.
    pub fn build<'a>(
        &self,
        solved: Solved<'a, T>,
        options: &MethodOptions,
    ) -> Result<BoxedPolicy<'a, T>, DecideError> {
        (self.build)(solved, options)
    }
}

/// The entry of method type `M` for task `T`.
pub const fn entry<M: DecisionMethod, T: ParticleTask>() -> MethodEntry<T> {
    MethodEntry {
        method: Method::of::<M>(),
        build: M::build::<T>,
    }
}

/// The built-in methods for task `T`, one line each: **the one registration point** of the
/// methods every tool knows ([`Method::BUILTIN`] lists the same, in the same order).
pub const fn builtin_entries<T: ParticleTask>() -> [MethodEntry<T>; 4] {
    [
        entry::<RealTime, T>(),
        entry::<Exact, T>(),
        entry::<Impl1, T>(),
        entry::<Impl2, T>(),
    ]
}

/// A registry of decision methods for task `T`: the built-in ones ([`Methods::builtin`]) and
/// any registered ([`Methods::register`]), in registration order.
pub struct Methods<T: ParticleTask> {
    entries: Vec<MethodEntry<T>>,
}

impl<T: ParticleTask> Clone for Methods<T> {
    fn clone(&self) -> Self {
        Self {
            entries: self.entries.clone(),
        }
    }
}

impl<T: ParticleTask> std::fmt::Debug for Methods<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Methods<{}>({})", T::NAME, self.names())
    }
}

impl<T: ParticleTask> Default for Methods<T> {
    fn default() -> Self {
        Self::builtin()
    }
}

impl<T: ParticleTask> Methods<T> {
    /// Real-time Q_MDP, exact Q_MDP, impl 1, impl 2 ([`builtin_entries`]).
    pub fn builtin() -> Self {
        Self {
            entries: builtin_entries::<T>().to_vec(),
        }
    }

    /// No method at all.
    pub fn empty() -> Self {
        Self {
            entries: Vec::new(),
        }
    }

    /// Registers the method type `M` and returns its identity.
    ///
    /// # Errors
    /// [`DecideError::Config`] when a method of that name is registered already.
    pub fn register<M: DecisionMethod>(&mut self) -> Result<Method, DecideError> {
        self.add(entry::<M, T>())
    }

    /// Registers `entry`, refusing a name registered already.
    ///
    /// # Errors
    /// [`DecideError::Config`] when a method of that name is registered already.
    pub fn add(&mut self, entry: MethodEntry<T>) -> Result<Method, DecideError> {
        if self.entries.iter().any(|e| e.method == entry.method) {
            return Err(DecideError::Config {
                field: "method".into(),
                expected: format!("a name not registered yet ({})", self.names()),
                found: entry.method.name.into(),
            });
        }
        self.entries.push(entry);
        Ok(entry.method)
    }

    /// The registered methods, in order.
    pub fn methods(&self) -> impl Iterator<Item = Method> + '_ {
        self.entries.iter().map(|e| e.method)
    }

    /// The registered names, comma-separated.
    pub fn names(&self) -> String {
        join(self.methods())
    }

    /// Whether `method` is registered.
    pub fn contains(&self, method: Method) -> bool {
        self.entries.iter().any(|e| e.method == method)
    }

    /// The position of `method` in the registry.
    pub fn position(&self, method: Method) -> Option<usize> {
        self.entries.iter().position(|e| e.method == method)
    }

    /// The registered method named `name`.
    ///
    /// # Errors
    /// [`DecideError::UnknownMethod`] listing the registered names.
    pub fn named(&self, name: &str) -> Result<Method, DecideError> {
        find(self.methods(), name)
    }

    /// The entry of `method`.
    ///
    /// # Errors
    /// [`DecideError::UnknownMethod`] when it is not registered.
    pub fn entry(&self, method: Method) -> Result<MethodEntry<T>, DecideError> {
        self.entries
            .iter()
            .find(|e| e.method == method)
            .copied()
            .ok_or_else(|| unknown(method.name, self.names()))
    }

    /// The decision maker of `method` on `solved` with `options`.
    ///
    /// # Errors
    /// [`DecideError::UnknownMethod`] when it is not registered, or the constructor's error.
    pub fn build<'a>(
        &self,
        method: Method,
        solved: Solved<'a, T>,
        options: &MethodOptions,
    ) -> Result<BoxedPolicy<'a, T>, DecideError> {
        self.entry(method)?.build(solved, options)
    }
}
