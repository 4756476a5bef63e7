//! The process-wide plan caches' bound ([`super::RealDft::cached`],
//! [`super::BandDft::cached`]): the most recently used [`CAPACITY`] plans are kept, the
//! least recently used dropped. A run meets a few lengths (the record's, its windows', a
//! padded copy's), but a long-lived worker (Python, a Dask worker) fed records of many
//! lengths would otherwise keep every plan it ever made: a long record's plan holds tens
//! of bytes a sample. A dropped plan's clones stay valid (they share its transforms).

use std::collections::VecDeque;

/// Plans kept per cache.
pub(crate) const CAPACITY: usize = 32;

/// A cache of at most `capacity` values, the least recently used dropped first.
pub(crate) struct Recent<K, V> {
    capacity: usize,
    /// Oldest first.
    entries: VecDeque<(K, V)>,
}

impl<K: PartialEq, V: Clone> Recent<K, V> {
    /// An empty cache of `capacity` entries (at least one).
    pub(crate) const fn new(capacity: usize) -> Self {
        Self {
            capacity,
            entries: VecDeque::new(),
        }
    }

    /// The value of `key`, made by `make` when not kept; it becomes the most recent.
    pub(crate) fn get_or_insert_with(&mut self, key: K, make: impl FnOnce() -> V) -> V {
        let entry = match self.entries.iter().position(|(k, _)| *k == key) {
            Some(at) => self.entries.remove(at).expect("a kept entry"),
            None => {
                if self.entries.len() >= self.capacity.max(1) {
                    self.entries.pop_front();
                }
                (key, make())
            }
        };
        let value = entry.1.clone();
        self.entries.push_back(entry);
        value
    }

    /// The entries kept.
    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.entries.len()
    }
}

#[cfg(test)]
mod tests {
    use super::Recent;
    use std::cell::Cell;

    /// The least recently used entry goes first; a use makes an entry the most recent, and
    /// a kept one is not made again.
    #[test]
    fn the_least_recently_used_plan_is_dropped_first() {
        let made = Cell::new(0);
        let mut cache = Recent::new(3);
        let mut get = |key: usize| {
            cache.get_or_insert_with(key, || {
                made.set(made.get() + 1);
                key * 10
            })
        };
        assert_eq!([get(1), get(2), get(3)], [10, 20, 30]);
        assert_eq!(made.get(), 3);
        // 1 is used again, so 2 is the least recent when 4 comes.
        assert_eq!(get(1), 10);
        assert_eq!(made.get(), 3);
        assert_eq!(get(4), 40);
        assert_eq!(made.get(), 4);
        assert_eq!(get(1), 10);
        assert_eq!(get(3), 30);
        assert_eq!(made.get(), 4, "1 and 3 were kept");
        assert_eq!(get(2), 20);
        assert_eq!(made.get(), 5, "2 was dropped");
        assert_eq!(cache.len(), 3);
    }
}
