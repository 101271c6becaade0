//! The serial PPO update (the OpenAI-baselines / CleanRL shape): GAE over the rollout, then
//! epochs of shuffled minibatches with advantage normalisation, the configured joint-action
//! policy loss, (clipped) value loss, entropy bonus, gradient-norm clipping and Adam; and the
//! schedules an update follows ([`Schedule`]: the learning-rate anneal, the loss's `w`).

use crate::budget;
use crate::config::Config;
use crate::error::{Error, Result};
use crate::experience::buffer::RolloutBuffer;
use crate::gae::{gae, Trajectory};
use crate::loss::{LossConfig, LossKind, Unclipped};
use crate::mlp_grad::Tape;
use crate::objective::{minibatch_objective, plain_gradient, Coefficients, Minibatch};
use crate::optim::Adam;
use crate::stats::UpdateStats;
use crate::torch::TorchPolicy;
use jointppo_policy::rng::Rng;

/// Sums of per-minibatch statistics.
#[derive(Default)]
struct Accumulator {
    n: usize,
    policy_loss: f64,
    value_loss: f64,
    entropy: f64,
    approx_kl: f64,
    clip_frac: f64,
    unclipped: [f64; 2],
    by_kind: [[f64; 2]; 4],
    per_sub: Vec<f64>,
    grad_norm: f64,
}

/// What changes from update to update: the learning rate and the loss (its `w`).
pub struct Schedule {
    /// Learning rate of this update.
    pub lr: f64,
    /// The loss of this update, `w` annealed.
    pub loss: LossConfig,
}

impl Schedule {
    /// The schedules of the update that follows `updates` updates of `batch_size` steps each,
    /// with the run's time budget `time_used` spent (see [`budget::progress`]): the learning
    /// rate annealed linearly to 0 at the run's end (`ppo.anneal_lr`), `w` along the loss's
    /// schedule. The run's `total_timesteps` in batches of `batch_size` are their horizon (a
    /// serial rollout's `num_envs * num_steps`, an asynchronous batch's `async.batch_size`).
    pub fn at(cfg: &Config, updates: u64, batch_size: usize, time_used: f64) -> Schedule {
        let num_updates = (cfg.total_timesteps / batch_size.max(1) as u64).max(1);
        let (anneal, progress) = budget::progress(updates, num_updates, time_used);
        let frac = if cfg.ppo.anneal_lr {
            (1.0 - anneal).max(0.0)
        } else {
            1.0
        };
        Schedule {
            lr: cfg.ppo.learning_rate * frac,
            loss: cfg.loss.loss_config_at(progress),
        }
    }
}

/// Minibatch rows copied out of the rollout, reused from step to step.
#[derive(Default)]
struct Gathered {
    obs: Vec<f32>,
    actions: Vec<f32>,
    old_logp: Vec<f32>,
    adv: Vec<f32>,
    returns: Vec<f32>,
    old_values: Vec<f32>,
    active: Vec<bool>,
    head_masks: Vec<bool>,
}

