//! The asynchronous trainer: pulls segments until a batch is full, drops (and counts) the stale,
//! foreign and malformed ones, trains on the rest, publishes the new parameters, checkpoints, and
//! only then acknowledges what it pulled, so a restart neither loses nor double-counts anything.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::params;
use super::rollout::train_on_segments;
use super::segment::{Segment, Shape};
use super::store::{DropReason, Entry, ExperienceStore};
use crate::agent::Agent;
use crate::error::{Error, Result};

/// Where every pulled entry went. `received == trained + sum(dropped)` once acknowledged.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Accounting {
    pub received: u64,
    pub trained: u64,
    pub dropped: BTreeMap<String, u64>,
}

impl Accounting {
    pub fn dropped_total(&self) -> u64 {
        self.dropped.values().sum()
    }
}

/// What one asynchronous update measured, besides the learner's statistics.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AsyncUpdate {
    /// Parameter version after the update.
    pub version: u64,
    /// Policy lag (versions) of the segments trained on.
    pub lag_min: u64,
    pub lag_mean: f64,
    pub lag_max: u64,
    /// Segments trained on in this update.
    pub segments: usize,
    /// Entries pulled in this update, and the totals so far.
    pub received: u64,
    pub accounting: Accounting,
    /// Each sampler's reported environment steps per second (latest segment).
    pub samples_per_s_by_sampler: BTreeMap<String, f32>,
    /// Environment steps trained on per second of the trainer's wall time.
    pub samples_per_s: f64,
    /// Why entries were dropped in this update (one line each).
    pub notes: Vec<String>,
}

const ACCOUNTING_KEY: &str = "async_accounting";
const UNACKED_KEY: &str = "async_unacked";

pub struct Trainer {
    agent: Agent,
    store: Arc<dyn ExperienceStore>,
    fingerprint: String,
    shape: Shape,
    accounting: Accounting,
    checkpoint: Option<PathBuf>,
    started: Instant,
    steps_at_start: u64,
}

impl Trainer {
    /// A trainer of `agent` on `store`; with `checkpoint`, it saves there after every update
    /// (before acknowledging), so [`Trainer::resume`] can continue after a crash.
    pub fn new(
        agent: Agent,
        store: Arc<dyn ExperienceStore>,
        checkpoint: Option<PathBuf>,
    ) -> Result<Self> {
        Self::start(agent, store, checkpoint, Accounting::default())
    }

    fn start(
        agent: Agent,
        store: Arc<dyn ExperienceStore>,
        checkpoint: Option<PathBuf>,
        accounting: Accounting,
    ) -> Result<Self> {
        let cfg = agent.config();
        let fingerprint = super::fingerprint(cfg)?;
        let shape = Shape {
            obs_dim: agent.obs_dim(),
            n_sub: agent.action_space().n_sub(),
            n_logits: agent.action_space().n_logits(),
        };
        let steps_at_start = agent.stats().global_step;
        let trainer = Trainer {
            agent,
            store,
            fingerprint,
            shape,
            accounting,
            checkpoint,
            started: Instant::now(),
            steps_at_start,
        };
        trainer.store.clear_stop()?;
        trainer.publish()?;
        Ok(trainer)
    }

    /// Continues from a checkpoint written by a trainer: acknowledges what that trainer had
    /// counted but not yet acknowledged, then goes on with the store's pending entries.
    pub fn resume(path: &Path, store: Arc<dyn ExperienceStore>) -> Result<Self> {
        let (agent, meta) = Agent::load_with(path)?;
        let parse = |key: &str| -> Result<Option<String>> { Ok(meta.get(key).cloned()) };
        let bad = |key: &str, e: serde_json::Error| Error::Checkpoint {
            path: path.to_path_buf(),
            reason: format!("`{key}` is unreadable: {e}"),
        };
        let accounting = match parse(ACCOUNTING_KEY)? {
            Some(s) => serde_json::from_str(&s).map_err(|e| bad(ACCOUNTING_KEY, e))?,
            None => Accounting::default(),
        };
        let unacked: Vec<String> = match parse(UNACKED_KEY)? {
            Some(s) => serde_json::from_str(&s).map_err(|e| bad(UNACKED_KEY, e))?,
            None => Vec::new(),
        };
        store.ack(&unacked)?;
        Self::start(agent, store, Some(path.to_path_buf()), accounting)
    }

    pub fn agent(&self) -> &Agent {
        &self.agent
    }

    pub fn into_agent(self) -> Agent {
        self.agent
    }

    pub fn accounting(&self) -> &Accounting {
        &self.accounting
    }

    /// Whether the run has its total environment steps.
    pub fn finished(&self) -> bool {
        self.agent.stats().global_step >= self.agent.config().total_timesteps
    }

    fn version(&self) -> u64 {
        self.agent.stats().updates
    }

    fn publish(&self) -> Result<()> {
        let bytes = params::encode(
            self.agent.policy(),
            self.agent.obs_normalizer(),
            self.version(),
            &self.fingerprint,
        )?;
        self.store.publish(self.version(), bytes)
    }

    fn drop_entry(&mut self, reason: DropReason, why: String, notes: &mut Vec<String>) {
        *self
            .accounting
            .dropped
            .entry(reason.name().to_string())
            .or_default() += 1;
        notes.push(format!("dropped ({}): {why}", reason.name()));
    }

