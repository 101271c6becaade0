//! Handles for Java: a `long` that is an id of the shared registry ([`Registry`]), never an
//! address, so a closed or made-up handle is an `IllegalStateException`, not a use-after-free.
//! Each object has its own lock, so objects on different Java threads run in parallel; one
//! whose call panicked is refused afterwards.

use jni::sys::jlong;

use super::error::{Error, Result};
use crate::registry::{HandleError, Registry};

/// Live objects of type `T` behind Java handles; `what` names them in errors.
pub struct Handles<T> {
    registry: Registry<T>,
    what: &'static str,
}

impl<T> Handles<T> {
    /// An empty table; `what` names the handles in errors (e.g. "policy").
    pub const fn new(what: &'static str) -> Self {
        Handles {
            registry: Registry::new(),
            what,
        }
    }

    fn error(&self, error: HandleError) -> Error {
        Error::Handle {
            what: self.what,
            error,
        }
    }

    fn id(&self, handle: jlong) -> Result<u64> {
        u64::try_from(handle).map_err(|_| self.error(HandleError::NotLive(handle as u64)))
    }

    /// Registers `object`; returns its handle (never 0, never reused).
    pub fn insert(&self, object: T) -> Result<jlong> {
        let id = self.registry.insert(object).map_err(|e| self.error(e))?;
        jlong::try_from(id).map_err(|_| self.error(HandleError::Exhausted))
    }

    /// Drops the object behind `handle` (once a call still running on it has finished).
    pub fn remove(&self, handle: jlong) -> Result<()> {
        let id = self.id(handle)?;
        self.registry.remove(id).map_err(|e| self.error(e))
    }

    /// Runs `f` on the object behind `handle`, holding only that object's lock.
    pub fn with<R>(&self, handle: jlong, f: impl FnOnce(&mut T) -> Result<R>) -> Result<R> {
        let id = self.id(handle)?;
        self.registry
            .with(id, |object| Ok(f(object)))
            .map_err(|e: HandleError| self.error(e))?
    }
}