impl Gathered {
    /// Copies `rows` of the rollout, normalising the advantages when `norm_adv`, then weighting
    /// each by its sample's weight where the rollout has them (every loss kind's policy loss
    /// scales with a positive factor on the advantage, so this weights the sample's policy
    /// loss alone).
    fn gather(
        &mut self,
        buffer: &RolloutBuffer,
        adv: &[f32],
        returns: &[f32],
        rows: &[usize],
        norm_adv: bool,
    ) {
        fn copy_rows<T: Copy>(out: &mut Vec<T>, from: &[T], width: usize, rows: &[usize]) {
            out.clear();
            for &r in rows {
                out.extend_from_slice(&from[r * width..(r + 1) * width]);
            }
        }
        let (w, c) = (buffer.widths, &buffer.columns);
        let (k, l) = (w.n_sub, w.n_logits);
        copy_rows(&mut self.obs, &c.obs, w.obs_dim, rows);
        copy_rows(&mut self.actions, &c.actions, k, rows);
        copy_rows(&mut self.old_logp, &c.logp, k, rows);
        copy_rows(&mut self.active, &c.active, k, rows);
        copy_rows(&mut self.head_masks, &c.head_masks, l, rows);
        copy_rows(&mut self.adv, adv, 1, rows);
        copy_rows(&mut self.returns, returns, 1, rows);
        copy_rows(&mut self.old_values, &buffer.values, 1, rows);
        if norm_adv && rows.len() > 1 {
            // Mean and unbiased standard deviation, as `torch.std` computes them.
            let n = rows.len() as f64;
            let mean = self.adv.iter().map(|&a| a as f64).sum::<f64>() / n;
            let var = self
                .adv
                .iter()
                .map(|&a| (a as f64 - mean).powi(2))
                .sum::<f64>()
                / (n - 1.0);
            let std = var.sqrt() + 1e-8;
            for a in &mut self.adv {
                *a = ((*a as f64 - mean) / std) as f32;
            }
        }
        if !buffer.sample_weights.is_empty() {
            for (a, &r) in self.adv.iter_mut().zip(rows) {
                *a *= buffer.sample_weights[r];
            }
        }
    }

    fn minibatch(&self) -> Minibatch<'_> {
        Minibatch {
            obs: &self.obs,
            actions: &self.actions,
            old_logp: &self.old_logp,
            adv: &self.adv,
            returns: &self.returns,
            old_values: &self.old_values,
            active: &self.active,
            head_masks: &self.head_masks,
        }
    }
}

/// `1 - Var(returns - values) / Var(returns)`.
fn explained_variance(values: &[f32], returns: &[f32]) -> f32 {
    let var = |x: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = x.collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / v.len() as f64
    };
    let var_y = var(&mut returns.iter().map(|&r| r as f64));
    if var_y == 0.0 {
        return f32::NAN;
    }
    let var_res = var(&mut returns.iter().zip(values).map(|(&r, &v)| (r - v) as f64));
    (1.0 - var_res / var_y) as f32
}

