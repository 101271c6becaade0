//! Actor and critic networks: the MLP of continuous-control PPO, the Gym-microRTS CNN and the
//! gridnet.

use jointppo_policy::cnn::TrunkSizes;
use jointppo_policy::network::{Activation, NetworkConfig, GRIDNET_CRITIC_HIDDEN};
use jointppo_policy::space::DiscreteSpace;
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

use super::distributions::head_logits;
use super::gridnet::{gridnet, CellHead};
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
    actor: nn::Sequential,
    critic: nn::Sequential,
    /// Shared trunk applied before both heads (shared-critic CNN, the gridnet's encoder).
    trunk: Option<nn::Sequential>,
    /// The gridnet's last layer, after `actor` (the rest of its decoder).
    cells: Option<CellHead>,
    /// State-independent log standard deviations (continuous actions only).
    pub log_std: Option<Tensor>,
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
        let mut cells = None;
        let (actor, critic, trunk) = match cfg {
            NetworkConfig::Mlp { hidden, activation } => (
                mlp(
                    &(root / "actor"),
                    obs_dim,
                    hidden,
                    *activation,
                    n_outputs,
                    actor_gain,
                ),
                mlp(&(root / "critic"), obs_dim, hidden, *activation, 1, 1.0),
                None,
            ),
            NetworkConfig::Cnn {
                obs_shape,
                shared_critic,
            } => {
                let actor_trunk = cnn_trunk(&(root / "actor_trunk"), *obs_shape);
                let actor_head = linear(root / "actor_head", 256, n_outputs, actor_gain);
                let critic_head = linear(root / "critic_head", 256, 1, 1.0);
                if *shared_critic {
                    (
                        nn::seq().add(actor_head),
                        nn::seq().add(critic_head),
                        Some(actor_trunk),
                    )
                } else {
                    let critic_trunk = cnn_trunk(&(root / "critic_trunk"), *obs_shape);
                    (
                        actor_trunk.add(actor_head),
                        critic_trunk.add(critic_head),
                        None,
                    )
                }
            }
            NetworkConfig::Gridnet {
                obs_shape,
                channels,
            } => {
                let per_cell = n_outputs / (obs_shape[1] * obs_shape[2]);
                let (encoder, decoder, head) =
                    gridnet(root, *obs_shape, channels, per_cell, actor_gain);
                cells = Some(head);
                let features = *channels.last().expect("validated: at least one block");
                let critic = nn::seq()
                    .add_fn(|x| x.mean_dim([2i64, 3].as_slice(), false, Kind::Float))
                    .add(linear(
                        root / "critic" / 0,
                        features,
                        GRIDNET_CRITIC_HIDDEN,
                        2f64.sqrt(),
                    ))
                    .add_fn(|x| x.relu())
                    .add(linear(root / "critic" / 1, GRIDNET_CRITIC_HIDDEN, 1, 1.0));
                (decoder, critic, Some(encoder))
            }
        };
        let log_std = continuous.then(|| root.zeros("log_std", &[n_outputs as i64]));
        ActorCritic {
            actor,
            critic,
            trunk,
            cells,
            log_std,
        }
    }

    /// Actor outputs `[B, n_outputs]` and values `[B]` for observations `[B, obs_dim]`.
    pub fn forward(&self, obs: &Tensor) -> (Tensor, Tensor) {
        let (actor, values) = self.actor_features(obs);
        match &self.cells {
            Some(cells) => (cells.all(&actor), values),
            None => (actor, values),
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
        let (actor, values) = self.actor_features(obs);
        let logits = match &self.cells {
            Some(cells) => cells.chosen(&actor, &actions.narrow(1, 0, 1).squeeze_dim(1)),
            None => head_logits(space, &actor, actions),
        };
        (logits, values)
    }

    /// The actor's output before the gridnet's last layer (everything, for other networks),
    /// and the values.
    fn actor_features(&self, obs: &Tensor) -> (Tensor, Tensor) {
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

    /// Values `[B]` only.
    pub fn value(&self, obs: &Tensor) -> Tensor {
        match &self.trunk {
            Some(trunk) => self.critic.forward(&trunk.forward(obs)).squeeze_dim(1),
            None => self.critic.forward(obs).squeeze_dim(1),
        }
    }
}
