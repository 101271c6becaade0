//! The action distributions on row-major slices, for acting: the diagonal Gaussian and the
//! masked multi-categorical with autoregressive entity masks; sampling uses [`Rng`] so a seed
//! fixes it. Their differentiable tensor forms, for training, are in the core
//! (`jointppo::torch::distributions`).

use crate::error::{Error, Result};
use crate::rng::Rng;
use crate::space::DiscreteSpace;

/// `ln(2 pi)`.
pub const LN_2PI: f64 = 1.837_877_066_409_345_3;

/// The log-density of action `a` under N(mean, exp(log_std)^2), one dimension, in f64, with
/// the standardised action `z = (a - mean) / exp(log_std)` it is computed from (a gradient
/// needs it): the one scalar form of the formula, for acting and for the plain-Rust loss (the
/// core's `gaussian_log_prob` is its tensor form).
pub fn gaussian_log_density(a: f32, mean: f32, log_std: f32) -> (f64, f64) {
    let ls = log_std as f64;
    let z = (a as f64 - mean as f64) / ls.exp();
    (z, -0.5 * z * z - ls - 0.5 * LN_2PI)
}

/// Per-dimension log-density `[B, K]` of `actions` under N(mean, exp(log_std)^2), row-major.
pub fn gaussian_log_prob_rows(mean: &[f32], log_std: &[f32], actions: &[f32]) -> Vec<f32> {
    let k = log_std.len();
    mean.iter()
        .zip(actions)
        .enumerate()
        .map(|(j, (&m, &a))| gaussian_log_density(a, m, log_std[j % k]).1 as f32)
        .collect()
}

/// The largest `|log_std|` a policy may hold (checked where one is loaded): a standard deviation
/// within `exp(±20)` keeps sampled noise, at any temperature a policy takes, far inside f32.
pub const LOG_STD_BOUND: f32 = 20.0;

/// Checks a Gaussian policy's log-std against [`LOG_STD_BOUND`]; the reason names the element.
pub fn check_log_std(log_std: &[f32]) -> std::result::Result<(), String> {
    match log_std
        .iter()
        .position(|l| l.is_nan() || l.abs() > LOG_STD_BOUND)
    {
        Some(i) => Err(format!(
            "tensor `log_std` element {i} is {} (a log standard deviation must lie within \
             ±{LOG_STD_BOUND})",
            log_std[i]
        )),
        None => Ok(()),
    }
}

/// Checks that actions computed from observations are finite (observations too large for the
/// network, or a mean past f32, give infinities): [`Error::NonFinite`] otherwise.
pub fn check_actions_finite(actions: &[f32]) -> Result<()> {
    crate::error::check_finite("actions computed from obs", actions)
}

/// Samples `mean + std * N(0, 1)` row-major, from `rng`.
pub fn gaussian_sample(mean: &[f32], log_std: &[f32], rng: &mut Rng) -> Vec<f32> {
    let k = log_std.len();
    mean.iter()
        .enumerate()
        .map(|(j, &m)| m + (log_std[j % k] as f64).exp() as f32 * rng.normal() as f32)
        .collect()
}

/// Discrete actions sampled for a batch, with what training needs to evaluate them again.
#[derive(Clone, Debug, Default)]
pub struct DiscreteSample {
    /// `[B, K]` chosen indices (0 for an inactive head).
    pub actions: Vec<i64>,
    /// `[B, n_logits]`: the mask each head was sampled under (for autoregressive spaces, the
    /// entity head's mask followed by the chosen entity's masks).
    pub head_masks: Vec<bool>,
    /// `[B, K]`: whether each head takes part in the action.
    pub active: Vec<bool>,
}

/// Samples every head of every sample from `logits` (the network's outputs, `[B, n_outputs]`,
/// row-major) under `masks` (`[B, mask_len]`, see [`DiscreteSpace`]), never choosing a
/// masked-out entry. Without `rng`, each head takes its most likely legal entry instead.
pub fn categorical_sample(
    space: &DiscreteSpace,
    logits: &[f32],
    masks: &[bool],
    rng: Option<&mut Rng>,
) -> Result<DiscreteSample> {
    categorical_sample_at(space, logits, masks, rng, 1.0)
}

