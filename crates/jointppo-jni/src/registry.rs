//! Live agents by handle, in the registry both bridges share (`jointppo_bridge::Registry`):
//! Java holds a number, never a pointer, so a closed or made-up handle is an
//! `IllegalStateException`, not a use-after-free. Each agent has its own lock, so agents on
//! different Java threads run in parallel; an agent whose call panicked is refused afterwards.

use jointppo::Agent;
use jointppo_bridge::Registry;

use crate::error::{BridgeError, Result};

static AGENTS: Registry<Agent> = Registry::new();

/// Registers `agent`; returns its handle (never 0, never reused).
pub fn insert(agent: Agent) -> Result<i64> {
    let id = AGENTS.insert(agent)?;
    i64::try_from(id).map_err(|_| BridgeError::Handle(jointppo_bridge::HandleError::Exhausted))
}

/// Runs `f` on the agent behind `handle`, holding only that agent's lock.
pub fn with_agent<T>(handle: i64, f: impl FnOnce(&mut Agent) -> Result<T>) -> Result<T> {
    AGENTS.with(id(handle)?, f)
}

/// Drops the agent behind `handle` (once a call still running on it has finished).
pub fn remove(handle: i64) -> Result<()> {
    Ok(AGENTS.remove(id(handle)?)?)
}

fn id(handle: i64) -> Result<u64> {
    u64::try_from(handle)
        .map_err(|_| BridgeError::Handle(jointppo_bridge::HandleError::NotLive(handle as u64)))
}
