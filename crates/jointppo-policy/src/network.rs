//! The network architectures a policy may have (the config's `[network]` table): the MLP of
//! continuous-control PPO and the Gym-microRTS CNN. The libtorch networks are in the core
//! (`jointppo::network`); the plain-Rust forward passes for acting are [`crate::plain_mlp`]
//! and [`crate::cnn`].

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Hidden-layer activation of the MLPs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Activation {
    #[default]
    Tanh,
    Relu,
}

/// The network architecture.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum NetworkConfig {
    /// Separate actor and critic MLPs (no parameter sharing), orthogonally initialised.
    Mlp {
        #[serde(default = "default_hidden")]
        hidden: Vec<usize>,
        #[serde(default)]
        activation: Activation,
    },
    /// Conv(3x3, stride 2, 16) ReLU, Conv(2x2, 32) ReLU, Linear(256) ReLU over `[C, H, W]`
    /// observations (Huang et al.'s Gym-microRTS agent); heads for the actor and the critic.
    Cnn {
        /// `[channels, height, width]` of one observation, stored row-major.
        obs_shape: [usize; 3],
        /// Critic on the actor's trunk (true) or on a trunk of its own (false).
        #[serde(default)]
        shared_critic: bool,
    },
}

fn default_hidden() -> Vec<usize> {
    vec![64, 64]
}

impl Default for NetworkConfig {
    fn default() -> Self {
        NetworkConfig::Mlp {
            hidden: default_hidden(),
            activation: Activation::Tanh,
        }
    }
}

impl NetworkConfig {
    /// Checks the architecture against the observation size, at key path `path`.
    pub fn validate(&self, path: &str, obs_dim: usize) -> Result<()> {
        match self {
            NetworkConfig::Mlp { hidden, .. } => {
                if let Some(i) = hidden.iter().position(|&h| h == 0) {
                    return Err(Error::config(
                        format!("{path}.hidden[{i}]"),
                        "must be at least 1",
                    ));
                }
            }
            NetworkConfig::Cnn { obs_shape, .. } => {
                let [c, h, w] = *obs_shape;
                if c * h * w != obs_dim {
                    return Err(Error::config(
                        format!("{path}.obs_shape"),
                        format!(
                            "{c}x{h}x{w} = {} is not the observation size {obs_dim}",
                            c * h * w
                        ),
                    ));
                }
                if h < 4 || w < 4 {
                    return Err(Error::config(
                        format!("{path}.obs_shape"),
                        "height and width must be at least 4 for the two convolutions",
                    ));
                }
            }
        }
        Ok(())
    }
}