    /// Sorts a pulled entry into the batch or the dropped counts.
    fn admit(&mut self, entry: Entry, batch: &mut Vec<Segment>, notes: &mut Vec<String>) {
        self.accounting.received += 1;
        let segment = match entry.segment {
            Ok(s) => s,
            Err((reason, why)) => return self.drop_entry(reason, why, notes),
        };
        let origin = format!("entry {} from sampler `{}`", entry.id, segment.sampler);
        if segment.fingerprint != self.fingerprint {
            let why = format!(
                "{origin}: config fingerprint {} is not this trainer's {}",
                segment.fingerprint, self.fingerprint
            );
            return self.drop_entry(DropReason::Foreign, why, notes);
        }
        if let Err(e) = segment.validate(self.shape) {
            return self.drop_entry(DropReason::Malformed, format!("{origin}: {e}"), notes);
        }
        let lag = self.version().saturating_sub(segment.version);
        if lag > self.agent.config().asynchronous.max_policy_lag {
            return self.drop_entry(
                DropReason::Stale,
                format!("{origin}: policy lag {lag}"),
                notes,
            );
        }
        batch.push(segment);
    }

    /// Pulls one batch, trains on it, publishes, checkpoints and acknowledges.
    pub fn step(&mut self) -> Result<AsyncUpdate> {
        let target = self.agent.config().async_batch_size();
        let idle = Duration::from_secs_f64(self.agent.config().asynchronous.idle_timeout_s);
        let received_before = self.accounting.received;
        let (mut batch, mut ids, mut notes) = (Vec::new(), Vec::new(), Vec::new());
        let mut last_arrival = Instant::now();
        let per_segment =
            self.agent.config().num_envs * self.agent.config().asynchronous.segment_len;
        loop {
            let have: usize = batch.iter().map(Segment::samples).sum();
            if have >= target {
                break;
            }
            // No more entries than the batch still needs, so batches keep their configured size.
            let wanted = (target - have).div_ceil(per_segment.max(1));
            let entries = self.store.pull(wanted, Duration::from_millis(500))?;
            if entries.is_empty() {
                if self.store.stop_requested()? {
                    return Err(Error::State("the run was stopped while the trainer waited for experience (did a sampler fail?)".into()));
                }
                if last_arrival.elapsed() > idle {
                    return Err(Error::State(format!(
                        "no experience arrived for {:.0} s ({} samplers alive): are samplers running on this store?",
                        idle.as_secs_f64(),
                        self.store.live_samplers()?
                    )));
                }
                continue;
            }
            last_arrival = Instant::now();
            for entry in entries {
                ids.push(entry.id.clone());
                self.admit(entry, &mut batch, &mut notes);
            }
        }
        let lags: Vec<u64> = batch
            .iter()
            .map(|s| self.version().saturating_sub(s.version))
            .collect();
        let mut by_sampler = BTreeMap::new();
        for s in &batch {
            by_sampler.insert(s.sampler.clone(), s.samples_per_s);
        }
        train_on_segments(&mut self.agent, &batch)?;
        self.accounting.trained += batch.len() as u64;
        self.publish()?;
        self.save_and_ack(&ids)?;
        Ok(AsyncUpdate {
            version: self.version(),
            lag_min: lags.iter().copied().min().unwrap_or(0),
            lag_mean: lags.iter().sum::<u64>() as f64 / lags.len().max(1) as f64,
            lag_max: lags.iter().copied().max().unwrap_or(0),
            segments: batch.len(),
            received: self.accounting.received - received_before,
            accounting: self.accounting.clone(),
            samples_per_s_by_sampler: by_sampler,
            samples_per_s: (self.agent.stats().global_step - self.steps_at_start) as f64
                / self.started.elapsed().as_secs_f64().max(1e-9),
            notes,
        })
    }

    /// Saves the agent with the accounting (and, until acknowledged, `unacked`) to `path`.
    pub fn save(&self, path: &Path, unacked: &[String]) -> Result<()> {
        let json =
            |e: serde_json::Error| Error::State(format!("cannot encode the accounting: {e}"));
        let extra = HashMap::from([
            (
                ACCOUNTING_KEY.to_string(),
                serde_json::to_string(&self.accounting).map_err(json)?,
            ),
            (
                UNACKED_KEY.to_string(),
                serde_json::to_string(unacked).map_err(json)?,
            ),
        ]);
        self.agent.save_with(path, &extra)
    }

    fn save_and_ack(&self, ids: &[String]) -> Result<()> {
        if let Some(path) = &self.checkpoint {
            self.save(path, ids)?;
        }
        self.store.ack(ids)
    }

    /// Ends the run: asks the samplers to stop, waits (at most `grace`) for them to leave, and
    /// counts what is still in the store as dropped (`run_ended`).
    pub fn finish(&mut self, grace: Duration) -> Result<()> {
        self.store.request_stop()?;
        let deadline = Instant::now() + grace;
        let mut notes = Vec::new();
        loop {
            let samplers_gone = self.store.live_samplers()? == 0 || Instant::now() > deadline;
            let entries = self.store.pull(64, Duration::from_millis(200))?;
            if entries.is_empty() && samplers_gone {
                break;
            }
            let ids: Vec<String> = entries.iter().map(|e| e.id.clone()).collect();
            for entry in entries {
                self.accounting.received += 1;
                self.drop_entry(
                    DropReason::RunEnded,
                    format!("entry {}", entry.id),
                    &mut notes,
                );
            }
            self.save_and_ack(&ids)?;
        }
        if let Some(path) = &self.checkpoint {
            self.save(path, &[])?;
        }
        Ok(())
    }
}