/// Runs one PPO update on a full `buffer`; `last_values` are the critic's values of the
/// observations after the last step. Fails, without stepping the optimiser again, when the
/// advantages or a gradient are not finite (rewards so large that the returns overflow, ratios
/// beyond f32); the caller restores the parameters it had before (see `Agent`).
pub fn update(
    cfg: &Config,
    schedule: &Schedule,
    policy: &TorchPolicy,
    adam: &mut Adam,
    buffer: &RolloutBuffer,
    last_values: &[f32],
    rng: &mut Rng,
) -> Result<UpdateStats> {
    let (lr, loss_cfg) = (schedule.lr, &schedule.loss);
    let p = &cfg.ppo;
    let (adv, returns) = gae(
        &Trajectory {
            n_envs: buffer.n_envs,
            rewards: &buffer.columns.rewards,
            values: &buffer.values,
            terminated: &buffer.columns.terminated,
            truncated: &buffer.columns.truncated,
            truncated_values: &buffer.truncated_values,
            last_values,
        },
        p.gamma,
        p.gae_lambda,
    );
    if let Some(i) = adv.iter().chain(&returns).position(|x| !x.is_finite()) {
        let what_to_change = if p.norm_reward {
            "the scaled rewards or the critic's values are too large for f32 (lower \
             ppo.reward_clip, or ppo.gamma)"
        } else {
            "its rewards are too large for f32 (scale them down, or set ppo.norm_reward = true)"
        };
        return Err(Error::State(format!(
            "the update cannot proceed: the advantages or returns of this rollout are not finite \
             (entry {i}); {what_to_change}"
        )));
    }
    let k = buffer.widths.n_sub;
    let batch = buffer.values.len();
    let coef = Coefficients {
        ent_coef: p.ent_coef,
        vf_coef: p.vf_coef,
        value_clip: p.clip_vloss.then_some(cfg.loss.clip_coef as f64),
    };
    let max_norm = if p.max_grad_norm > 0.0 {
        p.max_grad_norm
    } else {
        f64::INFINITY
    };
    let mb_size = (batch / p.num_minibatches).max(1);
    let mut order: Vec<usize> = (0..batch).collect();
    let mut gathered = Gathered::default();
    let mut grad = vec![0f32; adam.params().len()];
    let mut tape = Tape::default();
    let mut acc = Accumulator {
        per_sub: vec![0.0; k],
        ..Default::default()
    };
    let mut epochs = 0;
    for _ in 0..p.update_epochs {
        epochs += 1;
        rng.shuffle(&mut order);
        let mut epoch_kl = 0.0;
        let mut epoch_batches = 0;
        for rows in order.chunks(mb_size) {
            gathered.gather(buffer, &adv, &returns, rows, p.norm_adv);
            let mb = gathered.minibatch();
            let stepped = match policy.plain_backward() {
                Some(layout) => plain_gradient(
                    layout,
                    adam.params(),
                    loss_cfg,
                    coef,
                    &mb,
                    &mut tape,
                    &mut grad,
                )
                .map(|terms| (terms, adam.clipped_step_with(&grad, lr, max_norm))),
                None => minibatch_objective(policy, loss_cfg, coef, &mb).map(|step| {
                    adam.zero_grad();
                    step.objective.backward();
                    (step.terms, adam.clipped_step(lr, max_norm))
                }),
            };
            let (step, grad_norm) =
                stepped.map_err(|e| Error::State(format!("the update cannot proceed: {e}")))?;
            let grad_norm = grad_norm.map_err(|norm| {
                Error::State(format!(
                    "the update cannot proceed: the gradient norm is {norm} (not finite)"
                ))
            })?;
            let stats = step.stats;

            acc.n += 1;
            acc.policy_loss += step.policy_loss;
            acc.value_loss += step.value_loss;
            acc.entropy += step.entropy;
            acc.approx_kl += stats.approx_kl as f64;
            acc.clip_frac += stats.clip_frac as f64;
            acc.unclipped[0] += stats.unclipped.sample_frac as f64;
            acc.unclipped[1] += stats.unclipped.element_frac as f64;
            for (sum, u) in acc.by_kind.iter_mut().zip(&stats.unclipped_by_kind) {
                sum[0] += u.sample_frac as f64;
                sum[1] += u.element_frac as f64;
            }
            for (sum, &c) in acc.per_sub.iter_mut().zip(&stats.clip_frac_per_sub) {
                *sum += c as f64;
            }
            acc.grad_norm += grad_norm;
            epoch_kl += stats.approx_kl as f64;
            epoch_batches += 1;
        }
        if p.target_kl > 0.0 && epoch_kl / epoch_batches as f64 > p.target_kl {
            break;
        }
    }
    let n = acc.n.max(1) as f64;
    let avg = |x: f64| (x / n) as f32;
    Ok(UpdateStats {
        policy_loss: avg(acc.policy_loss),
        value_loss: avg(acc.value_loss),
        entropy: avg(acc.entropy),
        approx_kl: avg(acc.approx_kl),
        clip_frac: avg(acc.clip_frac),
        unclipped_sample_frac: avg(acc.unclipped[0]),
        unclipped_element_frac: avg(acc.unclipped[1]),
        unclipped_by_kind: LossKind::ALL
            .iter()
            .zip(&acc.by_kind)
            .map(|(&kind, s)| {
                let unclipped = Unclipped {
                    sample_frac: avg(s[0]),
                    element_frac: avg(s[1]),
                };
                (kind, unclipped)
            })
            .collect(),
        clip_frac_per_sub: acc.per_sub.iter().map(|&s| avg(s)).collect(),
        explained_variance: explained_variance(&buffer.values, &returns),
        grad_norm: avg(acc.grad_norm),
        lr,
        w: loss_cfg.w,
        epochs,
        proximal: None,
    })
}
