//! Running statistics for observation normalisation and reward scaling (as Gymnasium's
//! `NormalizeObservation` and `NormalizeReward` wrappers compute them), saved in checkpoints.

use serde::{Deserialize, Serialize};

/// Mean and variance of a stream of vectors, merged batch by batch (Chan et al.).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
}

impl RunningMeanStd {
    pub fn new(dim: usize) -> Self {
        RunningMeanStd {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
        }
    }

    /// Merges a batch of row-major `[n, dim]` vectors.
    pub fn update(&mut self, batch: &[f32]) {
        let dim = self.mean.len();
        let n = batch.len() / dim;
        if n == 0 {
            return;
        }
        let mut b_mean = vec![0.0f64; dim];
        for row in batch.chunks_exact(dim) {
            for (m, &x) in b_mean.iter_mut().zip(row) {
                *m += x as f64;
            }
        }
        b_mean.iter_mut().for_each(|m| *m /= n as f64);
        let mut b_var = vec![0.0f64; dim];
        for row in batch.chunks_exact(dim) {
            for ((v, &x), m) in b_var.iter_mut().zip(row).zip(&b_mean) {
                *v += (x as f64 - m).powi(2);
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
    pub stats: RunningMeanStd,
    pub clip: f64,
}

impl ObsNormalizer {
    pub fn new(dim: usize, clip: f64) -> Self {
        ObsNormalizer {
            stats: RunningMeanStd::new(dim),
            clip,
        }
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
    pub stats: RunningMeanStd,
    /// Discounted return so far, per environment.
    pub returns: Vec<f64>,
    pub gamma: f64,
    pub clip: f64,
}

impl RewardScaler {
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
        let discounted: Vec<f32> = returns
            .iter_mut()
            .zip(rewards)
            .map(|(ret, &r)| {
                *ret = *ret * self.gamma + r as f64;
                *ret as f32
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
