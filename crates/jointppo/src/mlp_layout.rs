//! The MLP actor-critic's layout in the optimiser's flat parameter buffer ([`MlpLayout`]), and
//! the plain-Rust copy of its weights acting uses ([`PlainMlp`], from `jointppo-policy`, which
//! also owns the layers and the activations); training's minibatch forward and backward over
//! the same layout are in [`crate::mlp_grad`].

use std::ops::Range;

use jointppo_policy::network::Activation;
use jointppo_policy::plain_mlp::{Layer, PlainMlp};
use tch::Tensor;

use crate::torch::tensors::to_vec;

/// Where an MLP policy's parameters lie in the buffer that concatenates its named parameters
/// in order (the buffer [`crate::optim::Adam`] holds, when given them in that order).
#[derive(Clone, Debug)]
pub struct MlpLayout {
    pub(crate) actor: Vec<Layer>,
    pub(crate) critic: Vec<Layer>,
    /// The Gaussian's log-std (continuous actions only).
    pub(crate) log_std: Option<Range<usize>>,
    pub(crate) activation: Activation,
    pub(crate) n_params: usize,
}

impl MlpLayout {
    /// The layout of `{actor,critic}.{i}.{weight,bias}` (and `log_std`) in `params` (a policy's
    /// named parameters, see `torch::network`) with `n_layers` linear layers each.
    pub fn new(params: &[(String, Tensor)], n_layers: usize, activation: Activation) -> Self {
        let mut offsets = Vec::with_capacity(params.len());
        let mut at = 0;
        for (name, t) in params {
            offsets.push((name.as_str(), at, t.size()));
            at += t.numel();
        }
        let find = |name: String| {
            offsets
                .iter()
                .find(|(n, ..)| *n == name)
                .map(|(_, at, size)| (*at, size))
                .unwrap_or_else(|| panic!("an MLP policy has the parameter {name}"))
        };
        let layers = |net: &str| -> Vec<Layer> {
            (0..n_layers)
                .map(|i| {
                    let (weight, size) = find(format!("{net}.{i}.weight"));
                    Layer {
                        weight,
                        bias: find(format!("{net}.{i}.bias")).0,
                        inputs: size[1] as usize,
                        outputs: size[0] as usize,
                    }
                })
                .collect()
        };
        let log_std = offsets
            .iter()
            .find(|(n, ..)| *n == "log_std")
            .map(|(_, at, size)| *at..*at + size[0] as usize);
        MlpLayout {
            actor: layers("actor"),
            critic: layers("critic"),
            log_std,
            activation,
            n_params: at,
        }
    }

    /// Width of the observations the network reads.
    pub fn obs_dim(&self) -> usize {
        self.actor[0].inputs
    }

    /// The number of floats in the flat parameter buffer.
    pub fn n_params(&self) -> usize {
        self.n_params
    }

    /// A plain-Rust copy of the weights of `params` (the policy's named parameters, laid out
    /// as this layout says), for acting.
    pub fn plain(&self, params: &[(String, Tensor)]) -> PlainMlp {
        PlainMlp::new(
            self.actor.clone(),
            self.critic.clone(),
            self.activation,
            params.iter().flat_map(|(_, t)| to_vec(t)).collect(),
        )
    }
}
