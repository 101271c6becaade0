//! The registry of live objects behind handles that both halves of the bridge use: ids, never
//! addresses, and one rule for an object whose call panicked (refused, but freeable).

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

/// Why a handle could not be used.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum HandleError {
    /// The id names no live object: already freed, or never issued.
    NotLive(u64),
    /// A call on the object panicked while holding it; its state may be half updated, so it is
    /// refused from then on (it can still be freed).
    Poisoned(u64),
    /// Every id has been issued once.
    Exhausted,
}

impl std::fmt::Display for HandleError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            HandleError::NotLive(id) => write!(
                f,
                "handle {id:#x} is not live (closed or freed already, or never created)"
            ),
            HandleError::Poisoned(id) => write!(
                f,
                "handle {id:#x}: an earlier call on it failed inside; its state may be inconsistent, free it"
            ),
            HandleError::Exhausted => write!(f, "handle ids are exhausted"),
        }
    }
}

impl std::error::Error for HandleError {}

struct Slots<T> {
    /// The id the next object gets; 0 is never issued (it would read as NULL).
    next: u64,
    live: BTreeMap<u64, Arc<Mutex<T>>>,
}

/// Live objects by id. Ids are never reused, so a freed, doubly freed or made-up handle is an
/// error, never a dangling access. Each object has its own lock: calls on one object are
/// serialised, calls on different objects run in parallel.
pub struct Registry<T> {
    slots: Mutex<Slots<T>>,
}

impl<T> Default for Registry<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T> Registry<T> {
    /// An empty registry (`const`, so it can be a `static`).
    pub const fn new() -> Self {
        Registry {
            slots: Mutex::new(Slots {
                next: 1,
                live: BTreeMap::new(),
            }),
        }
    }

    /// The map, also after a panic elsewhere: it is never left half updated.
    fn slots(&self) -> MutexGuard<'_, Slots<T>> {
        self.slots.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Registers `object`; returns its new id (never 0, never reused).
    pub fn insert(&self, object: T) -> Result<u64, HandleError> {
        let mut slots = self.slots();
        let id = slots.next;
        slots.next = id.checked_add(1).ok_or(HandleError::Exhausted)?;
        slots.live.insert(id, Arc::new(Mutex::new(object)));
        Ok(id)
    }

    /// Unregisters `id`. The object is dropped now, or when a call that another thread is
    /// making with it returns.
    pub fn remove(&self, id: u64) -> Result<(), HandleError> {
        // Taken out first, so that the object is dropped after the map's lock is released.
        let removed = self.slots().live.remove(&id);
        removed.map(drop).ok_or(HandleError::NotLive(id))
    }

    /// Runs `f` on the object of `id`, holding only that object's lock. An object whose lock
    /// was poisoned by a panic is refused.
    pub fn with<R, E: From<HandleError>>(
        &self,
        id: u64,
        f: impl FnOnce(&mut T) -> Result<R, E>,
    ) -> Result<R, E> {
        let shared = self
            .slots()
            .live
            .get(&id)
            .cloned()
            .ok_or(HandleError::NotLive(id))?;
        let mut object = shared.lock().map_err(|_| HandleError::Poisoned(id))?;
        f(&mut object)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn freed_and_made_up_ids_are_refused() {
        let registry = Registry::new();
        let id = registry.insert(5).unwrap();
        assert_eq!(registry.with(id, |v| Ok::<_, HandleError>(*v)), Ok(5));
        registry.remove(id).unwrap();
        assert_eq!(registry.remove(id), Err(HandleError::NotLive(id)));
        assert_eq!(
            registry.with(id + 7, |v| Ok::<_, HandleError>(*v)),
            Err(HandleError::NotLive(id + 7))
        );
        assert_ne!(registry.insert(6).unwrap(), id, "ids are not reused");
    }

    #[test]
    fn an_object_that_panicked_is_refused_but_can_be_freed() {
        let registry = Registry::new();
        let id = registry.insert(0).unwrap();
        let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            registry.with(id, |_: &mut i32| -> Result<(), HandleError> {
                panic!("inside")
            })
        }));
        assert!(caught.is_err());
        assert_eq!(
            registry.with(id, |v| Ok::<_, HandleError>(*v)),
            Err(HandleError::Poisoned(id))
        );
        registry.remove(id).unwrap();
    }
}
