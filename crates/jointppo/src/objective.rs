//! The objective one PPO minibatch step differentiates.
//!
//! Its gradient is that of the textbook loss `policy loss - ent_coef * entropy + vf_coef * value
//! loss`, but only the networks are differentiated as networks: the gradients of the policy loss
//! with respect to the log-probabilities (the plain-Rust [`kernel`], the paper's piecewise form),
//! of the clipped value loss with respect to the values and, for Gaussian policies, of the
//! log-density with respect to the mean and log-std are computed here. They then enter libtorch
//! as constants, `sum(output * d loss / d output)` ([`minibatch_objective`]), or, for Gaussian
//! MLP policies, start the plain-Rust backward of [`crate::mlp_grad`] ([`plain_gradient`]),
//! since with the small networks of continuous control libtorch's per-operation overhead, not
//! arithmetic, is what an update costs. tests/objective.rs holds both to the textbook loss's
//! autograd gradient.

use tch::{Kind, Tensor};

use crate::error::Result;
use crate::loss::kernel::{self, LossBatch};
use crate::loss::{ClipStats, LossConfig};
use crate::mlp_grad::{OutputGrads, Tape};
use crate::mlp_layout::MlpLayout;
use crate::torch::distributions::{categorical_entropy, categorical_log_prob};
use crate::torch::tensors::{bool_2d, tensor_2d, to_vec};
use crate::torch::TorchPolicy;
use jointppo_policy::distributions::{gaussian_log_density, LN_2PI};
use jointppo_policy::space::ActionSpace;

/// One minibatch, row-major, gathered from the rollout.
pub struct Minibatch<'a> {
    /// `[B, obs_dim]`, normalised as the policy saw them.
    pub obs: &'a [f32],
    /// `[B, n_sub]`; discrete choices as whole numbers.
    pub actions: &'a [f32],
    /// `[B, n_sub]` behaviour log-probabilities.
    pub old_logp: &'a [f32],
    /// `[B]`, already normalised if configured.
    pub adv: &'a [f32],
    /// `[B]` returns, the value targets.
    pub returns: &'a [f32],
    /// `[B]` the values at acting time (for value clipping).
    pub old_values: &'a [f32],
    /// `[B, n_sub]`.
    pub active: &'a [bool],
    /// `[B, n_logits]` (empty for continuous actions).
    pub head_masks: &'a [bool],
}

/// Coefficients of the loss terms besides the policy loss.
#[derive(Clone, Copy, Debug)]
pub struct Coefficients {
    /// Weight of the entropy bonus.
    pub ent_coef: f64,
    /// Weight of the value loss.
    pub vf_coef: f64,
    /// Clip range of the values around `old_values`; `None`: no value clipping.
    pub value_clip: Option<f64>,
}

/// The loss terms of a minibatch, for the update's statistics.
pub struct LossTerms {
    /// The policy (joint-action) loss.
    pub policy_loss: f64,
    /// The value loss (before `vf_coef`).
    pub value_loss: f64,
    /// Mean entropy of the policy.
    pub entropy: f64,
    /// Clipping statistics of the policy loss.
    pub stats: ClipStats,
}

/// What a minibatch step backpropagates through libtorch, and the loss terms it stands for.
pub struct MinibatchObjective {
    /// A scalar whose gradient with respect to the parameters is the loss's.
    pub objective: Tensor,
    /// The loss terms it stands for.
    pub terms: LossTerms,
}

/// `0.5 * mean((v - R)^2)`, or its clipped form; returns the loss and `d loss / d v`.
fn value_loss(values: &[f32], mb: &Minibatch, clip: Option<f64>) -> (f64, Vec<f32>) {
    let n = values.len() as f64;
    let mut loss = 0.0;
    let grad = values
        .iter()
        .zip(mb.returns)
        .zip(mb.old_values)
        .map(|((&v, &r), &old)| {
            let (v, r, old) = (v as f64, r as f64, old as f64);
            let plain = (v - r).powi(2);
            let (term, slope) = match clip {
                Some(eps) => {
                    let clipped = old + (v - old).clamp(-eps, eps);
                    let clipped_term = (clipped - r).powi(2);
                    if clipped_term > plain {
                        // The clipped value only moves with `v` inside the clip range.
                        let inside = (v - old).abs() <= eps;
                        (clipped_term, if inside { clipped - r } else { 0.0 })
                    } else {
                        (plain, v - r)
                    }
                }
                None => (plain, v - r),
            };
            loss += 0.5 * term;
            (slope / n) as f32
        })
        .collect();
    (loss / n, grad)
}

