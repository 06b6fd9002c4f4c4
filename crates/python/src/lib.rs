//! The `rtqmdp` Python package's native module (`rtqmdp._rtqmdp`): a thin pyo3 layer over
//! [`rtqmdp_serve::DecisionPolicy`], so that Python gets the same decisions, the same checks
//! and the same error messages as the `rtqmdp decide` server and the Rust library.
//!
//! * Particles are read in place from a C-contiguous float64 NumPy array of shape (N, 3) (the
//!   Python wrapper converts anything else once with `np.ascontiguousarray`), converted to
//!   the library's mm and radians into the policy's reused buffer, and decided on with the
//!   GIL released.
//! * Bad input raises `ValueError` with the message the server sends (`particles[3]: not
//!   finite …`); a folder that cannot be opened raises `OSError`.

use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
    ToPyArray,
};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rtqmdp_experiments::recording::ScanLocaliser;
use rtqmdp_serve::{
    BallInput, DecisionPolicy, OpenOptions, Query, Reply, ServeError, Units, solve::SolveRequest,
};
use std::path::PathBuf;
use std::sync::Mutex;

/// A library error as a Python exception with the library's message.
fn to_py(e: ServeError) -> PyErr {
    /// Whether the error is about files (`OSError`) rather than input (`ValueError`).
    fn is_os(e: &ServeError) -> bool {
        match e {
            ServeError::Request { .. }
            | ServeError::Task(_)
            | ServeError::Decide(_)
            | ServeError::Solve(_)
            | ServeError::Limits { .. }
            | ServeError::Input(_) => false,
            ServeError::Folder { .. }
            | ServeError::Policy(_)
            | ServeError::Io { .. }
            | ServeError::Plot(_) => true,
            ServeError::Config { source, .. } => is_os(source),
        }
    }
    if is_os(&e) {
        PyOSError::new_err(e.to_string())
    } else {
        PyValueError::new_err(e.to_string())
    }
}

/// `x` or `None`, as Python prints it.
fn py_opt<T: std::fmt::Display>(x: Option<T>) -> String {
    x.map_or_else(|| "None".to_string(), |v| v.to_string())
}

/// One option a decision considered.
#[pyclass(frozen, get_all, module = "rtqmdp")]
#[derive(Clone)]
struct OptionValue {
    /// The action's name, or "stand".
    action: String,
    /// Its Q_MDP value (eq. 5).
    q: f64,
    /// Its standard error over the particles (None when unknown).
    std_error: Option<f64>,
    /// Its share g of the votes (eq. 4).
    votes: f64,
}

#[pymethods]
impl OptionValue {
    fn __repr__(&self) -> String {
        format!(
            "OptionValue(action={:?}, q={}, std_error={}, votes={})",
            self.action,
            self.q,
            py_opt(self.std_error),
            self.votes
        )
    }
}

/// What to do: the reply of `Policy.decide`.
#[pyclass(frozen, get_all, module = "rtqmdp")]
struct Decision {
    /// The action's name, or "stand".
    action: String,
    /// The action's index, None for standing still.
    index: Option<usize>,
    /// The chosen option's value.
    value: f64,
    /// Its standard error (None when unknown).
    std_error: Option<f64>,
    /// Every option considered, in evaluation order.
    options: Vec<OptionValue>,
    /// Wall time of the decision itself [µs].
    elapsed_us: f64,
}

#[pymethods]
impl Decision {
    fn __repr__(&self) -> String {
        format!(
            "Decision(action={:?}, index={}, value={}, std_error={}, options={}, elapsed_us={:.1})",
            self.action,
            py_opt(self.index),
            self.value,
            py_opt(self.std_error),
            self.options.len(),
            self.elapsed_us
        )
    }

    /// The decision as a dict with the keys of the server's JSON reply.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("action", &self.action)?;
        d.set_item("index", self.index)?;
        d.set_item("value", self.value)?;
        d.set_item("std_error", self.std_error)?;
        let options = PyList::empty(py);
        for o in &self.options {
            let od = PyDict::new(py);
            od.set_item("action", &o.action)?;
            od.set_item("q", o.q)?;
            od.set_item("std_error", o.std_error)?;
            od.set_item("votes", o.votes)?;
            options.append(od)?;
        }
        d.set_item("options", options)?;
        d.set_item("elapsed_us", self.elapsed_us)?;
        Ok(d)
    }
}

