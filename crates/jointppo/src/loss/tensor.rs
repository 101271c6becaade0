//! The policy loss on `tch` tensors, for training code of one's own: autograd gives the same
//! gradient as [`super::kernel`], including the exact zeros of the paper's piecewise form. The
//! learner backpropagates [`crate::objective`] instead, which tests/objective.rs holds to the
//! textbook loss built from this one.

use tch::{Kind, Tensor};

use super::{LossConfig, LossKind, Reduction};

/// `[batch, n_sub]` log-probabilities, `[batch]` advantages and an optional `[batch, n_sub]`
/// 0/1 float mask of active sub-actions.
pub struct LossTensors<'a> {
    /// `[batch, n_sub]` log-probabilities under the policy being trained.
    pub new_logp: &'a Tensor,
    /// `[batch, n_sub]` behaviour log-probabilities.
    pub old_logp: &'a Tensor,
    /// `[batch]` advantages.
    pub adv: &'a Tensor,
    /// `[batch, n_sub]` 0/1 mask of active sub-actions (none: all active).
    pub active: Option<&'a Tensor>,
}

/// The clipped surrogate `s(r, A)` (with the dual clip when configured) whose gradient is `A`
/// where the term passes and exactly zero where clipping cuts it.
fn surrogate(cfg: &LossConfig, r: &Tensor, a: &Tensor) -> Tensor {
    let eps = cfg.clip_eps as f64;
    let unclipped = r * a;
    let mut value = unclipped.minimum(&(r.clamp(1.0 - eps, 1.0 + eps) * a));
    let mut cut = a
        .gt(0.0)
        .logical_and(&r.ge(1.0 + eps))
        .logical_or(&a.lt(0.0).logical_and(&r.le(1.0 - eps)));
    if let Some(c) = cfg.dual_clip {
        let c = c as f64;
        let negative = a.lt(0.0);
        value = value.maximum(&(a * c)).where_self(&negative, &value);
        cut = cut.logical_or(&negative.logical_and(&r.ge(c)));
    }
    unclipped.where_self(&cut.logical_not(), &value.detach())
}

/// The loss to minimise, as a scalar tensor.
pub fn policy_loss(cfg: &LossConfig, t: &LossTensors) -> Tensor {
    let ones;
    let active = match t.active {
        Some(a) => a,
        None => {
            ones = t.new_logp.ones_like();
            &ones
        }
    };
    let d = (t.new_logp - t.old_logp) * active;
    let r_joint = d.sum_dim_intlist(1, true, Kind::Float).exp();
    let a = t.adv.unsqueeze(1);
    let compound = || -surrogate(cfg, &r_joint, &a).mean(Kind::Float);
    let per_sub = |r: &Tensor| {
        let terms = surrogate(cfg, r, &a) * active;
        let per_sample = terms.sum_dim_intlist(1, false, Kind::Float);
        let per_sample = match cfg.reduction {
            Reduction::Mean => {
                per_sample / active.sum_dim_intlist(1, false, Kind::Float).clamp_min(1.0)
            }
            Reduction::Sum => per_sample,
        };
        -per_sample.mean(Kind::Float)
    };
    let w = cfg.w as f64;
    match cfg.kind {
        LossKind::Compound => compound(),
        LossKind::SubAction => per_sub(&d.exp()),
        LossKind::MixRatio => per_sub(&(&r_joint * w + d.exp() * (1.0 - w))),
        LossKind::MixLoss => compound() * w + per_sub(&d.exp()) * (1.0 - w),
    }
}
