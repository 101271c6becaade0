//! The experience store between samplers and the trainer, and why an entry was not trained on.

use std::time::Duration;

use crate::error::Result;
use crate::experience::segment::Segment;

/// Why an accepted entry was not trained on. Every accepted entry is either trained on or
/// counted under one of these.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum DropReason {
    /// Produced by parameters more than `max_policy_lag` versions old.
    Stale,
    /// Not decodable, or its lengths or values are wrong.
    Malformed,
    /// Produced under another config or wire format, or for another run on the same store.
    Foreign,
    /// The same experience as an entry already trained on or in the batch (a replay, or a
    /// sampler's retried push): same sampler, incarnation and sequence number.
    Duplicate,
    /// Produced by a parameter version the trainer has not published (forged, or from a trainer
    /// that published and died before checkpointing).
    FromTheFuture,
    /// Unsigned or wrongly signed, where the trainer has a key (`--key-file`).
    Unauthenticated,
    /// Passed every check but the update on its batch failed; the whole batch is dropped.
    Untrainable,
    /// Still in the store when the run reached its total steps or time.
    RunEnded,
}

impl DropReason {
    /// The reason's name, as the accounting and the logs key it.
    pub fn name(self) -> &'static str {
        match self {
            DropReason::Stale => "stale",
            DropReason::Malformed => "malformed",
            DropReason::Foreign => "foreign",
            DropReason::Duplicate => "duplicate",
            DropReason::FromTheFuture => "from_the_future",
            DropReason::Unauthenticated => "unauthenticated",
            DropReason::Untrainable => "untrainable",
            DropReason::RunEnded => "run_ended",
        }
    }
}

/// One pulled entry: its store id, and the segment or why it cannot be used.
pub struct Entry {
    /// The entry's id in the store (what acknowledging takes).
    pub id: String,
    /// The decoded segment, or why it was dropped and a note naming the entry.
    pub segment: std::result::Result<Segment, (DropReason, String)>,
}

/// Where samplers push segments and the trainer pulls them, and where the trainer publishes
/// versioned parameters. Implementations: [`super::memory::MemoryStore`] (threads in one
/// process) and `redis_store::RedisStore` (processes on one or several machines; the `redis` feature).
pub trait ExperienceStore: Send + Sync {
    /// Stores one segment; blocks while the store is full (in-process) and fails only when the
    /// store cannot be reached.
    fn push(&self, segment: &Segment) -> Result<()>;
    /// Up to `max` entries, waiting at most `timeout` for the first. Entries stay pending until
    /// [`ExperienceStore::ack`]: a trainer that dies before acknowledging gets them again.
    fn pull(&self, max: usize, timeout: Duration) -> Result<Vec<Entry>>;
    /// Marks entries as done with (trained on or counted as dropped).
    fn ack(&self, ids: &[String]) -> Result<()>;
    /// Publishes encoded parameters as `version`.
    fn publish(&self, version: u64, params: Vec<u8>) -> Result<()>;
    /// The latest published parameters unless they are `current`, the run and version a sampler
    /// holds (a sampler follows the trainer both forwards and, after a trainer resumed from an
    /// older checkpoint, backwards). Every run counts its versions from 0, so a new run on the
    /// store (`--fresh`) is new whatever its version. A store with a key fails on unsigned or
    /// wrongly signed parameters.
    fn latest(
        &self,
        current: Option<(&str, u64)>,
    ) -> Result<Option<(u64, std::sync::Arc<Vec<u8>>)>>;
    /// Tells samplers to stop after their current segment.
    fn request_stop(&self) -> Result<()>;
    /// Withdraws a stop request (a trainer starting or resuming a run).
    fn clear_stop(&self) -> Result<()>;
    /// Whether a stop was requested.
    fn stop_requested(&self) -> Result<bool>;
    /// Entries accepted and not yet pulled (samplers wait while it is at capacity).
    fn backlog(&self) -> Result<usize>;
    /// Entries accepted since the store was created (for the accounting of lost experience).
    fn produced(&self) -> Result<u64>;
    /// A sampler announces it is alive (and for how long, without another announcement).
    fn heartbeat(&self, sampler: &str, alive_for: Duration) -> Result<()>;
    /// A sampler announces it has stopped.
    fn leave(&self, sampler: &str) -> Result<()>;
    /// Samplers alive now.
    fn live_samplers(&self) -> Result<usize>;
    /// The run the store belongs to (set by the trainer that started it).
    fn run_id(&self) -> Result<Option<String>>;
    /// Names the run the store belongs to.
    fn set_run_id(&self, run: &str) -> Result<()>;
    /// Whether the store holds anything of a run: a run id, parameters or experience.
    fn holds_state(&self) -> Result<bool>;
    /// Deletes everything of the run it holds (a trainer started with `--fresh`).
    fn clear(&self) -> Result<()>;
    /// Where the store is, for messages (a URL without its password, and the prefix).
    fn describe(&self) -> String;
}
