//! [`StateArrays`]: V\* and π\* of every state of a space handed out chunk by chunk, what a
//! solve's files are written from, so that a solve over a compact index of its states (a map
//! task's states in the domain) writes the dense files without holding a dense copy.

/// States per chunk in which the policy file and the NumPy exports are written.
pub const CHUNK: usize = 1 << 16;

/// V\* and π\* of the states `0..len()` of a space (global indices), by chunks.
pub trait StateArrays: Sync {
    /// Number of states.
    fn len(&self) -> usize;
    /// Whether there are no states.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Writes the values and policy codes of states `start .. start + values.len()` (`codes`
    /// as long) into `values` and `codes`.
    fn fill(&self, start: usize, values: &mut [f32], codes: &mut [u8]);
}

/// Dense arrays over the whole space.
#[derive(Debug, Clone, Copy)]
pub struct DenseArrays<'a> {
    /// V\* by global state.
    pub values: &'a [f32],
    /// π\* codes by global state (as long as `values`).
    pub policy: &'a [u8],
}

impl StateArrays for DenseArrays<'_> {
    fn len(&self) -> usize {
        self.values.len().min(self.policy.len())
    }
    fn fill(&self, start: usize, values: &mut [f32], codes: &mut [u8]) {
        let end = start + values.len();
        values.copy_from_slice(&self.values[start..end]);
        codes.copy_from_slice(&self.policy[start..end]);
    }
}

/// Calls `put(values, codes)` on the chunks of states `range` of `states` in order, with
/// buffers of [`CHUNK`] states allocated once.
pub(crate) fn for_chunks<E>(
    states: &dyn StateArrays,
    range: std::ops::Range<usize>,
    mut put: impl FnMut(&[f32], &[u8]) -> Result<(), E>,
) -> Result<(), E> {
    let n = CHUNK.min(range.len());
    let (mut values, mut codes) = (vec![0.0f32; n], vec![0u8; n]);
    let mut start = range.start;
    while start < range.end {
        let k = CHUNK.min(range.end - start);
        states.fill(start, &mut values[..k], &mut codes[..k]);
        put(&values[..k], &codes[..k])?;
        start += k;
    }
    Ok(())
}
