//! A small non-cryptographic hasher (FNV-1a) for the bridge's hot lookup tables.
//!
//! The fleet looks every vehicle up by its SUMO id at every step, and the ETA model looks up
//! junction lengths and signals per span: SipHash (std's default) was several percent of the
//! live per-epoch cost. The keys come from our own network file and SUMO, not from an
//! adversary, so flooding resistance is not needed. Iteration order never reaches an output
//! (std's default is randomly seeded per process, so nothing could rely on it).

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// FNV-1a, 64 bit.
///
/// ```
/// use std::hash::Hasher;
/// let mut h = dreamr_bridge::fast_hash::Fnv::default();
/// h.write(b"a");
/// assert_eq!(h.finish(), 0xaf63_dc4c_8601_ec8c);
/// ```
#[derive(Debug, Clone, Copy)]
pub struct Fnv(u64);

impl Default for Fnv {
    fn default() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}

impl Hasher for Fnv {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }

    fn finish(&self) -> u64 {
        self.0
    }
}

/// A `HashMap` with the [`Fnv`] hasher.
pub type FastMap<K, V> = HashMap<K, V, BuildHasherDefault<Fnv>>;