impl From<Reply> for Decision {
    fn from(r: Reply) -> Self {
        Self {
            action: r.action,
            index: r.index,
            value: r.value,
            std_error: r.std_error,
            options: r
                .options
                .into_iter()
                .map(|o| OptionValue {
                    action: o.action,
                    q: o.q,
                    std_error: o.std_error,
                    votes: o.votes,
                })
                .collect(),
            elapsed_us: r.elapsed_us,
        }
    }
}

/// A solve folder opened for decisions (see `rtqmdp.Policy.open`).
#[pyclass(frozen, module = "rtqmdp")]
struct Policy {
    inner: Mutex<DecisionPolicy>,
}

impl Policy {
    fn lock(&self) -> std::sync::MutexGuard<'_, DecisionPolicy> {
        // a panic cannot leave the policy half-updated (every decision starts afresh)
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// Parses `units`, naming the accepted values.
fn parse_units(units: &str) -> PyResult<Units> {
    Units::parse(units).ok_or_else(|| {
        PyValueError::new_err(format!(
            "units: {units:?}: expected \"mm-deg\" (millimetres, degrees) or \"m-rad\" (metres, radians)"
        ))
    })
}

#[pymethods]
impl Policy {
    /// Opens a solve folder (`rtqmdp solve … --out DIR`, or `rtqmdp.solve`) for decisions:
    /// verified against its manifest, V* and π* read once into memory (its own copy), the task built for decisions
    /// only (milliseconds). `config_toml` overrides the configuration the folder records;
    /// `seed` seeds the random successor draws (call k is decision k of the seed); `method`
    /// names the decision method of the registry ("rtqmdp", "exact", "impl1", "impl2").
    #[staticmethod]
    #[pyo3(signature = (dir, config_toml=None, seed=0, method="rtqmdp"))]
    fn open(
        py: Python<'_>,
        dir: PathBuf,
        config_toml: Option<String>,
        seed: u64,
        method: &str,
    ) -> PyResult<Self> {
        let method = rtqmdp_serve::Method::named(method)
            .map_err(|e| PyValueError::new_err(format!("method: {e}")))?;
        let policy = py
            .detach(|| {
                DecisionPolicy::open_with(
                    &dir,
                    &OpenOptions {
                        config_toml,
                        seed,
                        method,
                    },
                )
            })
            .map_err(to_py)?;
        // the warnings the solve printed (the map task's reachability check)
        warn_all(py, policy.warnings())?;
        Ok(Self {
            inner: Mutex::new(policy),
        })
    }

    /// Decides for a particle cloud: `particles` a float64 C-contiguous array of shape (N, 3)
    /// of [x, y, theta] in `units` ("m-rad" or "mm-deg", required), `weights` None (all
    /// equal) or N non-negative floats, `ball` None (not seen) or (r, phi) in the robot frame
    /// (keeper only). The arrays are read in place; the GIL is released while deciding.
    #[pyo3(signature = (particles, weights=None, ball=None, *, units))]
    fn decide(
        &self,
        py: Python<'_>,
        particles: PyReadonlyArray2<'_, f64>,
        weights: Option<PyReadonlyArray1<'_, f64>>,
        ball: Option<(f64, f64)>,
        units: &str,
    ) -> PyResult<Decision> {
        let units = parse_units(units)?;
        let shape = particles.shape();
        if shape[1] != 3 {
            return Err(PyValueError::new_err(format!(
                "particles: an array of shape ({}, {}), expected (N, 3) of [x, y, theta]",
                shape[0], shape[1]
            )));
        }
        let flat = particles.as_slice().map_err(|_| {
            PyValueError::new_err(
                "particles: not a C-contiguous, aligned float64 array (use np.require(a, np.float64, ['C', 'A']))",
            )
        })?;
        let (rows, _) = flat.as_chunks::<3>();
        let w = match &weights {
            Some(w) => Some(w.as_slice().map_err(|_| {
                PyValueError::new_err(
                    "weights: not a contiguous, aligned float64 array (use np.require(w, np.float64, ['C', 'A']))",
                )
            })?),
            None => None,
        };
        let query = Query {
            particles: rows,
            weights: w,
            ball: ball.map(|(r, phi)| BallInput { r, phi }),
            units,
        };
        let reply = py.detach(|| self.lock().decide(&query)).map_err(to_py)?;
        Ok(reply.into())
    }

