//! The dominance table: partial schedules of the same task set, compared component-wise.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use super::MEMO_CAPACITY;

/// A multiplicative hasher for the u128 task sets.
#[derive(Default)]
pub(super) struct SetHasher(u64);

impl Hasher for SetHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(5) ^ b as u64).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
        }
    }
    fn write_u128(&mut self, v: u128) {
        let h = (v as u64) ^ ((v >> 64) as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        self.0 = (h ^ (h >> 29)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        self.0 ^= self.0 >> 32;
    }
}

/// Partial schedules seen so far, per task set: their (agent free, resource free, penalty),
/// flattened `width` values each.
#[derive(Default)]
pub(super) struct Memo {
    map: HashMap<u128, Vec<i64>, BuildHasherDefault<SetHasher>>,
    stored: usize,
}

impl Memo {
    pub(super) fn clear(&mut self) {
        self.map.clear();
        self.stored = 0;
    }

    /// False when a stored partial schedule of the same tasks is at least as good everywhere;
    /// otherwise stores `node` (dropping the ones it dominates) and returns true.
    /// `key` is stored; `raised` is an equivalent key with the non-binding times raised, which
    /// a stored key dominates more easily.
    pub(super) fn admit(&mut self, placed: u128, key: &[i64], raised: &[i64]) -> bool {
        let width = key.len();
        let full = self.stored >= MEMO_CAPACITY;
        let entry = self.map.entry(placed).or_default();
        if entry
            .chunks_exact(width)
            .any(|old| old.iter().zip(raised).all(|(o, k)| o <= k))
        {
            return false;
        }
        if !full {
            // Drop what the new one dominates, then store it.
            let mut write = 0;
            for read in (0..entry.len()).step_by(width) {
                let dominated = entry[read..read + width]
                    .iter()
                    .zip(key)
                    .all(|(o, k)| k <= o);
                if !dominated {
                    entry.copy_within(read..read + width, write);
                    write += width;
                }
            }
            self.stored -= (entry.len() - write) / width;
            entry.truncate(write);
            entry.extend_from_slice(key);
            self.stored += 1;
        }
        true
    }
}