/// [`categorical_sample`] from `softmax(logits / temperature)` (any positive `temperature`;
/// greedy choices do not depend on it). A head with no legal entry takes no part (inactive,
/// action 0). A masked-out entry is never chosen, whatever the logits: their weights are
/// computed in f64 (where no f32 logit over a positive f32 temperature overflows), an
/// infinite logit takes all the weight of its head, and a NaN logit is refused.
pub fn categorical_sample_at(
    space: &DiscreteSpace,
    logits: &[f32],
    masks: &[bool],
    mut rng: Option<&mut Rng>,
    temperature: f32,
) -> Result<DiscreteSample> {
    let n_outputs = space.n_outputs();
    let batch = logits.len() / n_outputs;
    let mut weights = Vec::new();
    walk_heads(space, batch, masks, |b, h, start_h, entity, legal| {
        let row_logits = &logits[b * n_outputs..(b + 1) * n_outputs];
        let from = logits_of(space, h, start_h, entity);
        let head_logits = &row_logits[from..][..space.heads[h]];
        if let Some(i) = (0..legal.len()).find(|&i| legal[i] && head_logits[i].is_nan()) {
            return Err(Error::NonFinite {
                name: "logits (the policy's outputs for these observations)".into(),
                index: b * n_outputs + from + i,
                value: f32::NAN,
            });
        }
        legal_weights(head_logits, legal, temperature as f64, &mut weights);
        Ok(match rng.as_deref_mut() {
            Some(rng) => rng.categorical(&weights),
            None => argmax(&weights),
        })
    })
}

/// The [`DiscreteSample`] of given `actions` (`[B, K]`, whole numbers; another player's, to
/// learn from) under `masks`: which heads take part and the mask each is chosen under, as
/// [`categorical_sample`] would have recorded them had it chosen these. A choice that is
/// masked out, or not a whole number within its head, is refused naming its row and head; a
/// head that takes no part may hold anything.
pub fn given_sample(
    space: &DiscreteSpace,
    masks: &[bool],
    actions: &[f32],
) -> Result<DiscreteSample> {
    let k = space.heads.len();
    let batch = actions.len() / k;
    if actions.len() != batch * k || batch == 0 {
        return Err(Error::arg(
            "actions",
            format!(
                "has {} values, not a whole number of rows of {k} heads",
                actions.len()
            ),
        ));
    }
    walk_heads(space, batch, masks, |b, h, _, _, legal| {
        let a = actions[b * k + h];
        match (a.fract() == 0.0 && a >= 0.0).then_some(a as usize) {
            Some(i) if i < legal.len() && legal[i] => Ok(i),
            _ => Err(Error::arg(
                "actions",
                format!("row {b}, head {h}: {a} is not a legal choice under its mask"),
            )),
        }
    })
}

/// Goes through every head of every one of `batch` rows under `masks` (`[B, mask_len]`): the
/// mask each head chooses under (autoregressive spaces: the later heads take the masks of the
/// entity head 0 chose), whether it takes part (its gate open and a legal entry left), and for
/// each head that does, `choose(row, head, its logits' offset, head 0's choice, legal)`.
fn walk_heads(
    space: &DiscreteSpace,
    batch: usize,
    masks: &[bool],
    mut choose: impl FnMut(usize, usize, usize, i64, &[bool]) -> Result<usize>,
) -> Result<DiscreteSample> {
    let (n_logits, k) = (space.n_logits(), space.heads.len());
    let mask_len = space.mask_len();
    if masks.len() != batch * mask_len {
        return Err(Error::arg(
            "masks",
            format!(
                "has {} entries, expected {batch} samples x {mask_len}",
                masks.len()
            ),
        ));
    }
    let offsets = space.offsets();
    let mut out = DiscreteSample {
        actions: vec![0; batch * k],
        head_masks: vec![false; batch * n_logits],
        active: vec![false; batch * k],
    };
    for b in 0..batch {
        let row_mask = &masks[b * mask_len..(b + 1) * mask_len];
        let head_mask = &mut out.head_masks[b * n_logits..(b + 1) * n_logits];
        if space.autoregressive {
            head_mask[..space.heads[0]].copy_from_slice(&row_mask[..space.heads[0]]);
        } else {
            head_mask.copy_from_slice(row_mask);
        }
        for (h, &start_h) in offsets.iter().enumerate() {
            if h == 1 && space.autoregressive {
                // The later heads take the masks of the entity head 0 picked.
                let start = space.entity_start(out.actions[b * k] as usize);
                let rest = n_logits - space.heads[0];
                head_mask[space.heads[0]..].copy_from_slice(&row_mask[start..start + rest]);
            }
            let gate_open = space.active_when.iter().filter(|c| c.head == h).all(|c| {
                out.active[b * k + c.if_head]
                    && c.values
                        .contains(&(out.actions[b * k + c.if_head] as usize))
            });
            let legal = &head_mask[start_h..start_h + space.heads[h]];
            if !gate_open || !legal.iter().any(|&m| m) {
                continue;
            }
            out.actions[b * k + h] = choose(b, h, start_h, out.actions[b * k], legal)? as i64;
            out.active[b * k + h] = true;
        }
    }
    Ok(out)
}