    /// Restarts the random streams: the next decide() is decision 0 of `seed`.
    fn reseed(&self, seed: u64) {
        self.lock().reseed(seed);
    }

    /// The seed of the random streams.
    #[getter]
    fn seed(&self) -> u64 {
        self.lock().seed()
    }

    /// The decision method's name ("rtqmdp", "exact", "impl1", "impl2").
    #[getter]
    fn method(&self) -> &'static str {
        self.lock().method().name()
    }

    /// The task's name ("keeper", "return").
    #[getter]
    fn task(&self) -> &'static str {
        self.lock().task()
    }

    /// The walking actions' names, by index (a decision's `index`).
    #[getter]
    fn action_names(&self) -> Vec<String> {
        self.lock().action_names().to_vec()
    }

    /// Hash of the configuration the policy was solved for.
    #[getter]
    fn config_hash(&self) -> String {
        self.lock().header().config_hash.clone()
    }

    /// Whether value iteration converged.
    #[getter]
    fn converged(&self) -> bool {
        self.lock().manifest().converged()
    }

    /// V* per sub-space ({"visible": ..., "invisible": ...} for the keeper, {"pose": ...} for
    /// the return task) as float32 arrays shaped by the sub-space's axes, NaN out of the
    /// domain: the arrays of the folder's value_*.npy.
    fn values<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.lock();
        let space = &p.header().space;
        let d = PyDict::new(py);
        for (i, sub) in space.subspaces().iter().enumerate() {
            let r = space.range(i);
            let v: Vec<f32> = p.values()[r.clone()]
                .iter()
                .zip(&p.policy()[r])
                .map(|(&v, &c)| if c == 255 { f32::NAN } else { v })
                .collect();
            let a = PyArray1::from_vec(py, v).reshape(sub.shape())?;
            d.set_item(sub.name(), a)?;
        }
        Ok(d)
    }

    /// π* per sub-space as uint8 arrays shaped by the sub-space's axes (0..m-1 an action,
    /// 254 final, 255 out of the domain): the arrays of the folder's policy_*.npy.
    fn actions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.lock();
        let space = &p.header().space;
        let d = PyDict::new(py);
        for (i, sub) in space.subspaces().iter().enumerate() {
            let a = p.policy()[space.range(i)]
                .to_pyarray(py)
                .reshape(sub.shape())?;
            d.set_item(sub.name(), a)?;
        }
        Ok(d)
    }

    /// The grid's axes per sub-space: a list of dicts (name, lo, hi, width, count, periodic,
    /// centres) in array-axis order; x and y in mm, angles in degrees, as in grid.json.
    fn axes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.lock();
        let d = PyDict::new(py);
        for sub in p.header().space.subspaces() {
            let list = PyList::empty(py);
            for ax in sub.axes() {
                let a = PyDict::new(py);
                a.set_item("name", &ax.name)?;
                a.set_item("lo", ax.lo)?;
                a.set_item("hi", ax.hi)?;
                a.set_item("width", ax.width)?;
                a.set_item("count", ax.count)?;
                a.set_item("periodic", ax.periodic)?;
                let centres: Vec<f64> = (0..ax.count).map(|i| ax.centre(i)).collect();
                a.set_item("centres", PyArray1::from_vec(py, centres))?;
                list.append(a)?;
            }
            d.set_item(sub.name(), list)?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let p = self.lock();
        format!(
            "Policy(task={:?}, dir={:?}, seed={})",
            p.task(),
            p.dir().display().to_string(),
            p.seed()
        )
    }
}

