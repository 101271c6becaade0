//! The asynchronous trainer: pulls segments until a batch is full, drops (and counts, with the
//! reason) every entry it cannot train on (malformed, foreign, another run's, duplicate,
//! stale, from the future, unauthenticated), trains on the rest, has the update recorded,
//! checkpoints, publishes the new parameters, and only then acknowledges what it pulled, so a
//! restart neither loses nor double-counts anything, and every checkpointed update was recorded.
//! No stream entry ends the trainer. While it waits for experience it checks the published
//! parameters and republishes them when they are missing or corrupted.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::params::{self, PublishedStats};
use super::store::{DropReason, Entry, ExperienceStore};
use crate::agent::Agent;
use crate::error::{Error, Result};
use crate::experience::segment::{Segment, Shape};

/// Where every pulled entry went. `received == trained + sum(dropped)` once acknowledged.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Accounting {
    /// Entries pulled.
    pub received: u64,
    /// Entries trained on.
    pub trained: u64,
    /// Entries dropped, by [`super::store::DropReason`] name.
    pub dropped: BTreeMap<String, u64>,
}

impl Accounting {
    /// Entries dropped, whatever the reason.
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
    /// Mean policy lag (versions).
    pub lag_mean: f64,
    /// Largest policy lag (versions).
    pub lag_max: u64,
    /// Segments trained on in this update.
    pub segments: usize,
    /// Entries pulled in this update, and the totals so far.
    pub received: u64,
    /// Totals of the run so far.
    pub accounting: Accounting,
    /// Each sampler's reported environment steps per second (latest segment).
    pub samples_per_s_by_sampler: BTreeMap<String, f32>,
    /// Environment steps trained on per second of the trainer's wall time.
    pub samples_per_s: f64,
    /// Why entries were dropped in this update (one line each, naming the entry).
    pub notes: Vec<String>,
}

const ACCOUNTING_KEY: &str = "async_accounting";
const UNACKED_KEY: &str = "async_unacked";
/// The checkpoint metadata key holding the run id.
pub const RUN_KEY: &str = "async_run";
const LAST_SEQ_KEY: &str = "async_last_seq";
/// How often the trainer checks the published parameters while it waits for experience.
const PARAMS_CHECK: Duration = Duration::from_secs(2);

/// The asynchronous trainer: its agent, the store it pulls from and its accounting.
pub struct Trainer {
    agent: Agent,
    store: Arc<dyn ExperienceStore>,
    fingerprint: String,
    shape: Shape,
    accounting: Accounting,
    checkpoint: Option<PathBuf>,
    started: Instant,
    steps_at_start: u64,
    /// This run's id: in the store, the parameters, the segments and the checkpoint.
    run: String,
    /// The highest sequence number admitted per sampler incarnation (`sampler#incarnation`).
    last_seq: BTreeMap<String, u64>,
    /// Ids pulled and not yet acknowledged: an entry delivered again (after a reconnection) is
    /// neither counted nor trained twice.
    pulled: HashSet<String>,
    /// What was last published, to recognise a missing or overwritten parameters key.
    published: Vec<u8>,
    /// The observation statistics of the versions samplers may still be acting with.
    published_stats: PublishedStats,
    params_checked: Instant,
}

/// What one batch was built from.
#[derive(Default)]
struct Batch {
    segments: Vec<Segment>,
    /// The stream id of each segment.
    segment_ids: Vec<String>,
    /// Every entry pulled for it, dropped ones included (acknowledged once it is done with).
    pulled: Vec<String>,
}

/// Called with each update before it is checkpointed (see [`Trainer::step`]).
pub type OnUpdate<'a> = dyn FnMut(&Trainer, &AsyncUpdate) -> Result<()> + 'a;

impl Trainer {
    /// A trainer of `agent` starting a new run on `store`, which must hold no run (see
    /// [`Trainer::fresh`]); with `checkpoint`, it saves there after every update (before
    /// publishing and acknowledging), so [`Trainer::resume`] can continue after a crash.
    pub fn new(
        agent: Agent,
        store: Arc<dyn ExperienceStore>,
        checkpoint: Option<PathBuf>,
    ) -> Result<Self> {
        let run = format!("{:016x}", jointppo_policy::rng::random_u64());
        Self::fresh(agent, store, checkpoint, false, run)
    }

    /// Like [`Trainer::new`], for the run `run` (the id its run directory holds); with `clear`,
    /// whatever the store holds of another run is deleted first, else such a store is refused.
    pub fn fresh(
        agent: Agent,
        store: Arc<dyn ExperienceStore>,
        checkpoint: Option<PathBuf>,
        clear: bool,
        run: String,
    ) -> Result<Self> {
        Self::check_store(store.as_ref(), clear)?;
        if store.holds_state()? {
            store.clear()?;
        }
        store.set_run_id(&run)?;
        Self::start(
            agent,
            store,
            checkpoint,
            Accounting::default(),
            run,
            BTreeMap::new(),
        )
    }

