//! Action distributions as tensors, differentiable for training: the diagonal Gaussian
//! (continuous) and the masked multi-categorical with autoregressive entity masks (discrete).
//! Sampling, on row-major slices and seeded, is `jointppo_policy::distributions`'.

use jointppo_policy::distributions::LN_2PI;
use jointppo_policy::space::DiscreteSpace;
use tch::{Kind, Tensor};

/// What masked-out logits are replaced with: far below any real logit, finite so softmax is defined.
const MASKED_LOGIT: f64 = -1e8;

/// Per-dimension log-density `[B, K]` of `actions` under N(mean, exp(log_std)^2): the tensor
/// form of `jointppo_policy::distributions::gaussian_log_density`, kept as a second copy
/// because autograd must see the formula in tensor operations (the scalar form on `f32`
/// slices serves acting and the plain-Rust loss, in the crate without libtorch).
pub fn gaussian_log_prob(mean: &Tensor, log_std: &Tensor, actions: &Tensor) -> Tensor {
    let z = (actions - mean) / log_std.exp();
    z.square() * -0.5 - log_std - 0.5 * LN_2PI
}

/// Entropy `[B]` of the diagonal Gaussian, summed over dimensions.
pub fn gaussian_entropy(log_std: &Tensor, batch: i64) -> Tensor {
    let per_dim = log_std + 0.5 * (1.0 + LN_2PI);
    per_dim.sum(Kind::Float).expand([batch], false)
}

/// The logits the heads sample from, `[B, n_logits]`, out of the network's outputs `[B,
/// n_outputs]` for the stored `actions` (`[B, K]` int64): the outputs themselves, or with
/// `per_entity_logits` the entity head's logits followed by the chosen entity's logits of the
/// later heads (differentiable: the gradient reaches only the chosen entity's outputs).
pub fn head_logits(space: &DiscreteSpace, outputs: &Tensor, actions: &Tensor) -> Tensor {
    if !space.per_entity_logits {
        return outputs.shallow_clone();
    }
    let (entities, rest) = (
        space.heads[0] as i64,
        (space.n_logits() - space.heads[0]) as i64,
    );
    let batch = outputs.size()[0];
    let per_entity = outputs
        .narrow(1, entities, entities * rest)
        .view([batch, entities, rest]);
    let chosen = actions
        .narrow(1, 0, 1)
        .unsqueeze(2)
        .expand([batch, 1, rest], false);
    Tensor::cat(
        &[
            outputs.narrow(1, 0, entities),
            per_entity.gather(1, &chosen, false).squeeze_dim(1),
        ],
        1,
    )
}

/// Log-softmax of each head's logits with masked-out entries pushed to [`MASKED_LOGIT`].
fn masked_log_softmax(space: &DiscreteSpace, logits: &Tensor, head_masks: &Tensor) -> Vec<Tensor> {
    let masked = logits.masked_fill(&head_masks.logical_not(), MASKED_LOGIT);
    let sizes: Vec<i64> = space.heads.iter().map(|&n| n as i64).collect();
    masked
        .split_with_sizes(&sizes, 1)
        .iter()
        .map(|head| head.log_softmax(1, Kind::Float))
        .collect()
}

/// Log-probabilities `[B, K]` of `actions` (`[B, K]` int64), zero for inactive heads
/// (`active`: `[B, K]` float 0/1).
pub fn categorical_log_prob(
    space: &DiscreteSpace,
    logits: &Tensor,
    head_masks: &Tensor,
    actions: &Tensor,
    active: &Tensor,
) -> Tensor {
    let per_head: Vec<Tensor> = masked_log_softmax(space, logits, head_masks)
        .iter()
        .enumerate()
        .map(|(h, lp)| lp.gather(1, &actions.narrow(1, h as i64, 1), false))
        .collect();
    Tensor::cat(&per_head, 1) * active
}

/// Entropy `[B]` over the legal entries of each active head, summed over heads.
pub fn categorical_entropy(
    space: &DiscreteSpace,
    logits: &Tensor,
    head_masks: &Tensor,
    active: &Tensor,
) -> Tensor {
    let sizes: Vec<i64> = space.heads.iter().map(|&n| n as i64).collect();
    let masks = head_masks.split_with_sizes(&sizes, 1);
    let per_head: Vec<Tensor> = masked_log_softmax(space, logits, head_masks)
        .iter()
        .zip(&masks)
        .map(|(lp, m)| {
            let p_logp = (lp.exp() * lp).masked_fill(&m.logical_not(), 0.0);
            -p_logp.sum_dim_intlist(1, true, Kind::Float)
        })
        .collect();
    (Tensor::cat(&per_head, 1) * active).sum_dim_intlist(1, false, Kind::Float)
}
