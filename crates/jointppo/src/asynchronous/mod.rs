//! Asynchronous PPO (Song et al.'s Algorithm 2): samplers act with a copy of the parameters and
//! push experience segments to a store; the trainer pulls batches, computes advantages with its
//! current critic, updates, and publishes versioned parameters that the samplers pick up
//! between segments. Policy lag (trainer version - the version that acted) is measured, and
//! segments older than `max_policy_lag` are dropped and counted: every entry a store accepted is
//! trained on or counted as dropped with a reason.

pub mod in_process;
pub mod memory;
pub mod params;
#[cfg(feature = "redis")]
pub mod redis_store;
pub mod sampler;
pub mod store;
pub mod trainer;

use crate::config::Config;
use crate::error::Result;

pub use crate::config::AsyncConfig;

/// Version of the segment and parameter wire formats; part of the fingerprint.
pub const WIRE_VERSION: u32 = 2;

/// What samplers and the trainer must agree on, hashed: the wire version, the spaces, the
/// network and the segment shape. Different fingerprints refuse each other.
pub fn fingerprint(cfg: &Config) -> Result<String> {
    let (obs_dim, action) = cfg.spaces()?;
    let identity = serde_json::json!({
        "wire_version": WIRE_VERSION,
        "obs_dim": obs_dim,
        "action": action,
        "network": cfg.network,
        "num_envs": cfg.num_envs,
        "segment_len": cfg.asynchronous.segment_len,
    });
    // FNV-1a over the canonical JSON: stable across builds and machines.
    let hash = identity
        .to_string()
        .bytes()
        .fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
        });
    Ok(format!("{hash:016x}"))
}
