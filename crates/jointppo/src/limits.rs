//! What an agent of a config will take from the machine, estimated before anything is
//! allocated, and the limits a config is checked against: memory (by default half of the
//! machine's physical memory, `jointppo_policy::memory`; `memory_limit_mb` sets another) and
//! libtorch's thread count. A config past them is refused with the estimate, instead of the
//! process dying in an allocator or in libgomp.

use jointppo_policy::network::{NetworkConfig, GRIDNET_CRITIC_HIDDEN};
use jointppo_policy::space::ActionSpace;

/// Bytes an agent needs, by what needs them (estimates, as `f64` so that absurd configs do not
/// overflow the arithmetic).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MemoryEstimate {
    /// The rollout buffer: `num_envs x num_steps` steps.
    pub rollout: f64,
    /// Parameters with their gradients, Adam's moments, the acting copy and an update's
    /// snapshot.
    pub networks: f64,
    /// One minibatch's gathered rows and activations, forward and backward.
    pub minibatch: f64,
}

impl MemoryEstimate {
    /// Bytes of all three together.
    pub fn total(&self) -> f64 {
        self.rollout + self.networks + self.minibatch
    }

    /// Estimates an agent of `num_envs x num_steps` steps per rollout in `num_minibatches`.
    pub fn of(
        network: &NetworkConfig,
        obs_dim: usize,
        space: &ActionSpace,
        num_envs: usize,
        num_steps: usize,
        num_minibatches: usize,
    ) -> Self {
        let (d, k, l) = (
            obs_dim as f64,
            space.n_sub() as f64,
            space.n_logits() as f64,
        );
        let outputs = space.n_outputs() as f64;
        let batch = num_envs as f64 * num_steps as f64;
        // Per step: f32 observations, actions, log-probs, values, rewards, bootstrap values;
        // byte flags for active heads, head masks, terminated, truncated.
        let per_step = 4.0 * (d + 2.0 * k + 3.0) + k + l + 2.0;
        let (params, widths) = network_size(network, d, outputs);
        let minibatch = batch / num_minibatches.max(1) as f64;
        MemoryEstimate {
            rollout: batch * per_step,
            networks: 4.0 * params * 8.0,
            minibatch: minibatch * (per_step + 4.0 * 3.0 * widths),
        }
    }
}

/// Parameters of the actor and critic, and the activations one row has in them.
fn network_size(network: &NetworkConfig, obs_dim: f64, outputs: f64) -> (f64, f64) {
    let dense = |sizes: &[f64]| -> (f64, f64) {
        let params = sizes.windows(2).map(|w| (w[0] + 1.0) * w[1]).sum();
        (params, sizes.iter().sum())
    };
    match network {
        NetworkConfig::Mlp { hidden, .. } => {
            let hidden: Vec<f64> = hidden.iter().map(|&h| h as f64).collect();
            let layers = |out: f64| [&[obs_dim][..], &hidden, &[out]].concat();
            let (actor, actor_widths) = dense(&layers(outputs));
            let (critic, critic_widths) = dense(&layers(1.0));
            (actor + critic + outputs, actor_widths + critic_widths)
        }
        NetworkConfig::Cnn {
            obs_shape,
            shared_critic,
        } => {
            let [c, h, w] = obs_shape.map(|x| x as f64);
            let (h1, w1) = (
                ((h - 3.0) / 2.0).floor() + 1.0,
                ((w - 3.0) / 2.0).floor() + 1.0,
            );
            let (h2, w2) = (h1 - 1.0, w1 - 1.0);
            let trunk =
                16.0 * (9.0 * c + 1.0) + 32.0 * (64.0 + 1.0) + (32.0 * h2 * w2 + 1.0) * 256.0;
            let trunk_widths = obs_dim + 16.0 * h1 * w1 + 32.0 * h2 * w2 + 256.0;
            let trunks = if *shared_critic { 1.0 } else { 2.0 };
            let heads = 257.0 * (outputs + 1.0);
            (
                trunks * trunk + heads,
                trunks * trunk_widths + outputs + 1.0,
            )
        }
        NetworkConfig::Gridnet {
            obs_shape,
            channels,
            ..
        } => {
            let [c, h, w] = obs_shape.map(|x| x as f64);
            let per_cell = outputs / (h * w);
            let (mut params, mut widths, mut cells) = (0.0, obs_dim, h * w);
            let mut inputs = c;
            // Each encoder block's convolution at the cells it sees, its pooled map at a
            // quarter of them; the decoder's blocks mirror these (out to in channels), the
            // one mirroring the first ending in `per_cell` channels.
            for (i, &out) in channels.iter().enumerate() {
                let out = out as f64;
                let back = if i == 0 { per_cell } else { inputs };
                params += (9.0 * inputs + 1.0) * out + (9.0 * out + 1.0) * back;
                widths += 2.0 * out * cells * 1.25;
                cells = (cells / 4.0).ceil();
                inputs = out;
            }
            let hidden = GRIDNET_CRITIC_HIDDEN as f64;
            params += (inputs + 1.0) * hidden + hidden + 1.0;
            (params, widths + outputs * 4.0)
        }
    }
}

/// The most libtorch threads a config may ask for: four per core of this machine.
pub fn max_torch_threads() -> usize {
    4 * std::thread::available_parallelism().map_or(1, |n| n.get())
}