/// A lidar localiser on a map (see `rtqmdp.Localiser.open`): the library's
/// `rtqmdp_experiments::recording::ScanLocaliser`, the localiser `rtqmdp localize` replays
/// recordings with.
#[pyclass(frozen, module = "rtqmdp")]
struct Localiser {
    inner: Mutex<ScanLocaliser>,
}

impl Localiser {
    fn lock(&self) -> std::sync::MutexGuard<'_, ScanLocaliser> {
        // every method checks its input before changing anything
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// A library error of the localiser as `ValueError`.
fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

#[pymethods]
impl Localiser {
    /// Opens a localiser of `kind` ("lidar" or "lidar-uniform") on the map `map_yaml` with
    /// the navigation configuration `config_toml` (None: the defaults), the laser at
    /// `laser_pose` (x m, y m, yaw rad) on the robot, `particles` a fixed count or None for
    /// KLD-sampling's adaptive count, `seed` for every random draw. Particles start uniform.
    #[staticmethod]
    #[pyo3(signature = (map_yaml, kind="lidar", config_toml=None, seed=0, particles=None, laser_pose=None))]
    fn open(
        py: Python<'_>,
        map_yaml: PathBuf,
        kind: &str,
        config_toml: Option<String>,
        seed: u64,
        particles: Option<usize>,
        laser_pose: Option<(f64, f64, f64)>,
    ) -> PyResult<Self> {
        if !matches!(kind, "lidar" | "lidar-uniform") {
            return Err(PyValueError::new_err(format!(
                "kind: {kind:?}: expected \"lidar\" or \"lidar-uniform\""
            )));
        }
        let kind = rtqmdp_filter::FilterKind::named(kind).map_err(value_error)?;
        if !map_yaml.is_file() {
            return Err(PyOSError::new_err(format!(
                "map_yaml: {}: no such file",
                map_yaml.display()
            )));
        }
        let config: rtqmdp_tasks::NavigateConfig = match &config_toml {
            None => rtqmdp_tasks::NavigateConfig::default(),
            Some(text) => rtqmdp_tasks::parse_toml(text, "config_toml").map_err(value_error)?,
        };
        let mount = match laser_pose {
            None => rtqmdp_recordings::LaserMount::IDENTITY,
            Some((x, y, yaw)) => rtqmdp_recordings::LaserMount {
                x,
                y,
                yaw,
                ..rtqmdp_recordings::LaserMount::IDENTITY
            },
        };
        let loc = py
            .detach(|| -> Result<ScanLocaliser, String> {
                let config = config.with_map(&map_yaml);
                let map = config.load_map().map_err(|e| e.to_string())?;
                let world = config.map_world(map).map_err(|e| e.to_string())?;
                let params = rtqmdp_filter::FilterParams::of(&world).map_err(|e| e.to_string())?;
                ScanLocaliser::new(&world, &params, kind, mount, particles, seed)
                    .map_err(|e| e.to_string())
            })
            .map_err(PyValueError::new_err)?;
        Ok(Self {
            inner: Mutex::new(loc),
        })
    }

    /// Restarts: `pose` None spreads the particles uniformly over the free poses, (x, y,
    /// theta) [m, m, rad] draws them about it (0.5 m, 0.5 m, π/12). The next scan updates.
    #[pyo3(signature = (pose=None))]
    fn reset(&self, py: Python<'_>, pose: Option<(f64, f64, f64)>) -> PyResult<()> {
        let pose = pose.map(|(x, y, t)| [x, y, t]);
        py.detach(|| self.lock().reset(pose)).map_err(value_error)
    }

    /// Composes the odometry motion (dx, dy, dyaw) since the last call, in the robot frame
    /// [m, m, rad], onto the odometry pose; the particles move at the next update that passes
    /// the gate.
    fn predict(&self, odom_delta: (f64, f64, f64)) -> PyResult<()> {
        let (dx, dy, da) = odom_delta;
        self.lock().predict([dx, dy, da]).map_err(value_error)
    }

