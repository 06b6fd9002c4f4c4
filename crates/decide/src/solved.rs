//! A task with its solved V\* and π\*, checked to fit together.

use crate::error::DecideError;
use crate::task::{Landing, ParticleTask};
use crate::values::ValueTable;
use rtqmdp_mdp::{FINAL_CODE, Model, OUT_OF_DOMAIN_CODE};
use rtqmdp_policy::PolicyFile;
use std::path::Path;

/// File name of the policy inside a `solve` output folder.
pub const POLICY_FILE: &str = "policy.rtqp";

/// A task and its optimal values V\* and policy π\* (by global cell), borrowed — typically
/// from a verified [`PolicyFile`] read into memory.
pub struct Solved<'p, T: ParticleTask> {
    task: &'p T,
    table: ValueTable<'p>,
}

impl<T: ParticleTask> Clone for Solved<'_, T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T: ParticleTask> Copy for Solved<'_, T> {}

impl<T: ParticleTask> std::fmt::Debug for Solved<'_, T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Solved")
            .field("task", &T::NAME)
            .field("states", &self.table.values().len())
            .finish()
    }
}

impl<'p, T: ParticleTask> Solved<'p, T> {
    /// Checks that `values` and `policy` have one entry per cell of the task and that every
    /// policy code is an action, [`FINAL_CODE`] or [`OUT_OF_DOMAIN_CODE`].
    pub fn new(task: &'p T, values: &'p [f32], policy: &'p [u8]) -> Result<Self, DecideError> {
        let n = Model::space(task).len();
        if values.len() != n || policy.len() != n {
            return Err(DecideError::Shape {
                what: format!(
                    "{} values and {} policy codes for {n} cells",
                    values.len(),
                    policy.len()
                ),
            });
        }
        let m = Model::n_actions(task);
        if let Some((s, &c)) = policy
            .iter()
            .enumerate()
            .find(|&(_, &c)| (c as usize) >= m && c != FINAL_CODE && c != OUT_OF_DOMAIN_CODE)
        {
            return Err(DecideError::Shape {
                what: format!("policy code {c} at cell {s} with {m} actions"),
            });
        }
        Ok(Self {
            task,
            table: ValueTable::new(
                values,
                policy,
                Model::discount(task),
                Model::out_of_domain_value(task) as f64,
            ),
        })
    }

    /// The tables of a policy file solved for this task (the file's task name and
    /// configuration hash must match).
    pub fn from_file(task: &'p T, file: &'p PolicyFile) -> Result<Self, DecideError> {
        let h = file.header();
        if h.task != T::NAME || h.config_hash != task.config_hash() {
            return Err(DecideError::Shape {
                what: format!(
                    "{} is a policy for task {:?} with configuration {}, not {:?} with {}",
                    file.path().display(),
                    h.task,
                    h.config_hash,
                    T::NAME,
                    task.config_hash()
                ),
            });
        }
        Self::new(task, file.values(), file.policy())
    }

    /// The task.
    pub fn task(&self) -> &'p T {
        self.task
    }

    /// The value view (V\*, π\*, γ, out-of-domain value) the successor kernels read.
    #[inline]
    pub fn table(&self) -> &ValueTable<'p> {
        &self.table
    }

    /// V\* by global cell.
    pub fn values(&self) -> &'p [f32] {
        self.table.values()
    }

    /// π\* codes by global cell.
    pub fn policy(&self) -> &'p [u8] {
        self.table.policy()
    }

    /// The discount γ of the task.
    pub fn discount(&self) -> f64 {
        self.table.discount()
    }

    /// V\* of the out-of-domain successor (the model's out-of-domain value).
    #[inline]
    pub fn out_value(&self) -> f64 {
        self.table.out_value()
    }

    /// `R + γ V*(s')` of a sampled successor.
    #[inline]
    pub fn value_of(&self, l: &Landing) -> f64 {
        self.table.value_of(l)
    }

    /// V\* of a cell.
    #[inline]
    pub fn value(&self, cell: usize) -> f64 {
        self.table.value(cell)
    }
}

/// Opens the policy of `task` from a `solve` output folder (or the `.rtqp` file itself),
/// refusing a file for another task or configuration.
pub fn open_policy<T: ParticleTask>(task: &T, path: &Path) -> Result<PolicyFile, DecideError> {
    let file = if path.is_dir() {
        path.join(POLICY_FILE)
    } else {
        path.to_path_buf()
    };
    PolicyFile::open_for(&file, T::NAME, task.config_hash())
        .map_err(|source| DecideError::Policy { path: file, source })
}