    /// Refuses a store holding another run's state (a run id, parameters or experience),
    /// unless it may be cleared.
    pub fn check_store(store: &dyn ExperienceStore, clear: bool) -> Result<()> {
        if clear || !store.holds_state()? {
            return Ok(());
        }
        let run = store.run_id()?.unwrap_or_else(|| "unknown".into());
        Err(Error::State(format!(
            "{} holds another run's state (run {run}): resume that run (`jointppo trainer --resume --out DIR`), use another prefix (--prefix), or delete it and start over with --fresh",
            store.describe()
        )))
    }

    fn start(
        agent: Agent,
        store: Arc<dyn ExperienceStore>,
        checkpoint: Option<PathBuf>,
        accounting: Accounting,
        run: String,
        last_seq: BTreeMap<String, u64>,
    ) -> Result<Self> {
        let cfg = agent.config();
        let fingerprint = super::fingerprint(cfg)?;
        let shape = Shape::of(cfg)?;
        let steps_at_start = agent.stats().global_step;
        let mut trainer = Trainer {
            agent,
            store,
            fingerprint,
            shape,
            accounting,
            checkpoint,
            started: Instant::now(),
            steps_at_start,
            run,
            last_seq,
            pulled: HashSet::new(),
            published: Vec::new(),
            published_stats: PublishedStats::default(),
            params_checked: Instant::now(),
        };
        trainer.store.clear_stop()?;
        trainer.publish()?;
        Ok(trainer)
    }

    /// Continues from the checkpoint at `path` written by a trainer (loaded: `agent` and its
    /// `meta`data): acknowledges what that trainer had counted but not yet acknowledged, then
    /// goes on with the store's pending entries. A store that holds another run is refused.
    pub fn resume(
        agent: Agent,
        meta: &HashMap<String, String>,
        path: &Path,
        store: Arc<dyn ExperienceStore>,
    ) -> Result<Self> {
        fn parse<T: serde::de::DeserializeOwned + Default>(
            meta: &HashMap<String, String>,
            key: &str,
            path: &Path,
        ) -> Result<T> {
            match meta.get(key) {
                Some(s) => serde_json::from_str(s)
                    .map_err(|e| Error::checkpoint(path, format!("`{key}` is unreadable: {e}"))),
                None => Ok(T::default()),
            }
        }
        let accounting: Accounting = parse(meta, ACCOUNTING_KEY, path)?;
        let unacked: Vec<String> = parse(meta, UNACKED_KEY, path)?;
        let last_seq: BTreeMap<String, u64> = parse(meta, LAST_SEQ_KEY, path)?;
        let in_store = store.run_id()?;
        let run = match (meta.get(RUN_KEY).cloned(), in_store) {
            (Some(ours), Some(theirs)) if ours != theirs => {
                return Err(Error::State(format!(
                    "{} holds run {theirs}, but {} is of run {ours}: resume with the store of that run, or start a new run (--fresh deletes the store's run)",
                    store.describe(),
                    path.display()
                )))
            }
            (Some(ours), _) => ours,
            // A checkpoint from before run ids: it adopts the store's run, or starts one.
            (None, Some(theirs)) => theirs,
            (None, None) => format!("{:016x}", jointppo_policy::rng::random_u64()),
        };
        // A store that lost its data (a Redis restarted without persistence) gets the id again.
        store.set_run_id(&run)?;
        store.ack(&unacked)?;
        Self::start(
            agent,
            store,
            Some(path.to_path_buf()),
            accounting,
            run,
            last_seq,
        )
    }

    /// This run's id.
    pub fn run_id(&self) -> &str {
        &self.run
    }

    /// The agent being trained.
    pub fn agent(&self) -> &Agent {
        &self.agent
    }

    /// The agent, ending the trainer.
    pub fn into_agent(self) -> Agent {
        self.agent
    }

    /// Where every pulled entry went so far.
    pub fn accounting(&self) -> &Accounting {
        &self.accounting
    }

    /// Whether the run has its total environment steps, or has spent its time budget.
    pub fn finished(&self) -> bool {
        self.agent.budget_spent()
    }

    fn version(&self) -> u64 {
        self.agent.stats().updates
    }

    fn publish(&mut self) -> Result<()> {
        let bytes = params::encode(
            self.agent.policy(),
            self.agent.obs_normalizer(),
            self.version(),
            &self.fingerprint,
            &self.run,
        )?;
        self.published = bytes.clone();
        self.published_stats.record(
            self.version(),
            self.agent.obs_normalizer(),
            self.agent.config().asynchronous.max_policy_lag,
        );
        self.store.publish(self.version(), bytes)
    }