/// `vf_coef` times [`value_loss`]'s gradient: the critic's part of `d loss / d values`.
fn value_terms(values: &[f32], mb: &Minibatch, coef: Coefficients) -> (f64, Vec<f32>) {
    let (loss, grad) = value_loss(values, mb, coef.value_clip);
    (loss, grad.iter().map(|g| g * coef.vf_coef as f32).collect())
}

/// The policy loss of `new_logp` `[B, n_sub]` and its gradient with respect to them.
fn policy_terms(
    loss: &LossConfig,
    mb: &Minibatch,
    new_logp: &[f32],
    continuous: bool,
) -> Result<(f64, ClipStats, Vec<f32>)> {
    let batch = mb.adv.len();
    let n_sub = new_logp.len() / batch.max(1);
    let mut grad = vec![0f32; new_logp.len()];
    let (value, stats) = kernel::policy_loss(
        loss,
        &LossBatch {
            batch,
            n_sub,
            new_logp,
            old_logp: mb.old_logp,
            adv: mb.adv,
            active: (!continuous).then_some(mb.active),
        },
        Some(&mut grad),
    )?;
    Ok((value as f64, stats, grad))
}

/// A Gaussian policy's loss terms besides the value loss, with the loss's gradients.
struct GaussianTerms {
    policy_loss: f64,
    stats: ClipStats,
    entropy: f64,
    /// With respect to the means `[B, k]`.
    mean_grad: Vec<f32>,
    /// With respect to the log-std `[k]`.
    log_std_grad: Vec<f32>,
}

impl GaussianTerms {
    fn with_value_loss(self, value_loss: f64) -> LossTerms {
        LossTerms {
            policy_loss: self.policy_loss,
            value_loss,
            entropy: self.entropy,
            stats: self.stats,
        }
    }
}

fn gaussian_terms(
    mean: &[f32],
    log_std: &[f32],
    loss: &LossConfig,
    coef: Coefficients,
    mb: &Minibatch,
) -> Result<GaussianTerms> {
    let k = log_std.len();
    let std: Vec<f64> = log_std.iter().map(|&s| (s as f64).exp()).collect();
    let (z, new_logp): (Vec<f64>, Vec<f32>) = mean
        .iter()
        .zip(mb.actions)
        .enumerate()
        .map(|(j, (&m, &a))| {
            let (z, logp) = gaussian_log_density(a, m, log_std[j % k]);
            (z, logp as f32)
        })
        .unzip();
    let (policy_loss, stats, g) = policy_terms(loss, mb, &new_logp, true)?;
    // log p = -z^2/2 - log_std - c with z = (a - mean) / std: d/d mean = z / std and
    // d/d log_std = z^2 - 1. The entropy, sum(log_std) + const, adds 1 to the latter.
    let mut mean_grad = vec![0f32; mean.len()];
    let mut log_std_grad = vec![-coef.ent_coef; k];
    for (j, (&g, z)) in g.iter().zip(&z).enumerate() {
        let (g, i) = (g as f64, j % k);
        mean_grad[j] = (g * z / std[i]) as f32;
        log_std_grad[i] += g * (z * z - 1.0);
    }
    let log_std_grad = log_std_grad.iter().map(|&g| g as f32).collect();
    let entropy = log_std
        .iter()
        .map(|&s| s as f64 + 0.5 * (1.0 + LN_2PI))
        .sum();
    Ok(GaussianTerms {
        policy_loss,
        stats,
        entropy,
        mean_grad,
        log_std_grad,
    })
}

/// `sum(t * g)` with `g` a constant of `t`'s shape.
fn weighted_sum(t: &Tensor, g: &[f32]) -> Tensor {
    (t * Tensor::from_slice(g).view(t.size().as_slice())).sum(Kind::Float)
}

