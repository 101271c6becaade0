//! What an agent's checkpoint holds besides tensors, and the checks a loaded one must pass
//! against the agent it is loaded into. Its fields keep the order (and so the JSON) they had
//! when the agent held them in one struct: checkpoints stay byte for byte what they were.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::Agent;
use crate::config::Config;
use crate::episodes::EpisodeTracker;
use crate::stats::Stats;
use jointppo_policy::normalize::{positive, validate_obs_norm, ObsNormalizer, RewardScaler};
use jointppo_policy::rng::Rng;

/// Everything besides tensors that a checkpoint must restore.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct AgentState {
    pub(super) rng: Rng,
    pub(super) obs_norm: Option<ObsNormalizer>,
    pub(super) reward_scaler: Option<RewardScaler>,
    pub(super) stats: Stats,
    pub(super) adam_step: u64,
    /// The running episode of each environment.
    #[serde(flatten)]
    pub(super) episodes: EpisodeTracker,
    /// Episodes that ended since the last update: (return, length).
    pub(super) finished: Vec<(f64, u64)>,
    /// Running discounted returns for reward scaling of experience collected elsewhere, per
    /// sampler (asynchronous training).
    #[serde(default)]
    pub(super) stream_returns: BTreeMap<String, Vec<f64>>,
    /// Training wall time of the run when it was saved (its `Clock` goes on from there).
    #[serde(default)]
    pub(super) train_seconds: f64,
}

impl AgentState {
    /// The state of `agent`, as its checkpoint holds it.
    pub(super) fn of(agent: &Agent) -> Self {
        let e = &agent.experience;
        AgentState {
            rng: agent.rng.clone(),
            obs_norm: e.obs_norm.clone(),
            reward_scaler: e.reward_scaler.clone(),
            stats: agent.stats.clone(),
            adam_step: agent.adam_step,
            episodes: e.episodes.clone(),
            finished: e.finished.clone(),
            stream_returns: e.stream_returns.clone(),
            train_seconds: agent.clock.seconds(),
        }
    }

    /// Puts a loaded state, [`AgentState::validate`]d, into `agent`.
    pub(super) fn restore(self, agent: &mut Agent) {
        let e = &mut agent.experience;
        (e.obs_norm, e.reward_scaler) = (self.obs_norm, self.reward_scaler);
        (e.episodes, e.finished) = (self.episodes, self.finished);
        e.stream_returns = self.stream_returns;
        (agent.rng, agent.stats, agent.adam_step) = (self.rng, self.stats, self.adam_step);
    }

    /// Checks a loaded state against the agent it is loaded into: every length, range and
    /// finiteness the agent relies on. The reason names the field.
    pub(super) fn validate(&self, cfg: &Config, obs_dim: usize) -> std::result::Result<(), String> {
        let finite = |name: &str, values: &[f64]| match values.iter().position(|v| !v.is_finite()) {
            Some(i) => Err(format!("state.{name} element {i} is {}", values[i])),
            None => Ok(()),
        };
        validate_obs_norm(
            self.obs_norm.as_ref(),
            cfg.ppo.norm_obs,
            "state.obs_norm",
            obs_dim,
        )?;
        match (&self.reward_scaler, cfg.ppo.norm_reward) {
            (Some(scaler), true) => {
                scaler.stats.validate("state.reward_scaler.stats", 1)?;
                if scaler.returns.len() != cfg.num_envs {
                    return Err(format!(
                        "state.reward_scaler.returns has {} entries, expected num_envs {}",
                        scaler.returns.len(),
                        cfg.num_envs
                    ));
                }
                finite("reward_scaler.returns", &scaler.returns)?;
                positive("state.reward_scaler.clip", scaler.clip)?;
                if !(scaler.gamma > 0.0 && scaler.gamma <= 1.0) {
                    return Err(format!("state.reward_scaler.gamma is {}", scaler.gamma));
                }
            }
            (None, false) => {}
            (had, _) => {
                return Err(format!(
                    "state.reward_scaler is {} but the config's ppo.norm_reward is {}",
                    if had.is_some() { "present" } else { "missing" },
                    cfg.ppo.norm_reward
                ))
            }
        }
        if !self.episodes.fits(cfg.num_envs) {
            return Err("its episode counters do not match num_envs (or are not finite)".into());
        }
        let returns: Vec<f64> = self.finished.iter().map(|f| f.0).collect();
        finite("finished", &returns)?;
        if !(self.train_seconds.is_finite() && self.train_seconds >= 0.0) {
            return Err(format!("state.train_seconds is {}", self.train_seconds));
        }
        for (sampler, returns) in &self.stream_returns {
            finite(&format!("stream_returns.{sampler}"), returns)?;
        }
        if self.stats.episodic_return_mean.is_infinite()
            || self.stats.episodic_length_mean.is_infinite()
        {
            return Err("state.stats has an infinite episode mean".into());
        }
        Ok(())
    }
}
