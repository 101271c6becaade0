//! jointppo: PPO for compound actions, with the joint-action losses of Song, Jin, Slabaugh and
//! Lucas, *Joint action loss for proximal policy optimization* (2023).
//!
//! The [`Agent`] is the entry point: build it from a [`Config`], then `act` / `observe` in a loop.

#![warn(missing_docs)]

pub mod agent;
pub mod asynchronous;
pub mod budget;
pub mod config;
pub mod envs;
pub mod episodes;
pub mod error;
pub mod evaluate;
pub mod experience;
pub mod gae;
pub mod learner;
pub mod limits;
pub mod loss;
pub mod mlp_grad;
pub mod mlp_layout;
pub mod objective;
pub mod optim;
mod small_gemm;
pub mod stats;
pub mod torch;

pub use agent::Agent;

/// Serde for `f32` statistics that may be NaN ("not measured yet"): NaN is written as JSON
/// `null`, which JSON can hold, and read back as NaN.
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f32, s: S) -> Result<S::Ok, S::Error> {
        if v.is_nan() {
            s.serialize_none()
        } else {
            s.serialize_f32(*v)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
        Ok(Option::<f32>::deserialize(d)?.unwrap_or(f32::NAN))
    }
}
pub use config::Config;
pub use error::{Error, Result};
/// The action space [`Agent::action_space`] hands out (the play-only crate defines it).
pub use jointppo_policy::space::ActionSpace;
pub use loss::{LossConfig, LossKind, Reduction};
pub use stats::{Stats, UpdateStats};
