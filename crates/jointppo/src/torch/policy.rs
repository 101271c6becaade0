//! The policy: an [`ActorCritic`] network with its action distribution, for acting (sampled or
//! greedy) and for evaluating stored actions during training.

use jointppo_policy::container::{Checkpoint, NamedArray};
use jointppo_policy::distributions::{
    categorical_log_prob_rows, categorical_sample, check_actions_finite, check_log_std,
    gaussian_log_prob_rows, gaussian_sample,
};
use jointppo_policy::network::NetworkConfig;
use jointppo_policy::plain_mlp::PlainMlp;
use jointppo_policy::rng::Rng;
use jointppo_policy::space::ActionSpace;
use tch::{nn, Device, Kind, Tensor};

use super::distributions::{
    categorical_entropy, categorical_log_prob, gaussian_entropy, gaussian_log_prob,
};
use super::network::ActorCritic;
use super::tensors::{shape_of, tensor_2d, to_vec, CopyInto};
use crate::error::{check_finite, Error, Result};
use crate::mlp_layout::MlpLayout;

/// The environment variable that, set to `libtorch`, makes training backpropagate through
/// libtorch also where the plain-Rust backward covers the network (to compare the two).
pub const BACKWARD_VAR: &str = "JOINTPPO_BACKWARD";

/// What acting on a batch of `B` observations gives.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ActOutput {
    /// `[B, n_sub]`; discrete choices as whole numbers.
    pub actions: Vec<f32>,
    /// `[B, n_sub]` log-probability of each sub-action (0 where inactive).
    pub logp: Vec<f32>,
    /// `[B, n_sub]` whether each sub-action takes part (always true for continuous actions).
    pub active: Vec<bool>,
    /// `[B, n_logits]` the mask each discrete head was sampled under (empty if continuous).
    pub head_masks: Vec<bool>,
    /// `[B]` critic values.
    pub values: Vec<f32>,
}

/// The actor-critic network in libtorch, with its action space: what training differentiates
/// (the play-only `jointppo_policy::Policy` acts with a plain-Rust copy of its actor).
pub struct TorchPolicy {
    /// The variables (parameters) of the network.
    pub vs: nn::VarStore,
    /// The actor and critic networks.
    pub net: ActorCritic,
    /// The action space the policy acts in.
    pub space: ActionSpace,
    /// Length of one observation.
    pub obs_dim: usize,
    /// Where an MLP's parameters lie in the optimiser's flat buffer.
    layout: Option<MlpLayout>,
    /// Whether training backpropagates in plain Rust; see [`TorchPolicy::plain_backward`].
    plain_backward: bool,
    /// A plain-Rust copy of an MLP's weights for acting; see [`TorchPolicy::weights_changed`].
    plain: Option<PlainMlp>,
    /// The Gaussian's log-std as acting reads it (empty for discrete actions), kept with `plain`.
    log_std: Vec<f32>,
}

impl TorchPolicy {
    /// A freshly initialised policy; the weights are fixed by `seed`.
    pub fn new(obs_dim: usize, space: ActionSpace, network: &NetworkConfig, seed: u64) -> Self {
        // Initialisation draws from torch's process-wide generator: hold it while seeding and
        // building, so agents created on several threads at once still get their seed's weights.
        static TORCH_RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _rng = TORCH_RNG
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        tch::manual_seed(seed as i64);
        let vs = nn::VarStore::new(Device::Cpu);
        let continuous = matches!(space, ActionSpace::Continuous { .. });
        let net = ActorCritic::new(&vs.root(), network, obs_dim, space.n_outputs(), continuous);
        let mut policy = TorchPolicy {
            vs,
            net,
            space,
            obs_dim,
            layout: None,
            plain_backward: continuous
                && std::env::var(BACKWARD_VAR).map_or(true, |v| v != "libtorch"),
            plain: None,
            log_std: Vec::new(),
        };
        if let NetworkConfig::Mlp { hidden, activation } = network {
            let params = policy.named_parameters();
            policy.layout = Some(MlpLayout::new(&params, hidden.len() + 1, *activation));
        }
        policy.weights_changed();
        policy
    }

    /// The layout of an MLP's parameters when training backpropagates through it in plain Rust
    /// (Gaussian MLP policies, unless `JOINTPPO_BACKWARD=libtorch` was set when the policy was
    /// built); `None`: through libtorch.
    pub fn plain_backward(&self) -> Option<&MlpLayout> {
        self.layout.as_ref().filter(|_| self.plain_backward)
    }

    /// Refreshes the plain-Rust copies acting uses (an MLP's weights, the log-std); whoever
    /// changes the weights calls it.
    pub fn weights_changed(&mut self) {
        self.log_std = self.net.log_std.as_ref().map(to_vec).unwrap_or_default();
        if let Some(layout) = &self.layout {
            self.plain = Some(layout.plain(&self.named_parameters()));
        }
    }