    /// Republishes the parameters (at most every [`PARAMS_CHECK`]) when the store's are
    /// missing, of another version, unreadable or not what this trainer published (overwritten
    /// or corrupted); a store that cannot be reached is an error.
    fn check_published(&mut self, notes: &mut Vec<String>) -> Result<()> {
        if self.params_checked.elapsed() < PARAMS_CHECK {
            return Ok(());
        }
        self.params_checked = Instant::now();
        let problem = match self.store.latest(None) {
            Ok(Some((v, bytes))) if v == self.version() && *bytes == self.published => {
                return Ok(())
            }
            Ok(Some((v, _))) if v != self.version() => {
                format!(
                    "version {v} where this trainer published {}",
                    self.version()
                )
            }
            Ok(Some(_)) => "not the bytes this trainer published".to_string(),
            Ok(None) => "missing".to_string(),
            // Unsigned, wrongly signed, of another type: republish (which fails in turn when
            // the store cannot be reached).
            Err(e) => e.to_string(),
        };
        notes.push(format!(
            "republished parameters version {}: the store's were {problem}",
            self.version()
        ));
        self.publish()
    }

    /// Counts the entry `id` as dropped for `reason`, with a note saying so and `why`.
    fn drop_entry(&mut self, id: &str, reason: DropReason, why: &str, notes: &mut Vec<String>) {
        *self
            .accounting
            .dropped
            .entry(reason.name().to_string())
            .or_default() += 1;
        notes.push(format!("dropped ({}) entry {id}: {why}", reason.name()));
    }

    /// Sorts a pulled entry into the batch or the dropped counts; an entry already pulled
    /// (delivered again after a reconnection) is not counted again.
    fn admit(&mut self, entry: Entry, batch: &mut Batch, notes: &mut Vec<String>) {
        if !self.pulled.insert(entry.id.clone()) {
            return;
        }
        self.accounting.received += 1;
        let checked = entry
            .segment
            .and_then(|segment| Ok((self.check(&segment)?, segment)));
        match checked {
            Err((reason, why)) => self.drop_entry(&entry.id, reason, &why, notes),
            Ok((stream, segment)) => {
                self.last_seq.insert(stream, segment.seq);
                batch.segments.push(segment);
                batch.segment_ids.push(entry.id.clone());
            }
        }
        batch.pulled.push(entry.id);
    }

    /// Whether `segment` may be trained on: its sampler stream's key, or why not.
    fn check(&self, segment: &Segment) -> std::result::Result<String, (DropReason, String)> {
        let origin = format!("from sampler `{}`", segment.sampler);
        if segment.run != self.run {
            return Err((
                DropReason::Foreign,
                format!(
                    "{origin}: of run {}, not this trainer's {}",
                    segment.run, self.run
                ),
            ));
        }
        if segment.fingerprint != self.fingerprint {
            return Err((
                DropReason::Foreign,
                format!(
                    "{origin}: config fingerprint {} is not this trainer's {}",
                    segment.fingerprint, self.fingerprint
                ),
            ));
        }
        segment
            .validate(&self.shape)
            .map_err(|e| (DropReason::Malformed, format!("{origin}: {e}")))?;
        let stream = format!("{}#{}", segment.sampler, segment.incarnation);
        if let Some(&last) = self.last_seq.get(&stream) {
            if segment.seq <= last {
                return Err((
                    DropReason::Duplicate,
                    format!(
                        "{origin}: sequence number {} after {last} of the same sampler",
                        segment.seq
                    ),
                ));
            }
        }
        if segment.version > self.version() {
            return Err((
                DropReason::FromTheFuture,
                format!(
                    "{origin}: parameter version {} is ahead of this trainer's {}",
                    segment.version,
                    self.version()
                ),
            ));
        }
        let lag = self.version() - segment.version;
        if lag > self.agent.config().asynchronous.max_policy_lag {
            return Err((DropReason::Stale, format!("{origin}: policy lag {lag}")));
        }
        Ok(stream)
    }