/// The objective of one minibatch under loss `loss` and coefficients `coef`, for libtorch to
/// backpropagate.
pub fn minibatch_objective(
    policy: &TorchPolicy,
    loss: &LossConfig,
    coef: Coefficients,
    mb: &Minibatch,
) -> Result<MinibatchObjective> {
    let batch = mb.adv.len();
    let k = policy.space.n_sub();
    let obs = tensor_2d(mb.obs, policy.obs_dim);
    // The value loss and its term of the objective, from either network's values.
    let value_part = |values_t: &Tensor| {
        let (value_loss, value_grad) = value_terms(&to_vec(&values_t.detach()), mb, coef);
        (value_loss, weighted_sum(values_t, &value_grad))
    };
    match &policy.space {
        ActionSpace::Continuous { .. } => {
            let (out, values_t) = policy.net.forward(&obs);
            let (value_loss, value_term) = value_part(&values_t);
            let log_std_t = policy
                .net
                .log_std
                .as_ref()
                .expect("continuous policies have a log-std");
            let g = gaussian_terms(&to_vec(&out.detach()), &to_vec(log_std_t), loss, coef, mb)?;
            Ok(MinibatchObjective {
                objective: weighted_sum(&out, &g.mean_grad)
                    + weighted_sum(log_std_t, &g.log_std_grad)
                    + value_term,
                terms: g.with_value_loss(value_loss),
            })
        }
        ActionSpace::Discrete(space) => {
            // The stored choices as indices (the gridnet reads the chosen cell's logits by them).
            let idx: Vec<i64> = mb.actions.iter().map(|&a| a as i64).collect();
            let idx = Tensor::from_slice(&idx).view([batch as i64, k as i64]);
            let (out, values_t) = policy.net.forward_heads(&obs, space, &idx);
            let (value_loss, value_term) = value_part(&values_t);
            let masks = bool_2d(mb.head_masks, space.n_logits());
            let active = bool_2d(mb.active, k).to_kind(Kind::Float);
            let new_logp_t = categorical_log_prob(space, &out, &masks, &idx, &active);
            let (policy_loss, stats, g) =
                policy_terms(loss, mb, &to_vec(&new_logp_t.detach()), false)?;
            let mut objective = weighted_sum(&new_logp_t, &g) + value_term;
            let entropy = if coef.ent_coef != 0.0 {
                let mean = categorical_entropy(space, &out, &masks, &active).mean(Kind::Float);
                objective -= &mean * coef.ent_coef;
                mean.double_value(&[])
            } else {
                let _guard = tch::no_grad_guard();
                categorical_entropy(space, &out, &masks, &active)
                    .mean(Kind::Float)
                    .double_value(&[])
            };
            Ok(MinibatchObjective {
                objective,
                terms: LossTerms {
                    policy_loss,
                    value_loss,
                    entropy,
                    stats,
                },
            })
        }
    }
}

/// The loss terms of one minibatch of a Gaussian MLP policy whose parameters `params` are laid
/// out as `layout`, with the loss's gradient with respect to them written into `grad` (the same
/// layout): the same gradient as [`minibatch_objective`]'s, all in plain Rust. `tape` holds the
/// forward's outputs meanwhile (any tape: it is overwritten).
pub fn plain_gradient(
    layout: &MlpLayout,
    params: &[f32],
    loss: &LossConfig,
    coef: Coefficients,
    mb: &Minibatch,
    tape: &mut Tape,
    grad: &mut [f32],
) -> Result<LossTerms> {
    let log_std = &params[layout
        .log_std
        .clone()
        .expect("the plain backward covers Gaussian policies")];
    layout.forward_batch(params, mb.obs, tape);
    let (value_loss, value_grad) = value_terms(tape.values(), mb, coef);
    let g = gaussian_terms(tape.outputs(), log_std, loss, coef, mb)?;
    let d = OutputGrads {
        outputs: &g.mean_grad,
        values: &value_grad,
        log_std: &g.log_std_grad,
    };
    layout.backward(params, mb.obs, tape, d, grad);
    Ok(g.with_value_loss(value_loss))
}