    /// Actor outputs `[B, n_outputs]` and values `[B]` through libtorch.
    pub fn forward_tch(&self, obs: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let _guard = tch::no_grad_guard();
        let (out, values) = self.net.forward(&tensor_2d(obs, self.obs_dim));
        (to_vec(&out), to_vec(&values))
    }

    /// Actor outputs and values by the faster of the plain-Rust copy and libtorch.
    pub fn forward(&self, obs: &[f32]) -> (Vec<f32>, Vec<f32>) {
        match &self.plain {
            Some(plain) if plain.worth_it(obs.len() / self.obs_dim) => plain.forward(obs),
            _ => self.forward_tch(obs),
        }
    }

    /// The trainable tensors by name, in name order (the order Adam's moments follow).
    pub fn named_parameters(&self) -> Vec<(String, Tensor)> {
        let mut vars: Vec<(String, Tensor)> = self.vs.variables().into_iter().collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        vars
    }

    /// A copy of every parameter, for checkpoints and for publishing to samplers.
    pub fn parameter_arrays(&self) -> Vec<NamedArray> {
        self.named_parameters()
            .iter()
            .map(|(name, t)| (name.clone(), shape_of(t), to_vec(t)))
            .collect()
    }

    /// Overwrites every parameter with the array of the same name in `source`.
    pub fn load_parameters(&mut self, source: &Checkpoint) -> Result<()> {
        for (name, t) in self.named_parameters() {
            source.copy_into(&name, &t)?;
        }
        self.weights_changed();
        check_log_std(&self.log_std).map_err(|reason| Error::checkpoint(&source.path, reason))
    }

    /// Acts on row-major observations (already normalised). Samples with `rng`, or acts
    /// greedily (Gaussian mean, most likely legal choice) without it.
    pub fn act(&self, obs: &[f32], masks: &[bool], rng: Option<&mut Rng>) -> Result<ActOutput> {
        let (out, values) = self.forward(obs);
        match &self.space {
            ActionSpace::Continuous { .. } => {
                let log_std = &self.log_std;
                let actions = match rng {
                    Some(rng) => gaussian_sample(&out, log_std, rng),
                    None => out.clone(),
                };
                check_actions_finite(&actions)?;
                Ok(ActOutput {
                    logp: gaussian_log_prob_rows(&out, log_std, &actions),
                    active: vec![true; actions.len()],
                    actions,
                    head_masks: Vec::new(),
                    values,
                })
            }
            ActionSpace::Discrete(space) => {
                let sample = categorical_sample(space, &out, masks, rng)?;
                let logp = categorical_log_prob_rows(space, &out, &sample);
                // An infinite logit is chosen, but has no finite log-probability to train on.
                check_finite("log-probabilities of the actions computed from obs", &logp)?;
                Ok(ActOutput {
                    logp,
                    actions: sample.actions.iter().map(|&a| a as f32).collect(),
                    active: sample.active,
                    head_masks: sample.head_masks,
                    values,
                })
            }
        }
    }

    /// Critic values of row-major observations (already normalised).
    pub fn values(&self, obs: &[f32]) -> Vec<f32> {
        match &self.plain {
            Some(plain) if plain.worth_it(obs.len() / self.obs_dim) => plain.forward(obs).1,
            _ => {
                let _guard = tch::no_grad_guard();
                to_vec(&self.net.value(&tensor_2d(obs, self.obs_dim)))
            }
        }
    }

    /// Differentiable `(log-probs [B, K], entropy [B], values [B])` of stored actions, for
    /// losses written with tensors (the textbook loss tests/objective.rs compares against).
    /// `actions` is `[B, K]` float; `head_masks` `[B, n_logits]` bool (discrete only);
    /// `active` `[B, K]` float 0/1.
    pub fn evaluate(
        &self,
        obs: &Tensor,
        actions: &Tensor,
        head_masks: Option<&Tensor>,
        active: &Tensor,
    ) -> (Tensor, Tensor, Tensor) {
        match (&self.space, head_masks) {
            (ActionSpace::Discrete(space), Some(masks)) => {
                let idx = actions.to_kind(Kind::Int64);
                let (out, values) = self.net.forward_heads(obs, space, &idx);
                (
                    categorical_log_prob(space, &out, masks, &idx, active),
                    categorical_entropy(space, &out, masks, active),
                    values,
                )
            }
            _ => {
                let (out, values) = self.net.forward(obs);
                let log_std = self
                    .net
                    .log_std
                    .as_ref()
                    .expect("continuous policies have a log-std");
                (
                    gaussian_log_prob(&out, log_std, actions),
                    gaussian_entropy(log_std, out.size()[0]),
                    values,
                )
            }
        }
    }
}
