//! `JpAgent*` handles: ids issued by the shared registry (`jointppo_bridge::Registry`), never
//! addresses, so a freed handle, a double free or a made-up value is `JP_ERR_INVALID_HANDLE`
//! and never dereferenced. (The one thing not detected is a made-up value that happens to
//! equal the id of a live agent: that is then a valid handle to that agent.) An agent whose
//! call panicked is refused afterwards (`JP_ERR_INTERNAL`), but can be freed.

use jointppo_bridge::{HandleError, Registry};

use crate::args;
use crate::error::{Error, Result, JP_ERR_INTERNAL, JP_ERR_INVALID_HANDLE};

/// A PPO agent, opaque to C: only ever seen as a `JpAgent*` handle.
pub struct Agent {
    _opaque: [u8; 0],
}

static AGENTS: Registry<jointppo::Agent> = Registry::new();

impl From<HandleError> for Error {
    fn from(e: HandleError) -> Self {
        let code = match e {
            HandleError::NotLive(_) => JP_ERR_INVALID_HANDLE,
            HandleError::Poisoned(_) | HandleError::Exhausted => JP_ERR_INTERNAL,
        };
        Error::new(code, format!("agent {e}"))
    }
}

fn id(handle: *const Agent, name: &str) -> Result<u64> {
    if handle.is_null() {
        return Err(args::null(name));
    }
    Ok(handle.addr() as u64)
}

/// Registers `agent` and returns its new handle.
pub fn insert(agent: jointppo::Agent) -> Result<*mut Agent> {
    let id = AGENTS.insert(agent)?;
    let addr = usize::try_from(id).map_err(|_| Error::from(HandleError::Exhausted))?;
    Ok(std::ptr::without_provenance_mut(addr))
}

/// Unregisters the agent of `handle`. It is dropped now, or when a call that another thread is
/// making with it returns.
pub fn remove(handle: *mut Agent) -> Result<()> {
    Ok(AGENTS.remove(id(handle, "agent")?)?)
}

/// Runs `f` on the agent of `handle`, holding its lock: calls on one agent are serialised.
pub fn with_agent<R>(
    handle: *const Agent,
    f: impl FnOnce(&mut jointppo::Agent) -> Result<R>,
) -> Result<R> {
    AGENTS.with(id(handle, "agent")?, f)
}
