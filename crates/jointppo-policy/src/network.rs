//! The network architectures a policy may have (the config's `[network]` table): the MLP of
//! continuous-control PPO, the Gym-microRTS CNN and the map-size-free gridnet. The libtorch
//! networks are in the core (`jointppo::torch::network`); the plain-Rust forward passes for acting
//! are [`crate::plain_mlp`], [`crate::cnn`] and [`crate::gridnet`].

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::space::ActionSpace;

/// Hidden-layer activation of the MLPs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Activation {
    /// Hyperbolic tangent (the default).
    #[default]
    Tanh,
    /// Rectified linear unit.
    Relu,
}

/// The network architecture.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum NetworkConfig {
    /// Separate actor and critic MLPs (no parameter sharing), orthogonally initialised.
    Mlp {
        /// Widths of the hidden layers.
        #[serde(default = "default_hidden")]
        hidden: Vec<usize>,
        /// Activation after each hidden layer.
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
    /// A fully convolutional encoder-decoder over `[C, H, W]` observations, as Gym-μRTS's
    /// gridnet: per block a 3x3 convolution (padding 1), a 3x3 max-pool at stride 2 (padding 1)
    /// and ReLU; then as many 3x3 transposed convolutions at stride 2 back up, cropped to `H x
    /// W`, giving each cell the entity head's logit and its own logits of the later heads (the
    /// action space needs `per_entity_logits`). The critic is a 2-layer MLP on the encoder's
    /// features averaged over space. No weight depends on `H` or `W`, so one model plays any
    /// map size ([`crate::Policy::for_map`]).
    Gridnet {
        /// `[channels, height, width]` of one observation (of the map trained on), row-major.
        obs_shape: [usize; 3],
        /// Output channels of the encoder's convolutions, in order (the decoder mirrors them).
        #[serde(default = "default_gridnet_channels")]
        channels: Vec<usize>,
        /// The observations are maps of several sizes, each zero-padded at its bottom and
        /// right to `obs_shape` (training on several maps at once): every sample is read at
        /// its own extent, the rows and columns up to its last nonzero cell, exactly as if it
        /// were unpadded. Off, an all-zero row or column is read as part of the map.
        #[serde(default)]
        padded: bool,
    },
}

fn default_gridnet_channels() -> Vec<usize> {
    vec![32, 64, 128, 256]
}

/// Width of the gridnet critic's hidden layer.
pub const GRIDNET_CRITIC_HIDDEN: usize = 128;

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
                check_shape(path, *obs_shape, obs_dim)?;
                let [_, h, w] = *obs_shape;
                if h < 4 || w < 4 {
                    return Err(Error::config(
                        format!("{path}.obs_shape"),
                        "height and width must be at least 4 for the two convolutions",
                    ));
                }
            }
            NetworkConfig::Gridnet {
                obs_shape,
                channels,
                ..
            } => {
                check_shape(path, *obs_shape, obs_dim)?;
                if channels.is_empty() {
                    return Err(Error::config(
                        format!("{path}.channels"),
                        "needs at least one convolution",
                    ));
                }
                if let Some(i) = channels.iter().position(|&c| c == 0) {
                    return Err(Error::config(
                        format!("{path}.channels[{i}]"),
                        "must be at least 1",
                    ));
                }
                // Past 1x1 a block halves nothing but its decoder still doubles: bound the
                // decoder's map (else a long `channels` asks for a map of 2^blocks cells a side).
                let [_, h, w] = *obs_shape;
                let decoded = |side: usize| {
                    let encoded = channels.iter().fold(side, |s, _| s.div_ceil(2));
                    channels
                        .iter()
                        .try_fold(encoded, |s, _| s.checked_mul(2))
                        .filter(|&d| d <= 4 * side)
                };
                if decoded(h).is_none() || decoded(w).is_none() {
                    return Err(Error::config(
                        format!("{path}.channels"),
                        format!(
                            "{} blocks decode a {h}x{w} map to more than 4 times its side; use fewer blocks for a map this small",
                            channels.len()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Checks that the network can give `action`'s outputs: the gridnet needs a discrete
    /// space with `per_entity_logits` whose entities are the cells; the CNN a discrete space.
    pub fn validate_action(&self, path: &str, action: &ActionSpace) -> Result<()> {
        match (self, action) {
            (NetworkConfig::Mlp { .. }, _) => Ok(()),
            (NetworkConfig::Cnn { .. }, ActionSpace::Discrete(_)) => Ok(()),
            (NetworkConfig::Gridnet { obs_shape, .. }, ActionSpace::Discrete(d)) => {
                let cells = obs_shape[1] * obs_shape[2];
                if !d.per_entity_logits || d.heads[0] != cells {
                    return Err(Error::config(
                        format!("{path}.kind"),
                        format!(
                            "the gridnet gives logits per cell: it needs action.autoregressive and action.per_entity_logits with heads[0] = {cells} cells (got heads[0] = {}, per_entity_logits = {})",
                            d.heads[0], d.per_entity_logits
                        ),
                    ));
                }
                Ok(())
            }
            (_, ActionSpace::Continuous { .. }) => Err(Error::config(
                format!("{path}.kind"),
                "the CNN and the gridnet are for discrete (microRTS-style) actions",
            )),
        }
    }
}

fn check_shape(path: &str, [c, h, w]: [usize; 3], obs_dim: usize) -> Result<()> {
    if c.checked_mul(h).and_then(|x| x.checked_mul(w)) != Some(obs_dim) {
        return Err(Error::config(
            format!("{path}.obs_shape"),
            format!("{c}x{h}x{w} is not the observation size {obs_dim}"),
        ));
    }
    Ok(())
}
