//! The time each sample passed a bridge, kept by sequence number for the command that will
//! answer it. One thread writes (samples), another reads (commands); no lock and no
//! allocation after start.

use std::sync::atomic::{AtomicU64, Ordering};

/// Sequence numbers kept: far more than a controller ever lags behind.
const SLOTS: usize = 4096;

pub struct Stamps {
    seq: Box<[AtomicU64]>,
    t_ns: Box<[AtomicU64]>,
}

impl Default for Stamps {
    fn default() -> Self {
        let row = || (0..SLOTS).map(|_| AtomicU64::new(u64::MAX)).collect();
        Self { seq: row(), t_ns: row() }
    }
}

impl Stamps {
    pub fn put(&self, seq: u64, t_ns: u64) {
        let i = seq as usize % SLOTS;
        // The slot is marked unknown while it changes, so that a reader never pairs one
        // sample's number with another's time.
        self.seq[i].store(u64::MAX, Ordering::Release);
        self.t_ns[i].store(t_ns, Ordering::Release);
        self.seq[i].store(seq, Ordering::Release);
    }

    /// When `seq` passed (None: never, or its slot has been taken by a later sample).
    pub fn get(&self, seq: u64) -> Option<u64> {
        let i = seq as usize % SLOTS;
        if self.seq[i].load(Ordering::Acquire) != seq {
            return None;
        }
        let t = self.t_ns[i].load(Ordering::Acquire);
        (self.seq[i].load(Ordering::Acquire) == seq).then_some(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stamp_is_found_by_its_own_number_only() {
        let s = Stamps::default();
        assert_eq!(s.get(3), None);
        s.put(3, 100);
        assert_eq!(s.get(3), Some(100));
        s.put(3 + SLOTS as u64, 200);
        assert_eq!(s.get(3), None);
        assert_eq!(s.get(3 + SLOTS as u64), Some(200));
    }
}
