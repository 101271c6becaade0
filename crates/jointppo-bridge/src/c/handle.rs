//! Handles for C: ids issued by the shared registry ([`Registry`]), never
//! addresses, so a freed handle, a double free or a made-up value is `JP_ERR_INVALID_HANDLE`
//! and never dereferenced. (The one thing not detected is a made-up value that happens to
//! equal the id of a live object: that is then a valid handle to that object.) An object whose
//! call panicked is refused afterwards (`JP_ERR_INTERNAL`), but can be freed.

use std::marker::PhantomData;

use super::args;
use super::error::{Error, Result, JP_ERR_INTERNAL, JP_ERR_INVALID_HANDLE};
use crate::registry::{HandleError, Registry};

/// Live objects of type `T`, seen from C as `H*` (an opaque type); `what` names them in errors.
pub struct Handles<T, H> {
    registry: Registry<T>,
    what: &'static str,
    _handle: PhantomData<fn() -> H>,
}

impl<T, H> Handles<T, H> {
    /// An empty table; `what` names the handles in errors (e.g. "policy").
    pub const fn new(what: &'static str) -> Self {
        Handles {
            registry: Registry::new(),
            what,
            _handle: PhantomData,
        }
    }

    fn error(&self, e: HandleError) -> Error {
        let code = match e {
            HandleError::NotLive(_) => JP_ERR_INVALID_HANDLE,
            HandleError::Poisoned(_) | HandleError::Exhausted => JP_ERR_INTERNAL,
        };
        Error::new(code, format!("{} {e}", self.what))
    }

    fn id(&self, handle: *const H) -> Result<u64> {
        if handle.is_null() {
            return Err(args::null(self.what));
        }
        Ok(handle.addr() as u64)
    }

    /// Registers `object` and returns its new handle.
    pub fn insert(&self, object: T) -> Result<*mut H> {
        let id = self.registry.insert(object).map_err(|e| self.error(e))?;
        let addr = usize::try_from(id).map_err(|_| self.error(HandleError::Exhausted))?;
        Ok(std::ptr::without_provenance_mut(addr))
    }

    /// Unregisters the object of `handle`. It is dropped now, or when a call that another
    /// thread is making with it returns.
    pub fn remove(&self, handle: *mut H) -> Result<()> {
        let id = self.id(handle)?;
        self.registry.remove(id).map_err(|e| self.error(e))
    }

    /// Runs `f` on the object of `handle`, holding its lock: calls on one object are serialised.
    pub fn with<R>(&self, handle: *const H, f: impl FnOnce(&mut T) -> Result<R>) -> Result<R> {
        let id = self.id(handle)?;
        self.registry
            .with(id, |object| Ok(f(object)))
            .map_err(|e: HandleError| self.error(e))?
    }
}
