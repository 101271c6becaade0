//! Actor and critic networks: the MLP of continuous-control PPO, the Gym-microRTS CNN and the
//! gridnet.

use jointppo_policy::cnn::TrunkSizes;
use jointppo_policy::network::{Activation, NetworkConfig};
use jointppo_policy::space::DiscreteSpace;
use tch::nn::{self, Module};
use tch::Tensor;

use super::distributions::head_logits;
use super::gridnet::Gridnet;
use super::init::{linear, orthogonal_4d};

fn mlp(
    p: &nn::Path,
    inputs: usize,
    hidden: &[usize],
    act: Activation,
    outputs: usize,
    gain: f64,
) -> nn::Sequential {
    let mut seq = nn::seq();
    let mut width = inputs;
    for (i, &h) in hidden.iter().enumerate() {
        seq = seq.add(linear(p / i.to_string(), width, h, 2f64.sqrt()));
        seq = match act {
            Activation::Tanh => seq.add_fn(|x| x.tanh()),
            Activation::Relu => seq.add_fn(|x| x.relu()),
        };
        width = h;
    }
    seq.add(linear(p / hidden.len().to_string(), width, outputs, gain))
}

/// The Gym-microRTS trunk, from `[B, C*H*W]` to `[B, 256]`.
fn cnn_trunk(p: &nn::Path, [c, h, w]: [usize; 3]) -> nn::Sequential {
    let conv = |p: nn::Path, i: usize, o: usize, k: i64, stride: i64| {
        let cfg = nn::ConvConfig {
            stride,
            bs_init: nn::Init::Const(0.0),
            ..Default::default()
        };
        let conv = nn::conv2d(p, i as i64, o as i64, k, cfg);
        orthogonal_4d(&conv.ws, 2f64.sqrt());
        conv
    };
    let flat = TrunkSizes::new([c, h, w]).flat();
    let shape = [-1, c as i64, h as i64, w as i64];
    nn::seq()
        .add_fn(move |x| x.view(shape))
        .add(conv(p / "conv1", c, 16, 3, 2))
        .add_fn(|x| x.relu())
        .add(conv(p / "conv2", 16, 32, 2, 1))
        .add_fn(|x| x.relu())
        .add_fn(|x| x.flatten(1, -1))
        .add(linear(p / "fc", flat, 256, 2f64.sqrt()))
        .add_fn(|x| x.relu())
}

/// Actor and critic. The actor outputs Gaussian means or concatenated logits.
#[derive(Debug)]
pub struct ActorCritic {
    body: Body,
    /// State-independent log standard deviations (continuous actions only).
    pub log_std: Option<Tensor>,
}

#[derive(Debug)]
enum Body {
    Layers(Layers),
    Gridnet(Gridnet),
}

/// The MLPs and the CNN.
#[derive(Debug)]
struct Layers {
    actor: nn::Sequential,
    critic: nn::Sequential,
    /// Shared trunk applied before both heads (the shared-critic CNN).
    trunk: Option<nn::Sequential>,
}

impl Layers {
    /// The actor's outputs and the values.
    fn forward(&self, obs: &Tensor) -> (Tensor, Tensor) {
        match &self.trunk {
            Some(trunk) => {
                let features = trunk.forward(obs);
                (
                    self.actor.forward(&features),
                    self.critic.forward(&features).squeeze_dim(1),
                )
            }
            None => (
                self.actor.forward(obs),
                self.critic.forward(obs).squeeze_dim(1),
            ),
        }
    }

    fn value(&self, obs: &Tensor) -> Tensor {
        match &self.trunk {
            Some(trunk) => self.critic.forward(&trunk.forward(obs)).squeeze_dim(1),
            None => self.critic.forward(obs).squeeze_dim(1),
        }
    }
}

impl ActorCritic {
    /// Builds the networks under `root`, initialised from torch's current random seed.
    pub fn new(
        root: &nn::Path,
        cfg: &NetworkConfig,
        obs_dim: usize,
        n_outputs: usize,
        continuous: bool,
    ) -> Self {
        let actor_gain = 0.01;
        let body = match cfg {
            NetworkConfig::Mlp { hidden, activation } => Body::Layers(Layers {
                actor: mlp(
                    &(root / "actor"),
                    obs_dim,
                    hidden,
                    *activation,
                    n_outputs,
                    actor_gain,
                ),
                critic: mlp(&(root / "critic"), obs_dim, hidden, *activation, 1, 1.0),
                trunk: None,
            }),
            NetworkConfig::Cnn {
                obs_shape,
                shared_critic,
            } => {
                let actor_trunk = cnn_trunk(&(root / "actor_trunk"), *obs_shape);
                let actor_head = linear(root / "actor_head", 256, n_outputs, actor_gain);
                let critic_head = linear(root / "critic_head", 256, 1, 1.0);
                if *shared_critic {
                    Body::Layers(Layers {
                        actor: nn::seq().add(actor_head),
                        critic: nn::seq().add(critic_head),
                        trunk: Some(actor_trunk),
                    })
                } else {
                    let critic_trunk = cnn_trunk(&(root / "critic_trunk"), *obs_shape);
                    Body::Layers(Layers {
                        actor: actor_trunk.add(actor_head),
                        critic: critic_trunk.add(critic_head),
                        trunk: None,
                    })
                }
            }
            NetworkConfig::Gridnet {
                obs_shape,
                channels,
                padded,
            } => {
                let per_cell = n_outputs / (obs_shape[1] * obs_shape[2]);
                Body::Gridnet(Gridnet::new(
                    root, *obs_shape, channels, per_cell, actor_gain, *padded,
                ))
            }
        };
        let log_std = continuous.then(|| root.zeros("log_std", &[n_outputs as i64]));
        ActorCritic { body, log_std }
    }

    /// Actor outputs `[B, n_outputs]` and values `[B]` for observations `[B, obs_dim]`.
    pub fn forward(&self, obs: &Tensor) -> (Tensor, Tensor) {
        match &self.body {
            Body::Layers(layers) => layers.forward(obs),
            Body::Gridnet(gridnet) => gridnet.forward(obs),
        }
    }

    /// The logits the heads of `space` read for the stored `actions` (`[B, K]` int64), `[B,
    /// n_logits]`, and values `[B]`: `head_logits` of [`ActorCritic::forward`]'s outputs. The
    /// gridnet computes only those, its other cells' logits of the later heads never (the
    /// same values, a fraction of the work of its widest layer).
    pub fn forward_heads(
        &self,
        obs: &Tensor,
        space: &DiscreteSpace,
        actions: &Tensor,
    ) -> (Tensor, Tensor) {
        match &self.body {
            Body::Layers(layers) => {
                let (actor, values) = layers.forward(obs);
                (head_logits(space, &actor, actions), values)
            }
            Body::Gridnet(gridnet) => {
                let entities = actions.narrow(1, 0, 1).squeeze_dim(1);
                gridnet.forward_chosen(obs, &entities)
            }
        }
    }

    /// Values `[B]` only.
    pub fn value(&self, obs: &Tensor) -> Tensor {
        match &self.body {
            Body::Layers(layers) => layers.value(obs),
            Body::Gridnet(gridnet) => gridnet.value(obs),
        }
    }
}