    /// One scan (ranges float32 [m], REP 117 values allowed; angles [rad]): True when the
    /// filter updated, False when the update gate held it back. The GIL is released.
    fn update(
        &self,
        py: Python<'_>,
        ranges: PyReadonlyArray1<'_, f32>,
        angle_min: f32,
        angle_increment: f32,
        range_min: f32,
        range_max: f32,
    ) -> PyResult<bool> {
        let ranges = ranges
            .as_slice()
            .map_err(|_| PyValueError::new_err("ranges: not a contiguous float32 array"))?;
        let scan = rtqmdp_recordings::Scan {
            stamp_s: 0.0,
            stamp: None,
            angle_min,
            angle_increment,
            range_min,
            range_max,
            ranges: ranges.to_vec(),
            frame_id: String::new(),
        };
        py.detach(|| self.lock().update(&scan)).map_err(value_error)
    }

    /// The particles: a float64 array of shape (N, 3) of [x m, y m, theta rad].
    fn particles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let ps = self.lock().particles();
        let n = ps.len();
        let flat: Vec<f64> = ps.into_iter().flatten().collect();
        PyArray1::from_vec(py, flat).reshape([n, 3])
    }

    /// The particles' weights: a float64 array of N summing to 1.
    fn weights<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.lock().weights().to_pyarray(py)
    }

    /// The weighted mean pose: a dict of x, y, theta, std_x, std_y, std_theta [m, rad].
    fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.lock().estimate();
        let d = PyDict::new(py);
        d.set_item("x", e.x)?;
        d.set_item("y", e.y)?;
        d.set_item("theta", e.theta)?;
        d.set_item("std_x", e.std_x)?;
        d.set_item("std_y", e.std_y)?;
        d.set_item("std_theta", e.std_theta)?;
        Ok(d)
    }

    /// The odometry pose the deltas composed, from the origin: (x, y, yaw) [m, m, rad].
    fn odometry(&self) -> (f64, f64, f64) {
        let [x, y, t] = self.lock().odometry();
        (x, y, t)
    }

    fn __repr__(&self) -> String {
        format!("Localiser(particles={})", self.lock().weights().len())
    }
}

/// Solves `task` ("keeper" or "return") by value iteration into the folder `out` and returns
/// its path: `config_toml` a configuration (missing fields take the defaults; None: the
/// defaults), `tolerance` the stopping change, `threads` 0 for one per core. Refuses a
/// folder holding another task's or configuration's solve unless `force`.
#[pyfunction]
#[pyo3(signature = (task, config_toml=None, *, out, tolerance=0.01, threads=0, force=false))]
fn solve(
    py: Python<'_>,
    task: &str,
    config_toml: Option<String>,
    out: PathBuf,
    tolerance: f32,
    threads: usize,
    force: bool,
) -> PyResult<PathBuf> {
    let (_, warnings) = py
        .detach(|| {
            rtqmdp_serve::solve::solve_warning(&SolveRequest {
                task,
                config_toml: config_toml.as_deref(),
                out: &out,
                tolerance,
                threads,
                force,
                written_by: "python solve",
            })
        })
        .map_err(|e| {
            // the folder rules speak the CLI's flags; say them as this function's arguments
            let text = e.to_string();
            if text.contains("--force") {
                return PyOSError::new_err(
                    text.replace("--force", "force=True")
                        .replace("another --out", "another out="),
                );
            }
            to_py(e)
        })?;
    // the warnings the CLI prints: the goal unreachable from part of the map
    warn_all(py, warnings)?;
    Ok(out)
}

/// Issues each of `warnings` as a Python `UserWarning`.
fn warn_all(py: Python<'_>, warnings: Vec<String>) -> PyResult<()> {
    for w in warnings {
        let msg = std::ffi::CString::new(w).unwrap_or_default();
        let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
        PyErr::warn(py, &category, &msg, 1)?;
    }
    Ok(())
}

/// The native module.
#[pymodule]
fn _rtqmdp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Policy>()?;
    m.add_class::<Localiser>()?;
    m.add_class::<Decision>()?;
    m.add_class::<OptionValue>()?;
    m.add_function(wrap_pyfunction!(solve, m)?)?;
    m.add(
        "TASKS",
        rtqmdp_serve::TASKS
            .iter()
            .map(|t| t.name)
            .collect::<Vec<_>>(),
    )?;
    Ok(())
}
