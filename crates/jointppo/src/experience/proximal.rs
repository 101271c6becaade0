//! The proximal policy of an asynchronous update (decoupled PPO; Hilton, Cobbe and Schulman
//! 2021, "Batch size-invariance for policy optimization"). A segment acted by an older
//! parameter version starts its update already one update's KL away from the current policy,
//! so PPO's ratio to the behaviour policy is clipped from the first epoch and the update moves
//! the policy less per step than a serial one. Re-based here, the ratios are taken to the
//! policy at the update's start (the proximal one) and clipped there, and each sample carries
//! the importance weight of the proximal over the behaviour policy (capped, as V-trace caps
//! its weights): the trust region is around the current policy whatever acted.

use serde::{Deserialize, Serialize};
use tch::Kind;

use super::buffer::RolloutBuffer;
use crate::torch::tensors::{bool_2d, tensor_2d, to_vec};
use crate::torch::TorchPolicy;

/// Rows the proximal log-probs are computed in at once (the gridnet's activations of a whole
/// microRTS batch would not fit in memory together).
const CHUNK_ROWS: usize = 1024;

/// What re-basing a rollout measured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Rebased {
    /// KL(behaviour ‖ proximal) of the whole action, how far the acting policies were behind:
    /// the mean over the samples of (r − 1) − log r, r = π_proximal / π_behaviour (unbiased on
    /// samples of the behaviour policy, and never negative).
    pub behaviour_kl: f64,
    /// Mean importance weight after the cap.
    pub weight_mean: f64,
    /// Fraction of the samples whose weight the cap cut.
    pub capped_frac: f64,
}

/// Replaces the rollout's behaviour log-probs by `policy`'s (the proximal policy's) and sets
/// each sample's weight to π_proximal / π_behaviour of its whole action, capped at
/// `weight_max`.
pub fn rebase_on(policy: &TorchPolicy, rollout: &mut RolloutBuffer, weight_max: f64) -> Rebased {
    let widths = rollout.widths;
    let (k, l, obs_dim) = (widths.n_sub, widths.n_logits, widths.obs_dim);
    let c = &rollout.columns;
    let rows = c.logp.len() / k.max(1);
    let mut proximal = Vec::with_capacity(c.logp.len());
    let _guard = tch::no_grad_guard();
    for start in (0..rows).step_by(CHUNK_ROWS) {
        let end = (start + CHUNK_ROWS).min(rows);
        let masks = (l > 0).then(|| bool_2d(&c.head_masks[start * l..end * l], l));
        let (logp, _, _) = policy.evaluate(
            &tensor_2d(&c.obs[start * obs_dim..end * obs_dim], obs_dim),
            &tensor_2d(&c.actions[start * k..end * k], k),
            masks.as_ref(),
            &bool_2d(&c.active[start * k..end * k], k).to_kind(Kind::Float),
        );
        proximal.extend(to_vec(&logp));
    }
    let mut weights = Vec::with_capacity(rows);
    let (mut kl, mut capped) = (0.0, 0usize);
    for r in 0..rows {
        let row = r * k..(r + 1) * k;
        let delta: f64 = c.logp[row.clone()]
            .iter()
            .zip(&proximal[row.clone()])
            .zip(&c.active[row])
            .filter(|(_, &active)| active)
            .map(|((&behaviour, &prox), _)| (prox - behaviour) as f64)
            .sum();
        let w = delta.exp();
        kl += (w - 1.0) - delta;
        if w > weight_max {
            capped += 1;
        }
        weights.push(w.min(weight_max) as f32);
    }
    let n = rows.max(1) as f64;
    let weight_mean = weights.iter().map(|&w| w as f64).sum::<f64>() / n;
    rollout.columns.logp = proximal;
    rollout.sample_weights = weights;
    Rebased {
        behaviour_kl: kl / n,
        weight_mean,
        capped_frac: capped as f64 / n,
    }
}
