//! One experience pipeline: raw steps become the rollout the learner trains on. [`Experience`]
//! owns what that takes besides the networks, the observation normaliser, the reward scaling
//! and the episode counts, and builds a [`RolloutBuffer`] either from step halves (`act`, then
//! `observe`: the serial agent) or from segments (asynchronous samplers), on the one column
//! schema of [`columns`] that segments carry on the wire too.

pub mod buffer;
pub mod columns;
pub mod proximal;
pub mod segment;

use std::collections::BTreeMap;

use jointppo_policy::normalize::{normalised, ObsNormalizer, RewardScaler};

use crate::config::Config;
use crate::episodes::EpisodeTracker;
use crate::error::{Error, Result};
use crate::torch::policy::ActOutput;
use crate::torch::TorchPolicy;
use buffer::RolloutBuffer;
use columns::Widths;
use segment::Segment;

/// The running statistics experience passes through on its way to a rollout, and the rollout
/// being filled. Its parts are in an agent's checkpoint (`state` and `rollout.*`).
#[derive(Clone, Debug, PartialEq)]
pub struct Experience {
    /// Observation statistics (`ppo.norm_obs`).
    pub(crate) obs_norm: Option<ObsNormalizer>,
    /// Reward scaling of the agent's own environments (`ppo.norm_reward`).
    pub(crate) reward_scaler: Option<RewardScaler>,
    /// The running discounted returns of reward scaling per sampler stream (segments).
    pub(crate) stream_returns: BTreeMap<String, Vec<f64>>,
    /// The running episode of each of the agent's environments.
    pub(crate) episodes: EpisodeTracker,
    /// Episodes that ended since the last update: (return, length).
    pub(crate) finished: Vec<(f64, u64)>,
    /// The rollout the agent's own steps fill.
    pub(crate) rollout: RolloutBuffer,
}

/// A rollout built from segments, with what it counts.
pub struct SegmentRollout {
    /// The segments' steps, time-major, every segment's environments side by side.
    pub rollout: RolloutBuffer,
    /// The critic's values of the observations after the last step.
    pub last_values: Vec<f32>,
    /// Environment steps the segments hold.
    pub steps: u64,
    /// Episodes that ended in them.
    pub episodes: u64,
}

impl Experience {
    /// Empty statistics and rollout for `cfg`'s environments, of rows of these `widths`.
    pub fn new(cfg: &Config, widths: Widths) -> Self {
        let ppo = &cfg.ppo;
        Experience {
            obs_norm: ppo
                .norm_obs
                .then(|| ObsNormalizer::new(widths.obs_dim, ppo.obs_clip)),
            reward_scaler: ppo
                .norm_reward
                .then(|| RewardScaler::new(cfg.num_envs, ppo.gamma as f64, ppo.reward_clip)),
            stream_returns: BTreeMap::new(),
            episodes: EpisodeTracker::new(cfg.num_envs),
            finished: Vec::new(),
            rollout: RolloutBuffer::new(cfg.num_envs, widths),
        }
    }

    /// Raw observations as the policy sees them (normalised with these statistics).
    pub fn normalised(&self, obs: &[f32]) -> Vec<f32> {
        normalised(self.obs_norm.as_ref(), obs)
    }

    /// The observation statistics.
    pub fn obs_normalizer(&self) -> Option<&ObsNormalizer> {
        self.obs_norm.as_ref()
    }

    /// The rollout the agent's own steps fill.
    pub fn rollout(&self) -> &RolloutBuffer {
        &self.rollout
    }

    /// The first half of a step, in training: raw observations into the statistics, then,
    /// normalised with them, with what acting on them gave, into the rollout. `act` gives the
    /// action for the normalised observations.
    pub fn act_half(
        &mut self,
        obs: &[f32],
        act: impl FnOnce(&[f32]) -> Result<ActOutput>,
    ) -> Result<ActOutput> {
        if let Some(norm) = &mut self.obs_norm {
            norm.stats.update(obs);
        }
        let obs = self.normalised(obs);
        let out = act(&obs)?;
        self.rollout.push_action(&obs, &out);
        Ok(out)
    }

    /// Counts the episodes a step of the agent's environments ends; returns how many.
    pub fn count_episodes(
        &mut self,
        rewards: &[f32],
        terminated: &[bool],
        truncated: &[bool],
    ) -> u64 {
        let ended = self.episodes.step(rewards, terminated, truncated);
        self.finished
            .extend(ended.iter().map(|episode| (episode.ret, episode.length)));
        ended.len() as u64
    }

    /// The second half of a step, in training: rewards scaled, and the values truncated steps
    /// bootstrap from: `final_values` (the critic's, of the observations truncated episodes
    /// ended in) where given, else the value of the state the step acted in.
    pub fn outcome_half(
        &mut self,
        rewards: &[f32],
        terminated: &[bool],
        truncated: &[bool],
        final_values: Option<&[f32]>,
    ) {
        let done: Vec<bool> = terminated
            .iter()
            .zip(truncated)
            .map(|(a, b)| *a || *b)
            .collect();
        let scaled = match &mut self.reward_scaler {
            Some(scaler) => scaler.scale(rewards, &done),
            None => rewards.to_vec(),
        };
        let mut truncated_values = self.rollout.last_values().to_vec();
        if let Some(values) = final_values {
            for e in (0..truncated.len()).filter(|&e| truncated[e]) {
                truncated_values[e] = values[e];
            }
        }
        self.rollout
            .push_outcome(&scaled, terminated, truncated, &truncated_values);
    }

