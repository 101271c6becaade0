//! Segments to a rollout: the trainer's half of Algorithm 2. Segments carry raw observations
//! and rewards; here each is normalised with the statistics its sampler acted with, its rewards
//! scaled with the trainer's own statistics (reward scaling keeps each sampler's running
//! returns apart), valued by the current critic, and laid out time-major like a rollout the
//! agent collected itself, then trained on; the trainer's statistics then take in the batch.

use super::params::PublishedStats;
use super::segment::Segment;
use crate::agent::Agent;
use crate::error::{Error, Result};
use jointppo_policy::normalize::normalised;

/// Runs one PPO update of `agent` on `segments`: equal lengths, already checked against the
/// agent's shapes ([`Segment::validate`]); `acted_with` holds the statistics of the versions
/// that acted (the agent's current ones stand in for versions it lacks). If the update cannot
/// proceed (rewards whose returns overflow, say) the agent is left as it was, statistics and
/// counters included.
pub fn train_on_segments(
    agent: &mut Agent,
    segments: &[Segment],
    acted_with: &PublishedStats,
) -> Result<()> {
    agent.or_restore(|agent| lay_out_and_train(agent, segments, acted_with))
}

fn lay_out_and_train(
    agent: &mut Agent,
    segments: &[Segment],
    acted_with: &PublishedStats,
) -> Result<()> {
    let Some(first) = segments.first() else {
        return Err(Error::arg("segments", "no segments to train on"));
    };
    if agent.holds_rollout() {
        return Err(Error::State(
            "the agent holds its own rollout; cannot train on segments".into(),
        ));
    }
    let steps = first.steps;
    if let Some(s) = segments.iter().find(|s| s.steps != steps) {
        return Err(Error::arg(
            "segments",
            format!("lengths differ ({} and {})", steps, s.steps),
        ));
    }
    let n_total: usize = segments.iter().map(|s| s.n_envs).sum();
    let mut rollout = agent.empty_rollout(n_total);
    let (d, k, n_logits) = (rollout.obs_dim, rollout.n_sub, rollout.n_logits);
    let mut last_obs = Vec::with_capacity(n_total * d);
    // Per segment: scaled rewards and the values of truncated steps' final observations.
    let mut scaled = Vec::with_capacity(segments.len());
    let mut final_values = Vec::with_capacity(segments.len());
    // Each segment's observations as its behaviour policy saw them.
    let mut seen = Vec::with_capacity(segments.len());
    for s in segments {
        let norm = acted_with.of(s.version).or(agent.obs_normalizer()).cloned();
        let norm = norm.as_ref();
        seen.push(normalised(norm, &s.obs));
        let n = s.n_envs;
        let rewards: Vec<f32> = (0..steps)
            .flat_map(|t| {
                let rows = t * n..(t + 1) * n;
                let done: Vec<bool> = rows
                    .clone()
                    .map(|j| s.terminated[j] || s.truncated[j])
                    .collect();
                agent.scale_stream_rewards(&s.sampler, &s.rewards[rows], &done)
            })
            .collect();
        scaled.push(rewards);
        final_values.push(if s.final_obs.is_empty() {
            Vec::new()
        } else {
            agent.policy().values(&normalised(norm, &s.final_obs))
        });
        last_obs.extend(normalised(norm, &s.next_obs));
        let episodes = s.episode_returns.iter().zip(&s.episode_lengths);
        agent.count_experience(
            s.samples() as u64,
            episodes.map(|(&ret, &len)| (ret as f64, len as u64)),
        );
    }
    let mut next_final = vec![0usize; segments.len()];
    for t in 0..steps {
        for (i, s) in segments.iter().enumerate() {
            let n = s.n_envs;
            let rows = t * n..(t + 1) * n;
            rollout
                .obs
                .extend_from_slice(&seen[i][t * n * d..(t + 1) * n * d]);
            let per_sub = t * n * k..(t + 1) * n * k;
            rollout
                .actions
                .extend_from_slice(&s.actions[per_sub.clone()]);
            rollout.logp.extend_from_slice(&s.logp[per_sub.clone()]);
            rollout.active.extend_from_slice(&s.active[per_sub]);
            rollout
                .head_masks
                .extend_from_slice(&s.head_masks[t * n * n_logits..(t + 1) * n * n_logits]);
            rollout.rewards.extend_from_slice(&scaled[i][rows.clone()]);
            rollout
                .terminated
                .extend_from_slice(&s.terminated[rows.clone()]);
            rollout
                .truncated
                .extend_from_slice(&s.truncated[rows.clone()]);
            for j in rows {
                rollout.truncated_values.push(if s.truncated[j] {
                    next_final[i] += 1;
                    final_values[i][next_final[i] - 1]
                } else {
                    0.0
                });
            }
        }
    }
    rollout.values = agent.policy().values(&rollout.obs);
    let last_values = agent.policy().values(&last_obs);
    for s in segments {
        agent.update_obs_stats(&s.obs);
    }
    let cfg = agent.config();
    let num_updates = (cfg.total_timesteps / cfg.async_batch_size().max(1) as u64).max(1);
    agent.train_on_rollout(rollout, &last_values, num_updates)
}
