use crate::npy;
use crate::states::{CHUNK, DenseArrays, StateArrays, for_chunks};
use crate::{PolicyError, PolicyHeader, write_atomically};
use rtqmdp_grid::Axis;
use rtqmdp_mdp::{ActionInfo, FINAL_CODE, OUT_OF_DOMAIN_CODE};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The contents of `grid.json`: how to read the `.npy` exports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridJson {
    /// Name of the task.
    pub task: String,
    /// Hash of the model configuration.
    pub config_hash: String,
    /// The sub-spaces, in global-index order.
    pub subspaces: Vec<SubspaceJson>,
    /// The actions by policy code.
    pub actions: Vec<ActionJson>,
    /// Reserved policy codes.
    pub policy_codes: PolicyCodes,
}

/// One sub-space in `grid.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubspaceJson {
    /// Sub-space name; its arrays are `value_<name>.npy` and `policy_<name>.npy`.
    pub name: String,
    /// Global index of its first cell (the row of the first cell in an exported MDP).
    pub offset: usize,
    /// Array shape (cells per axis, axes in order).
    pub shape: Vec<usize>,
    /// The axes.
    pub axes: Vec<Axis>,
}

/// One action in `grid.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActionJson {
    /// Policy code of the action.
    pub index: usize,
    /// Name and displacement.
    #[serde(flatten)]
    pub info: ActionInfo,
}

/// The policy codes that are not actions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyCodes {
    /// Code of a final cell.
    pub r#final: u8,
    /// Code of a cell out of the domain.
    pub out_of_domain: u8,
}

impl GridJson {
    /// The `grid.json` description of a policy header.
    pub fn from_header(h: &PolicyHeader) -> Self {
        let subspaces = h
            .space
            .subspaces()
            .iter()
            .enumerate()
            .map(|(i, s)| SubspaceJson {
                name: s.name().to_string(),
                offset: h.space.range(i).start,
                shape: s.shape(),
                axes: s.axes().to_vec(),
            })
            .collect();
        let actions = h
            .actions
            .iter()
            .enumerate()
            .map(|(index, info)| ActionJson {
                index,
                info: info.clone(),
            })
            .collect();
        Self {
            task: h.task.clone(),
            config_hash: h.config_hash.clone(),
            subspaces,
            actions,
            policy_codes: PolicyCodes {
                r#final: FINAL_CODE,
                out_of_domain: OUT_OF_DOMAIN_CODE,
            },
        }
    }
}

/// Writes `value_<subspace>.npy` (float32, shaped by the sub-space's axes, NaN where out of
/// the domain), `policy_<subspace>.npy` (uint8 codes) and `grid.json` into `dir`. Returns the
/// paths written.
///
/// ```python
/// import json, numpy as np
/// v = np.load("value_visible.npy")            # shape (14, 27, 18, 19, 23)
/// grid = json.load(open("grid.json"))
/// ```
pub fn export_numpy(
    dir: &Path,
    header: &PolicyHeader,
    values: &[f32],
    policy: &[u8],
) -> Result<Vec<PathBuf>, PolicyError> {
    let n = header.space.len();
    if values.len() != n || policy.len() != n {
        return Err(PolicyError::Shape {
            what: format!(
                "{} values and {} policy codes for a space of {n} cells",
                values.len(),
                policy.len()
            ),
        });
    }
    export_numpy_from(dir, header, &DenseArrays { values, policy })
}

/// [`export_numpy`] from `states`, chunk by chunk (a dense copy is never held).
pub fn export_numpy_from(
    dir: &Path,
    header: &PolicyHeader,
    states: &dyn StateArrays,
) -> Result<Vec<PathBuf>, PolicyError> {
    let n = header.space.len();
    if states.len() != n {
        return Err(PolicyError::Shape {
            what: format!("{} states for a space of {n} cells", states.len()),
        });
    }
    let mut written = Vec::new();
    for (i, sub) in header.space.subspaces().iter().enumerate() {
        let range = header.space.range(i);
        let shape = sub.shape();
        let vp = dir.join(format!("value_{}.npy", sub.name()));
        write_atomically(&vp, |w| {
            w.write_all(&npy::header::<f32>(&shape))?;
            let mut buf = Vec::with_capacity(4 * CHUNK);
            for_chunks(states, range.clone(), |v, c| {
                buf.clear();
                for (&v, &p) in v.iter().zip(c) {
                    let v = if p == OUT_OF_DOMAIN_CODE { f32::NAN } else { v };
                    buf.extend_from_slice(&v.to_le_bytes());
                }
                w.write_all(&buf)
            })
        })?;
        let pp = dir.join(format!("policy_{}.npy", sub.name()));
        write_atomically(&pp, |w| {
            w.write_all(&npy::header::<u8>(&shape))?;
            for_chunks(states, range.clone(), |_, c| w.write_all(c))
        })?;
        written.extend([vp, pp]);
    }
    let gp = dir.join("grid.json");
    let json = serde_json::to_vec_pretty(&GridJson::from_header(header)).map_err(|e| {
        PolicyError::Shape {
            what: e.to_string(),
        }
    })?;
    write_atomically(&gp, |w| w.write_all(&json))?;
    written.push(gp);
    Ok(written)
}