    /// The mean return and length of the episodes that ended since the last call, if any.
    pub fn take_episode_means(&mut self) -> Option<(f64, f64)> {
        if self.finished.is_empty() {
            return None;
        }
        let n = self.finished.len() as f64;
        let ret = self.finished.iter().map(|f| f.0).sum::<f64>() / n;
        let length = self.finished.iter().map(|f| f.1 as f64).sum::<f64>() / n;
        self.finished.clear();
        Some((ret, length))
    }

    /// Segments as one rollout (the trainer's half of Algorithm 2): each segment's
    /// observations normalised with the statistics its sampler acted with (`acted_with` of its
    /// parameter version; these statistics stand in for versions it lacks), its rewards scaled
    /// with this reward scaling (each sampler's running returns apart), valued by `critic`,
    /// and laid out time-major like a rollout of the agent's own; their episodes are counted
    /// and, last, their observations taken into the statistics. Segments of equal lengths,
    /// checked against the agent's shapes ([`Segment::validate`]).
    pub fn from_segments<'a>(
        &mut self,
        segments: &[Segment],
        acted_with: impl Fn(u64) -> Option<&'a ObsNormalizer>,
        critic: &TorchPolicy,
    ) -> Result<SegmentRollout> {
        let Some(first) = segments.first() else {
            return Err(Error::arg("segments", "no segments to train on"));
        };
        let steps = first.steps;
        if let Some(s) = segments.iter().find(|s| s.steps != steps) {
            return Err(Error::arg(
                "segments",
                format!("lengths differ ({} and {})", steps, s.steps),
            ));
        }
        let widths = self.rollout.widths;
        let n_total: usize = segments.iter().map(|s| s.n_envs).sum();
        let mut rollout = RolloutBuffer::new(n_total, widths);
        let mut last_obs = Vec::with_capacity(n_total * widths.obs_dim);
        // Per segment: its columns as the policy saw them (normalised, rewards scaled), and
        // the values of its truncated steps' final observations, in order.
        let mut seen = Vec::with_capacity(segments.len());
        let mut final_values = Vec::with_capacity(segments.len());
        let mut counted = (0, 0);
        for s in segments {
            let rewards = self.scale_segment_rewards(s);
            let norm = acted_with(s.version).or(self.obs_norm.as_ref());
            let mut columns = s.columns.clone();
            columns.obs = normalised(norm, &s.columns.obs);
            columns.rewards = rewards;
            seen.push(columns);
            final_values.push(if s.final_obs.is_empty() {
                Vec::new()
            } else {
                critic.values(&normalised(norm, &s.final_obs))
            });
            last_obs.extend(normalised(norm, &s.next_obs));
            let episodes = s.episode_returns.iter().zip(&s.episode_lengths);
            self.finished
                .extend(episodes.map(|(&ret, &len)| (ret as f64, len as u64)));
            counted.0 += s.samples() as u64;
            counted.1 += s.episode_returns.len() as u64;
        }
        let mut next_final = vec![0usize; segments.len()];
        for t in 0..steps {
            for (i, s) in segments.iter().enumerate() {
                rollout.columns.push_step_of(&seen[i], t, s.n_envs, widths);
                for &truncated in &s.columns.truncated[t * s.n_envs..(t + 1) * s.n_envs] {
                    rollout.truncated_values.push(if truncated {
                        next_final[i] += 1;
                        final_values[i][next_final[i] - 1]
                    } else {
                        0.0
                    });
                }
            }
        }
        rollout.values = critic.values(&rollout.columns.obs);
        let last_values = critic.values(&last_obs);
        if let Some(norm) = &mut self.obs_norm {
            for s in segments {
                norm.stats.update(&s.columns.obs);
            }
        }
        Ok(SegmentRollout {
            rollout,
            last_values,
            steps: counted.0,
            episodes: counted.1,
        })
    }

    /// A segment's rewards, step by step, scaled as `observe` scales the agent's own, with the
    /// running returns of its sampler's stream.
    fn scale_segment_rewards(&mut self, s: &Segment) -> Vec<f32> {
        let c = &s.columns;
        let Some(scaler) = &mut self.reward_scaler else {
            return c.rewards.clone();
        };
        let returns = self.stream_returns.entry(s.sampler.clone()).or_default();
        returns.resize(s.n_envs, 0.0);
        (0..s.steps)
            .flat_map(|t| {
                let rows = t * s.n_envs..(t + 1) * s.n_envs;
                let done: Vec<bool> = rows
                    .clone()
                    .map(|j| c.terminated[j] || c.truncated[j])
                    .collect();
                scaler.scale_stream(returns, &c.rewards[rows], &done)
            })
            .collect()
    }
}