    /// Pulls one batch, trains on it, hands the update to `on_update` (which records it),
    /// checkpoints, publishes and acknowledges: a checkpointed update has been recorded, and
    /// one recorded but not checkpointed (the trainer killed in between) is redone on resume.
    /// An update that fails on a batch drops the batch (`untrainable`) and builds another.
    pub fn step(&mut self, on_update: &mut OnUpdate) -> Result<AsyncUpdate> {
        let received_before = self.accounting.received;
        let mut notes = Vec::new();
        loop {
            let batch = self.pull_batch(&mut notes)?;
            let lags: Vec<u64> = batch
                .segments
                .iter()
                .map(|s| self.version().saturating_sub(s.version))
                .collect();
            let mut by_sampler = BTreeMap::new();
            for s in &batch.segments {
                by_sampler.insert(s.sampler.clone(), s.samples_per_s);
            }
            if let Err(e) = self
                .agent
                .train_on_segments(&batch.segments, |v| self.published_stats.of(v))
            {
                let why = format!("the update on its batch failed: {e}");
                for id in &batch.segment_ids {
                    self.drop_entry(id, DropReason::Untrainable, &why, &mut notes);
                }
                self.save_and_ack(&batch.pulled)?;
                continue;
            }
            self.accounting.trained += batch.segments.len() as u64;
            let update = AsyncUpdate {
                version: self.version(),
                lag_min: lags.iter().copied().min().unwrap_or(0),
                lag_mean: lags.iter().sum::<u64>() as f64 / lags.len().max(1) as f64,
                lag_max: lags.iter().copied().max().unwrap_or(0),
                segments: batch.segments.len(),
                received: self.accounting.received - received_before,
                accounting: self.accounting.clone(),
                samples_per_s_by_sampler: by_sampler,
                samples_per_s: (self.agent.stats().global_step - self.steps_at_start) as f64
                    / self.started.elapsed().as_secs_f64().max(1e-9),
                notes,
            };
            on_update(self, &update)?;
            if let Some(path) = &self.checkpoint {
                self.save(path, &batch.pulled)?;
            }
            self.publish()?;
            self.store.ack(&batch.pulled)?;
            self.pulled.clear();
            return Ok(update);
        }
    }

    /// Pulls entries until the admitted segments fill a batch.
    fn pull_batch(&mut self, notes: &mut Vec<String>) -> Result<Batch> {
        let cfg = self.agent.config();
        let target = cfg.async_batch_size();
        let idle = Duration::from_secs_f64(cfg.asynchronous.idle_timeout_s);
        let per_segment = self.shape.n_envs.saturating_mul(self.shape.steps).max(1);
        let mut batch = Batch::default();
        let mut last_arrival = Instant::now();
        loop {
            let have: usize = batch.segments.iter().map(Segment::samples).sum();
            if have >= target {
                return Ok(batch);
            }
            self.check_published(notes)?;
            // No more entries than the batch still needs, so batches keep their configured size.
            let wanted = (target - have).div_ceil(per_segment);
            let entries = self.store.pull(wanted, Duration::from_millis(500))?;
            if entries.is_empty() {
                if self.store.stop_requested()? {
                    return Err(Error::State("the run was stopped while the trainer waited for experience (did a sampler fail?)".into()));
                }
                if last_arrival.elapsed() > idle {
                    return Err(Error::State(format!(
                        "no experience arrived for {:.0} s ({} samplers alive): are samplers running on {}?",
                        idle.as_secs_f64(),
                        self.store.live_samplers()?,
                        self.store.describe()
                    )));
                }
                continue;
            }
            last_arrival = Instant::now();
            for entry in entries {
                self.admit(entry, &mut batch, notes);
            }
        }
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
            (
                LAST_SEQ_KEY.to_string(),
                serde_json::to_string(&self.last_seq).map_err(json)?,
            ),
            (RUN_KEY.to_string(), self.run.clone()),
        ]);
        self.agent.save_with(path, &extra)
    }

    fn save_and_ack(&mut self, ids: &[String]) -> Result<()> {
        if let Some(path) = &self.checkpoint {
            self.save(path, ids)?;
        }
        self.store.ack(ids)?;
        self.pulled.clear();
        Ok(())
    }

    /// Ends the run: asks the samplers to stop, waits (at most `grace`) for them to leave, and
    /// counts what is still in the store as dropped (`run_ended`); returns those drops' notes.
    pub fn finish(&mut self, grace: Duration) -> Result<Vec<String>> {
        self.store.request_stop()?;
        let deadline = Instant::now() + grace;
        let mut notes = Vec::new();
        loop {
            let samplers_gone = self.store.live_samplers()? == 0 || Instant::now() > deadline;
            let entries = self.store.pull(64, Duration::from_millis(200))?;
            if entries.is_empty() && samplers_gone {
                break;
            }
            let mut ids = Vec::new();
            for entry in entries {
                if !self.pulled.insert(entry.id.clone()) {
                    continue;
                }
                self.accounting.received += 1;
                self.drop_entry(
                    &entry.id,
                    DropReason::RunEnded,
                    "still in the store when the run reached its total steps or time",
                    &mut notes,
                );
                ids.push(entry.id);
            }
            self.save_and_ack(&ids)?;
        }
        if let Some(path) = &self.checkpoint {
            self.save(path, &[])?;
        }
        Ok(notes)
    }
}
