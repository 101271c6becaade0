//! jointppo-policy: acting with a trained jointppo policy in plain Rust, without libtorch.
//!
//! [`Policy::load`] reads a policy file (what `jointppo export` writes; see [`policy`]) or a
//! full jointppo checkpoint and acts on any number of rows: sampled ([`Policy::act`]) or greedy
//! ([`Policy::act_greedy`]), masks applied, observations normalised as the agent that trained
//! it did. The training library (`jointppo`) builds on this crate: it owns the pieces both need
//! (action spaces, network configs, the observation normaliser, the random stream, the
//! slice-level distributions, the plain-Rust MLP, the safetensors container), and the core
//! re-exports them under their old paths.

#![warn(missing_docs)]

pub mod cnn;
pub mod container;
pub mod distributions;
pub mod error;
pub mod gridnet;
pub mod memory;
pub mod network;
pub mod normalize;
pub mod plain_mlp;
pub mod policy;
pub mod rng;
pub mod space;
mod vectorise;

pub use error::{Error, Result};
pub use policy::{Policy, PolicyMeta};
pub use space::ActionSpace;
