//! What training reports: [`Stats`] (the agent's counters and its latest update) and
//! [`UpdateStats`] (one update, averaged over its minibatches). One type each, serialised by
//! serde for checkpoints, the Java API and, flattened into a [`MetricsLine`], metrics.jsonl
//! and TensorBoard; the C ABI's structs are filled from them in one place (jointppo-capi).

use std::collections::BTreeMap;

use serde::{Deserialize, Deserializer, Serialize};

use crate::experience::proximal::Rebased;
use crate::loss::{LossKind, Unclipped};

/// Monitoring counters and the latest update's statistics.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Environment steps observed in training mode.
    pub global_step: u64,
    /// PPO updates run.
    pub updates: u64,
    /// Episodes ended (terminated or truncated).
    pub episodes: u64,
    /// Mean undiscounted return of the episodes that ended during the latest rollout
    /// (the previous value when none ended); NaN before any episode ended.
    #[serde(with = "crate::nan_as_null")]
    pub episodic_return_mean: f32,
    /// Mean length, in steps, of the same episodes (NaN before any ended).
    #[serde(with = "crate::nan_as_null")]
    pub episodic_length_mean: f32,
    /// The latest update's statistics (all zero before the first).
    pub last_update: UpdateStats,
}

/// What one update measured, averaged over its minibatches.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// Mean policy (joint-action) loss.
    pub policy_loss: f32,
    /// Mean value loss (before `vf_coef`).
    pub value_loss: f32,
    /// Mean entropy of the policy.
    pub entropy: f32,
    /// Approximate KL divergence between the rollout's and the updated policy.
    pub approx_kl: f32,
    /// Fraction of samples whose ratio was clipped.
    pub clip_frac: f32,
    /// Fraction of samples whose gradient clipping did not cut, under the configured loss kind.
    pub unclipped_sample_frac: f32,
    /// Fraction of active elements whose gradient clipping did not cut, under the same.
    pub unclipped_element_frac: f32,
    /// Unclipped fractions under each loss kind (same eps, w, dual clip).
    #[serde(deserialize_with = "by_kind_map_or_pairs")]
    pub unclipped_by_kind: BTreeMap<LossKind, Unclipped>,
    /// Fraction clipped per sub-action, `[n_sub]`.
    pub clip_frac_per_sub: Vec<f32>,
    /// NaN when the returns have no variance.
    #[serde(with = "crate::nan_as_null")]
    pub explained_variance: f32,
    /// Gradient norm before clipping, averaged over the minibatches.
    pub grad_norm: f32,
    /// Learning rate of the update (after annealing).
    pub lr: f64,
    /// The loss's `w` in this update (it moves with `loss.w_final`); absent from checkpoints
    /// written before schedules existed.
    #[serde(default)]
    pub w: f32,
    /// Epochs actually run (fewer than configured when `target_kl` stopped them).
    pub epochs: usize,
    /// What re-basing an asynchronous batch on its proximal policy measured
    /// (`async.proximal`); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub proximal: Option<Rebased>,
}

/// Reads `unclipped_by_kind` as a map by kind name, or as the `[name, value]` pairs that
/// checkpoints written before it was a map hold.
fn by_kind_map_or_pairs<'de, D: Deserializer<'de>>(
    d: D,
) -> Result<BTreeMap<LossKind, Unclipped>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Either {
        Map(BTreeMap<LossKind, Unclipped>),
        Pairs(Vec<(LossKind, Unclipped)>),
    }
    Ok(match Either::deserialize(d)? {
        Either::Map(m) => m,
        Either::Pairs(p) => p.into_iter().collect(),
    })
}

/// One line of a run's metrics.jsonl: the counters, the latest update's statistics flattened
/// beside them, and what the front end measured (steps per second, wall time).
#[derive(Serialize)]
pub struct MetricsLine<'a> {
    /// Environment steps observed in training mode.
    pub global_step: u64,
    /// PPO updates run.
    pub update: u64,
    /// The configured loss kind's name.
    pub loss_kind: &'static str,
    /// Mean return of the episodes that ended during the latest rollout (NaN before any).
    #[serde(with = "crate::nan_as_null")]
    pub episodic_return_mean: f32,
    /// Mean length, in steps, of the same episodes.
    #[serde(with = "crate::nan_as_null")]
    pub episodic_length_mean: f32,
    /// Episodes ended.
    pub episodes: u64,
    /// The latest update's statistics, flattened into the line.
    #[serde(flatten)]
    pub last_update: &'a UpdateStats,
    /// Environment steps per second, as the front end measured.
    pub sps: f64,
    /// Seconds of wall time since the run started.
    pub time_s: f64,
}

impl<'a> MetricsLine<'a> {
    /// The line of `stats` under `loss_kind`, with the front end's `sps` and `time_s`.
    pub fn new(stats: &'a Stats, loss_kind: LossKind, sps: f64, time_s: f64) -> Self {
        MetricsLine {
            global_step: stats.global_step,
            update: stats.updates,
            loss_kind: loss_kind.name(),
            episodic_return_mean: stats.episodic_return_mean,
            episodic_length_mean: stats.episodic_length_mean,
            episodes: stats.episodes,
            last_update: &stats.last_update,
            sps,
            time_s,
        }
    }
}
