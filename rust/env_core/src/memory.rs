//! Memory: fallible allocation for buffers whose size comes from the caller (plate cells, camera
//! pixels, env counts), so that an allocation the system refuses becomes
//! `EnvError::OutOfMemory`, not an abort; and one shared copy of read-only data per config.

use std::collections::BTreeMap;
use std::convert::Infallible;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError, Weak};

use crate::error::{EnvError, Result};

/// A `Vec` of `len` copies of `value`, or `OutOfMemory` naming `what` if it cannot be had.
pub fn filled<T: Clone>(what: &str, len: usize, value: T) -> Result<Vec<T>> {
    let mut v = empty(what, len)?;
    v.resize(len, value);
    Ok(v)
}

/// An empty `Vec` with room for exactly `len` items, or `OutOfMemory` naming `what`.
pub fn empty<T>(what: &str, len: usize) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(len)
        .map_err(|_| out_of_memory(what, len.saturating_mul(size_of::<T>())))?;
    Ok(v)
}

/// Checks that `bytes` more can be allocated now (a reservation made and given back at once),
/// so that a request too large for the machine is refused before any of it is built: the
/// allocations of a dependency (rapier, parry) that is halfway through would abort instead.
pub fn check_headroom(what: &str, bytes: usize) -> Result<()> {
    empty::<u8>(what, bytes).map(drop)
}

pub fn out_of_memory(what: &str, bytes: usize) -> EnvError {
    EnvError::OutOfMemory { what: what.to_owned(), bytes }
}

/// Read-only data built once per key and shared by everyone who asks while anyone still holds
/// it (a plate's heightfield, a dome's pin stencils): N envs with one config hold one copy.
/// Entries are weak, so the data dies with its last user.
#[derive(Debug)]
pub struct SharedCache<K, V: ?Sized> {
    map: Mutex<BTreeMap<K, Weak<V>>>,
}

impl<K: Ord, V: ?Sized> SharedCache<K, V> {
    pub const fn new() -> Self {
        Self { map: Mutex::new(BTreeMap::new()) }
    }

    /// The live value for `key`, or the one `build` makes (built without the lock held; if
    /// another thread built one meanwhile, that one is returned and this one dropped).
    pub fn get_or_try_build<E>(
        &self,
        key: K,
        build: impl FnOnce() -> std::result::Result<Arc<V>, E>,
    ) -> std::result::Result<Arc<V>, E> {
        if let Some(v) = self.lock().get(&key).and_then(Weak::upgrade) {
            return Ok(v);
        }
        let built = build()?;
        let mut map = self.lock();
        if let Some(v) = map.get(&key).and_then(Weak::upgrade) {
            return Ok(v);
        }
        map.retain(|_, w| w.strong_count() > 0);
        map.insert(key, Arc::downgrade(&built));
        Ok(built)
    }

    /// `get_or_try_build` for a `build` that cannot fail.
    pub fn get_or_build(&self, key: K, build: impl FnOnce() -> Arc<V>) -> Arc<V> {
        match self.get_or_try_build(key, || Ok::<_, Infallible>(build())) {
            Ok(v) => v,
            Err(never) => match never {},
        }
    }

    fn lock(&self) -> MutexGuard<'_, BTreeMap<K, Weak<V>>> {
        // A poisoned lock only means a panic elsewhere while it was held; the map stays valid.
        self.map.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl<K: Ord, V: ?Sized> Default for SharedCache<K, V> {
    fn default() -> Self {
        Self::new()
    }
}
