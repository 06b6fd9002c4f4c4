//! [`StateKinds`]: the kind of every state of a stencil model, stored compactly (a bit per
//! state for "in the domain", a rank per 64 states, the few final states listed), and the
//! **compact index** of the states in the domain that [`StencilBackup`](super::StencilBackup)
//! sweeps over.

use crate::model::CellKind;

/// The kinds of the `len()` states of a model (dense indices), stored in about 1.1 bits per
/// state: whether each is in the domain (a bit), a running count per 64 states, and the final
/// states with their values (sorted; a task has few).
///
/// The states in the domain (regular and final), in dense order, are numbered `0..` by their
/// **compact index** ([`compact`](Self::compact), [`dense`](Self::dense)): the index of the
/// vectors a [`StencilBackup`](super::StencilBackup) solve works on.
#[derive(Debug, Clone, PartialEq)]
pub struct StateKinds {
    len: usize,
    /// Bit `s % 64` of word `s / 64`: state `s` is in the domain.
    bits: Vec<u64>,
    /// `rank[w]`: states in the domain before word `w` (one more entry than `bits`).
    rank: Vec<u64>,
    /// `(compact index, value)` of every final state, in index order.
    finals: Vec<(usize, f32)>,
}

/// Builds a [`StateKinds`] state by state in dense order.
#[derive(Debug, Default)]
pub struct StateKindsBuilder {
    kinds: StateKinds,
}

impl Default for StateKinds {
    fn default() -> Self {
        Self {
            len: 0,
            bits: Vec::new(),
            rank: vec![0],
            finals: Vec::new(),
        }
    }
}

impl StateKindsBuilder {
    /// An empty builder with room for `n` states.
    pub fn with_capacity(n: usize) -> Self {
        let mut kinds = StateKinds::default();
        kinds.bits.reserve(n.div_ceil(64));
        kinds.rank.reserve(n.div_ceil(64));
        Self { kinds }
    }

    /// Appends the kind of the next state.
    pub fn push(&mut self, kind: CellKind) {
        let k = &mut self.kinds;
        let s = k.len;
        if s.is_multiple_of(64) {
            k.bits.push(0);
            let before = *k.rank.last().expect("rank starts with 0");
            let in_last = k
                .bits
                .len()
                .checked_sub(2)
                .map_or(0, |w| k.bits[w].count_ones());
            if k.bits.len() > 1 {
                k.rank.push(before + in_last as u64);
            }
        }
        if kind != CellKind::OutOfDomain {
            if let CellKind::Final(v) = kind {
                let i = k.compact_before(s);
                k.finals.push((i, v));
            }
            *k.bits.last_mut().expect("a word for state s") |= 1 << (s % 64);
        }
        k.len += 1;
    }

    /// The kinds pushed.
    pub fn finish(self) -> StateKinds {
        let mut k = self.kinds;
        let total = k.compact_before(k.len) as u64;
        k.rank.push(total);
        k.bits.shrink_to_fit();
        k.rank.shrink_to_fit();
        k.finals.shrink_to_fit();
        k
    }
}

impl FromIterator<CellKind> for StateKinds {
    fn from_iter<I: IntoIterator<Item = CellKind>>(iter: I) -> Self {
        let iter = iter.into_iter();
        let mut b = StateKindsBuilder::with_capacity(iter.size_hint().0);
        iter.for_each(|k| b.push(k));
        b.finish()
    }
}

impl From<Vec<CellKind>> for StateKinds {
    fn from(kinds: Vec<CellKind>) -> Self {
        kinds.into_iter().collect()
    }
}

impl StateKinds {
    /// Number of states (dense).
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are no states.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Number of states in the domain (the compact index's range).
    pub fn in_domain(&self) -> usize {
        *self.rank.last().expect("rank is never empty") as usize
    }

    /// States in the domain before dense state `s` (`s <= len`), also while building.
    #[inline]
    fn compact_before(&self, s: usize) -> usize {
        let w = s / 64;
        let Some(&word) = self.bits.get(w) else {
            // `s` is the end of the last (full) word
            return w.checked_sub(1).map_or(0, |l| {
                self.rank[l] as usize + self.bits[l].count_ones() as usize
            });
        };
        let mask = (1u64 << (s % 64)) - 1;
        self.rank[w] as usize + (word & mask).count_ones() as usize
    }

    /// Whether dense state `s` is in the domain.
    #[inline]
    pub fn is_in_domain(&self, s: usize) -> bool {
        self.bits[s / 64] >> (s % 64) & 1 == 1
    }

    /// The compact index of dense state `s`, `None` when it is out of the domain.
    #[inline]
    pub fn compact(&self, s: usize) -> Option<usize> {
        self.is_in_domain(s).then(|| self.compact_before(s))
    }

    /// The compact index the next state in the domain from dense state `s` on would have
    /// (the compact index of `s` when it is in the domain).
    #[inline]
    pub fn compact_from(&self, s: usize) -> usize {
        self.compact_before(s)
    }

    /// Calls `f(s)` for every dense state `s` in the domain within `range`, in order.
    #[inline]
    pub fn for_each_in_domain(&self, range: std::ops::Range<usize>, mut f: impl FnMut(usize)) {
        if range.is_empty() {
            return;
        }
        let (w0, w1) = (range.start / 64, (range.end - 1) / 64);
        for w in w0..=w1 {
            let mut word = self.bits[w];
            if w == w0 {
                word &= !0u64 << (range.start % 64);
            }
            if w == w1 && !range.end.is_multiple_of(64) {
                word &= (1u64 << (range.end % 64)) - 1;
            }
            while word != 0 {
                f(w * 64 + word.trailing_zeros() as usize);
                word &= word - 1;
            }
        }
    }

    /// The dense state of compact index `i` (`i < in_domain()`).
    pub fn dense(&self, i: usize) -> usize {
        // the last word whose rank is <= i, then the bit of rank i within it
        let w = self.rank.partition_point(|&r| r as usize <= i) - 1;
        let mut word = self.bits[w];
        for _ in 0..i - self.rank[w] as usize {
            word &= word - 1;
        }
        w * 64 + word.trailing_zeros() as usize
    }

    /// The kind of dense state `s`.
    pub fn kind(&self, s: usize) -> CellKind {
        match self.compact(s) {
            None => CellKind::OutOfDomain,
            Some(i) => self.kind_compact(i),
        }
    }

    /// The value of the final state of compact index `i`, `None` when it is regular.
    #[inline]
    pub fn final_value(&self, i: usize) -> Option<f32> {
        self.finals
            .binary_search_by_key(&i, |&(j, _)| j)
            .ok()
            .map(|k| self.finals[k].1)
    }

    /// The kind of the state of compact index `i` (regular or final).
    pub fn kind_compact(&self, i: usize) -> CellKind {
        self.final_value(i)
            .map_or(CellKind::Regular, CellKind::Final)
    }

    /// The final states `(compact index, value)`, in index order.
    pub fn finals(&self) -> &[(usize, f32)] {
        &self.finals
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        8 * (self.bits.len() + self.rank.len()) + 16 * self.finals.len()
    }
}
