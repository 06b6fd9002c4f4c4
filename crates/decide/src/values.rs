//! The solved values a decision maker reads: V\* and π\* by global cell, with the discount
//! and the value of leaving the domain — a view, independent of the task type.

use crate::task::Landing;

/// A borrowed view of a solved MDP's optimal values V\* and policy codes π\* (by global
/// cell), with the discount γ and the out-of-domain value: everything a successor loop needs
/// to value a [`Landing`] (eqs. 4–5: `R + γ V*(s')`). It carries no task, so a task's own
/// successor kernels take it without knowing the decision maker's types.
///
/// Usually obtained from [`Solved::table`](crate::Solved::table), which checks that the
/// arrays fit the task.
///
/// # Examples
///
/// ```
/// use rtqmdp_decide::{Landing, ValueTable};
/// let (v, pi) = ([0.0f32, -3.0], [254u8, 0]);
/// let table = ValueTable::new(&v, &pi, 1.0, -250.0);
/// let walk = Landing { reward: -1.0, cell: Some(1) };
/// assert_eq!(table.value_of(&walk), -4.0);
/// let lost = Landing { reward: -1.0, cell: None };
/// assert_eq!(table.value_of(&lost), -251.0);
/// ```
#[derive(Debug, Clone, Copy)]
pub struct ValueTable<'p> {
    values: &'p [f32],
    policy: &'p [u8],
    discount: f64,
    out_value: f64,
}

impl<'p> ValueTable<'p> {
    /// A view of `values` (V\*) and `policy` (π\* codes), one entry per cell, with discount
    /// γ and the value of an out-of-domain successor. The lengths are not checked here
    /// ([`Solved::new`](crate::Solved::new) checks them against a task).
    pub fn new(values: &'p [f32], policy: &'p [u8], discount: f64, out_value: f64) -> Self {
        Self {
            values,
            policy,
            discount,
            out_value,
        }
    }

    /// V\* by global cell.
    pub fn values(&self) -> &'p [f32] {
        self.values
    }

    /// π\* codes by global cell (action index, `FINAL_CODE` or `OUT_OF_DOMAIN_CODE`).
    pub fn policy(&self) -> &'p [u8] {
        self.policy
    }

    /// The discount γ.
    pub fn discount(&self) -> f64 {
        self.discount
    }

    /// The value of an out-of-domain successor (the model's `out_of_domain_value`).
    #[inline]
    pub fn out_value(&self) -> f64 {
        self.out_value
    }

    /// `R + γ V*(s')` of a landing (γ times the out-of-domain value when it left the domain).
    #[inline]
    pub fn value_of(&self, l: &Landing) -> f64 {
        l.reward
            + self.discount
                * match l.cell {
                    Some(c) => self.values[c] as f64,
                    None => self.out_value,
                }
    }

    /// V\*(cell).
    #[inline]
    pub fn value(&self, cell: usize) -> f64 {
        self.values[cell] as f64
    }
}
