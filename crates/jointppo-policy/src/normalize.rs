//! Running statistics for observation normalisation and reward scaling (as Gymnasium's
//! `NormalizeObservation` and `NormalizeReward` wrappers compute them), saved in checkpoints.

use serde::{Deserialize, Serialize};

/// Mean and variance of a stream of vectors, merged batch by batch (Chan et al.).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    /// Running mean, `[dim]`.
    pub mean: Vec<f64>,
    /// Running (population) variance, `[dim]`.
    pub var: Vec<f64>,
    /// Number of vectors merged so far (starts at 1e-4, as Gymnasium's does).
    pub count: f64,
}

impl RunningMeanStd {
    /// Statistics of `dim`-value vectors before any: mean 0, variance 1.
    pub fn new(dim: usize) -> Self {
        RunningMeanStd {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
        }
    }

    /// Checks statistics of `dim`-vectors read from a file: their lengths, finite means and
    /// variances, no negative variance, a positive count. The reason names `name`'s field.
    pub fn validate(&self, name: &str, dim: usize) -> Result<(), String> {
        if self.mean.len() != dim || self.var.len() != dim {
            return Err(format!(
                "{name} has {} means and {} variances, expected {dim}",
                self.mean.len(),
                self.var.len()
            ));
        }
        for (field, values) in [("mean", &self.mean), ("var", &self.var)] {
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Err(format!("{name}.{field} element {i} is {}", values[i]));
            }
        }
        if let Some(i) = self.var.iter().position(|&v| v < 0.0) {
            return Err(format!("{name}.var element {i} is negative"));
        }
        if !(self.count.is_finite() && self.count > 0.0) {
            return Err(format!("{name}.count is {} (must be > 0)", self.count));
        }
        Ok(())
    }

    /// Merges a batch of row-major `[n, dim]` vectors (`f32` observations, `f64` returns).
    pub fn update<T: Copy + Into<f64>>(&mut self, batch: &[T]) {
        let dim = self.mean.len();
        let n = batch.len() / dim;
        if n == 0 {
            return;
        }
        let mut b_mean = vec![0.0f64; dim];
        for row in batch.chunks_exact(dim) {
            for (m, &x) in b_mean.iter_mut().zip(row) {
                *m += x.into();
            }
        }
        b_mean.iter_mut().for_each(|m| *m /= n as f64);
        let mut b_var = vec![0.0f64; dim];
        for row in batch.chunks_exact(dim) {
            for ((v, &x), m) in b_var.iter_mut().zip(row).zip(&b_mean) {
                *v += (x.into() - m).powi(2);
            }
        }
        b_var.iter_mut().for_each(|v| *v /= n as f64);
        let (n, total) = (n as f64, self.count + n as f64);
        for i in 0..dim {
            let delta = b_mean[i] - self.mean[i];
            let m2 =
                self.var[i] * self.count + b_var[i] * n + delta * delta * self.count * n / total;
            self.mean[i] += delta * n / total;
            self.var[i] = m2 / total;
        }
        self.count = total;
    }
}

/// Observation normaliser: `clip((x - mean) / sqrt(var + eps), -clip, clip)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObsNormalizer {
    /// Statistics of the raw observations.
    pub stats: RunningMeanStd,
    /// Normalised values are clipped to `[-clip, clip]`.
    pub clip: f64,
}

impl ObsNormalizer {
    /// A normaliser of `dim`-value observations with fresh statistics.
    pub fn new(dim: usize, clip: f64) -> Self {
        ObsNormalizer {
            stats: RunningMeanStd::new(dim),
            clip,
        }
    }

    /// Checks statistics read from a file for observations of `dim` values (see
    /// [`RunningMeanStd::validate`]) and a positive clip; the reason names `name`'s field.
    pub fn validate(&self, name: &str, dim: usize) -> Result<(), String> {
        self.stats.validate(&format!("{name}.stats"), dim)?;
        positive(&format!("{name}.clip"), self.clip)
    }

