//! `JpAgent*` handles, in the bridge's handle table over the shared registry
//! (`jointppo_bridge::c::handle`): ids, never addresses, so a freed handle, a double free or
//! a made-up value is `JP_ERR_INVALID_HANDLE` and never dereferenced; an agent whose call
//! panicked is refused afterwards (`JP_ERR_INTERNAL`), but can be freed.

use jointppo_bridge::c::error::Result;
use jointppo_bridge::c::handle::Handles;

/// A PPO agent, opaque to C: only ever seen as a `JpAgent*` handle.
pub struct Agent {
    _opaque: [u8; 0],
}

static AGENTS: Handles<jointppo::Agent, Agent> = Handles::new("agent");

/// Registers `agent` and returns its new handle.
pub fn insert(agent: jointppo::Agent) -> Result<*mut Agent> {
    AGENTS.insert(agent)
}

/// Unregisters the agent of `handle`. It is dropped now, or when a call that another thread is
/// making with it returns.
pub fn remove(handle: *mut Agent) -> Result<()> {
    AGENTS.remove(handle)
}

/// Runs `f` on the agent of `handle`, holding its lock: calls on one agent are serialised.
pub fn with_agent<R>(
    handle: *const Agent,
    f: impl FnOnce(&mut jointppo::Agent) -> Result<R>,
) -> Result<R> {
    AGENTS.with(handle, f)
}