/// The unnormalised probabilities of one head, `exp(logit / t - max)` on its legal entries and
/// 0 on the others, into `weights`: at least one legal entry has weight 1 (the largest, or
/// every one of them where all legal logits are -inf). `logits` hold no NaN where legal.
fn legal_weights(logits: &[f32], legal: &[bool], t: f64, weights: &mut Vec<f64>) {
    let scaled = |l: f32| l as f64 / t;
    let max = logits
        .iter()
        .zip(legal)
        .filter(|(_, &m)| m)
        .map(|(&l, _)| scaled(l))
        .fold(f64::NEG_INFINITY, f64::max);
    weights.clear();
    weights.extend(logits.iter().zip(legal).map(|(&l, &m)| match (m, max) {
        (false, _) => 0.0,
        // All legal logits -inf: none is likelier than another.
        (true, f64::NEG_INFINITY) => 1.0,
        (true, f64::INFINITY) => f64::from(scaled(l) == f64::INFINITY),
        (true, _) => (scaled(l) - max).exp(),
    }));
}

/// Where head `h` (its logits at `start_h` of the heads' concatenation) reads its logits in a
/// row of network outputs whose entity head chose `entity`.
fn logits_of(space: &DiscreteSpace, h: usize, start_h: usize, entity: i64) -> usize {
    if h == 0 || !space.autoregressive {
        start_h
    } else {
        space.later_logits_start(entity as usize) + start_h - space.heads[0]
    }
}

fn argmax(weights: &[f64]) -> usize {
    weights
        .iter()
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |best, (i, &w)| {
            if w > best.1 {
                (i, w)
            } else {
                best
            }
        })
        .0
}

/// The core's `categorical_log_prob` of a [`DiscreteSample`] drawn from row-major `logits` (the
/// network's outputs), for acting: each active head's chosen logit minus the log-sum-exp of its
/// legal logits.
pub fn categorical_log_prob_rows(
    space: &DiscreteSpace,
    logits: &[f32],
    sample: &DiscreteSample,
) -> Vec<f32> {
    let (n_logits, k) = (space.n_logits(), space.heads.len());
    let offsets = space.offsets();
    let mut logp = vec![0f32; sample.actions.len()];
    for (b, row) in logits.chunks_exact(space.n_outputs()).enumerate() {
        let mask = &sample.head_masks[b * n_logits..(b + 1) * n_logits];
        for (h, &start) in offsets.iter().enumerate() {
            if !sample.active[b * k + h] {
                continue;
            }
            let head = &row[logits_of(space, h, start, sample.actions[b * k])..][..space.heads[h]];
            let range = start..start + space.heads[h];
            let legal = || head.iter().zip(&mask[range.clone()]);
            let max = legal()
                .filter(|(_, &m)| m)
                .map(|(&l, _)| l as f64)
                .fold(f64::NEG_INFINITY, f64::max);
            let sum: f64 = legal()
                .filter(|(_, &m)| m)
                .map(|(&l, _)| (l as f64 - max).exp())
                .sum();
            let chosen = head[sample.actions[b * k + h] as usize] as f64;
            logp[b * k + h] = (chosen - max - sum.ln()) as f32;
        }
    }
    logp
}