    /// Normalises row-major observations in place.
    pub fn apply(&self, obs: &mut [f32]) {
        let dim = self.stats.mean.len();
        for row in obs.chunks_exact_mut(dim) {
            for ((x, m), v) in row.iter_mut().zip(&self.stats.mean).zip(&self.stats.var) {
                *x = ((*x as f64 - m) / (v + 1e-8).sqrt()).clamp(-self.clip, self.clip) as f32;
            }
        }
    }
}

/// Reward scaler: divides rewards by the standard deviation of the discounted return.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RewardScaler {
    /// Statistics of the discounted returns.
    pub stats: RunningMeanStd,
    /// Discounted return so far, per environment.
    pub returns: Vec<f64>,
    /// Discount of the returns the scale is taken from.
    pub gamma: f64,
    /// Scaled rewards are clipped to `[-clip, clip]`.
    pub clip: f64,
}

impl RewardScaler {
    /// A scaler for `n_envs` environments with fresh statistics.
    pub fn new(n_envs: usize, gamma: f64, clip: f64) -> Self {
        RewardScaler {
            stats: RunningMeanStd::new(1),
            returns: vec![0.0; n_envs],
            gamma,
            clip,
        }
    }

    /// Updates the statistics with one step of rewards and returns the scaled rewards;
    /// `done` resets an environment's running return.
    pub fn scale(&mut self, rewards: &[f32], done: &[bool]) -> Vec<f32> {
        let mut returns = std::mem::take(&mut self.returns);
        let scaled = self.scale_stream(&mut returns, rewards, done);
        self.returns = returns;
        scaled
    }

    /// As [`RewardScaler::scale`], for environments whose running returns are kept by the
    /// caller (the asynchronous trainer keeps one set per sampler).
    pub fn scale_stream(
        &mut self,
        returns: &mut [f64],
        rewards: &[f32],
        done: &[bool],
    ) -> Vec<f32> {
        // The statistics see each return rounded to f32 (as they always have), except where it
        // is past f32's range: there the f64 value, so that huge rewards still give finite
        // statistics and finite scaled rewards instead of poisoning the scaler for good.
        let discounted: Vec<f64> = returns
            .iter_mut()
            .zip(rewards)
            .map(|(ret, &r)| {
                *ret = *ret * self.gamma + r as f64;
                let rounded = *ret as f32;
                if rounded.is_finite() {
                    rounded as f64
                } else {
                    *ret
                }
            })
            .collect();
        self.stats.update(&discounted);
        for (ret, &d) in returns.iter_mut().zip(done) {
            if d {
                *ret = 0.0;
            }
        }
        let std = (self.stats.var[0] + 1e-8).sqrt();
        rewards
            .iter()
            .map(|&r| (r as f64 / std).clamp(-self.clip, self.clip) as f32)
            .collect()
    }
}

/// Checks that `value`, read from a file, is finite and positive; the reason names it.
pub fn positive(name: &str, value: f64) -> Result<(), String> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(format!("{name} is {value} (must be finite and > 0)"))
    }
}

/// Checks the observation statistics `norm` of a checkpoint (under `name`) against its config's
/// `ppo.norm_obs` and `obs_dim`: present with valid statistics exactly when the config
/// normalises. The agent and the play-only loader both check checkpoints with this, so that
/// neither acts on raw observations a policy was trained to see normalised.
pub fn validate_obs_norm(
    norm: Option<&ObsNormalizer>,
    norm_obs: bool,
    name: &str,
    obs_dim: usize,
) -> Result<(), String> {
    match (norm, norm_obs) {
        (Some(norm), true) => norm.validate(name, obs_dim),
        (None, false) => Ok(()),
        (had, _) => Err(format!(
            "{name} is {} but the config's ppo.norm_obs is {norm_obs}",
            if had.is_some() { "present" } else { "missing" },
        )),
    }
}

/// Row-major observations as a policy that expects `norm`'s statistics sees them: normalised
/// by `norm`, or as they are without one. Everything that acts on raw observations goes
/// through here (the agent, the asynchronous sampler and trainer).
pub fn normalised(norm: Option<&ObsNormalizer>, obs: &[f32]) -> Vec<f32> {
    let mut obs = obs.to_vec();
    if let Some(norm) = norm {
        norm.apply(&mut obs);
    }
    obs
}
