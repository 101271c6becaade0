//! The Redis experience store, for samplers and a trainer in separate processes or machines.
//!
//! Experience is a Redis Stream (`PREFIX:experience`) read through the consumer group
//! `trainers`: an entry stays pending for its reader until acknowledged, which the trainer does
//! only after training on it (or counting it as dropped) and checkpointing, so a trainer that
//! dies mid-batch reads its pending entries again when it restarts. Parameters are a versioned
//! value (`PREFIX:params` with `PREFIX:params:version`, written together) plus a notification
//! on the `PREFIX:params` channel; `PREFIX:run` names the run. Every attempt of a command
//! (connecting if need be, sending, every reply) has one deadline, and a command is retried a
//! bounded number of times across reconnections; then the caller gets a clear error
//! (unreachable, timed out, authentication failed) naming the store, instead of a hang.
//!
//! With a key ([`StoreOptions::key`]), segments carry an HMAC-SHA256 of their bytes (stream
//! field `mac`) and the parameters one at `PREFIX:params:mac`: the trainer drops unsigned or
//! wrongly signed entries (`unauthenticated`), samplers refuse such parameters.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::sleep;
use std::time::{Duration, Instant};

use hmac::{Hmac, Mac};
use redis::{Connection, ConnectionLike, RedisConnectionInfo, RedisResult, Value};
use sha2::Sha256;

use super::store::{DropReason, Entry, ExperienceStore};
use crate::error::{Error, Result};
use crate::experience::segment::{Segment, SEGMENT_FORMAT};

const GROUP: &str = "trainers";
/// Attempts per command (with reconnection and back-off between them) before giving up.
const ATTEMPTS: u32 = 6;

/// The back-off before attempt `attempt` (from 1): 0.5 s doubling to 8 s, 15.5 s in all.
fn backoff(attempt: u32) -> Duration {
    Duration::from_millis(250 << attempt.min(5))
}

/// How a store is reached and what it trusts.
#[derive(Clone, Debug)]
pub struct StoreOptions {
    /// How long one attempt of a command may take, connecting included (blocking reads: their
    /// block time plus this). A command gives up after 6 attempts (`ATTEMPTS`): within 6
    /// times this plus 15.5 s of back-off.
    pub timeout: Duration,
    /// The shared secret segments and parameters are signed with (HMAC-SHA256).
    pub key: Option<Vec<u8>>,
}

impl Default for StoreOptions {
    fn default() -> Self {
        StoreOptions {
            timeout: Duration::from_secs(10),
            key: None,
        }
    }
}

/// The Redis store: experience as a stream, parameters as a versioned value.
pub struct RedisStore {
    /// The URL without its password, for messages.
    url: String,
    /// Connects without the URL's login and database, which [`RedisStore::open`] selects
    /// within the attempt's deadline.
    client: redis::Client,
    login: RedisConnectionInfo,
    conn: Mutex<Option<Connection>>,
    prefix: String,
    consumer: String,
    /// Whether this consumer's pending entries (delivered before a restart) were read again.
    pending_read: AtomicBool,
    /// The id after which the re-reading of pending entries goes on (they stay pending until
    /// acknowledged, so reading from `0` again would return the same ones forever).
    pending_after: Mutex<String>,
    options: StoreOptions,
}

/// `url` with the password (if any) replaced by `***`.
fn redacted(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_string();
    };
    let authority = rest.split('/').next().unwrap_or("");
    match authority.rsplit_once('@') {
        Some((userinfo, _)) => {
            let user = userinfo.split(':').next().unwrap_or("");
            format!("{scheme}://{user}:***@{}", &rest[userinfo.len() + 1..])
        }
        None => url.to_string(),
    }
}

/// The HMAC-SHA256 of `data` under `key`, in hex.
fn sign(key: &[u8], data: &[u8]) -> String {
    let mut mac = Hmac::<Sha256>::new_from_slice(key).expect("HMAC takes keys of any length");
    mac.update(data);
    mac.finalize()
        .into_bytes()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Whether `mac` (hex) is the signature of `data` under `key` (compared in constant time).
fn verify(key: &[u8], data: &[u8], mac: &[u8]) -> bool {
    let Some(tag) = std::str::from_utf8(mac).ok().and_then(|hex| {
        (hex.len() % 2 == 0)
            .then(|| {
                (0..hex.len())
                    .step_by(2)
                    .map(|i| u8::from_str_radix(hex.get(i..i + 2)?, 16).ok())
                    .collect::<Option<Vec<u8>>>()
            })
            .flatten()
    }) else {
        return false;
    };
    let mut check = Hmac::<Sha256>::new_from_slice(key).expect("HMAC takes keys of any length");
    check.update(data);
    check.verify_slice(&tag).is_ok()
}

/// A connection whose every reply must come before one deadline, the attempt's. redis-rs
/// gives each read its own timeout, so a pipeline of k commands (or a login of k commands) to a
/// frozen server would wait k timeouts.
struct Within<'a> {
    conn: &'a mut Connection,
    deadline: Instant,
}

impl Within<'_> {
    /// Sets the socket's timeouts to what is left before the deadline.
    fn arm(&self) -> RedisResult<()> {
        let left = self.deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(std::io::Error::from(std::io::ErrorKind::TimedOut).into());
        }
        self.conn.set_read_timeout(Some(left))?;
        self.conn.set_write_timeout(Some(left))
    }
}

impl ConnectionLike for Within<'_> {
    fn req_packed_command(&mut self, cmd: &[u8]) -> RedisResult<Value> {
        Ok(self.req_packed_commands(cmd, 0, 1)?.remove(0))
    }

    /// Reads the replies one by one, giving up at the first failure (the caller drops the
    /// connection then).
    fn req_packed_commands(
        &mut self,
        cmd: &[u8],
        offset: usize,
        count: usize,
    ) -> RedisResult<Vec<Value>> {
        self.arm()?;
        self.conn.send_packed_command(cmd)?;
        let mut replies = Vec::with_capacity(count);
        for i in 0..offset + count {
            self.arm()?;
            let reply = self.conn.recv_response()?;
            if i >= offset {
                replies.push(reply);
            }
        }
        Ok(replies)
    }

    fn get_db(&self) -> i64 {
        self.conn.get_db()
    }

    fn check_connection(&mut self) -> bool {
        redis::cmd("PING").query::<String>(self).is_ok()
    }

    fn is_open(&self) -> bool {
        self.conn.is_open()
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

fn key(prefix: &str, name: &str) -> String {
    format!("{prefix}:{name}")
}

fn text(v: &Value) -> Option<String> {
    match v {
        Value::BulkString(b) => Some(String::from_utf8_lossy(b).into_owned()),
        Value::SimpleString(s) => Some(s.clone()),
        Value::Int(i) => Some(i.to_string()),
        _ => None,
    }
}

impl RedisStore {
    /// Connects to `url` (`redis://[[USER]:PASSWORD@]HOST:PORT/DB`, or `rediss://` for TLS),
    /// retrying a few times, and makes sure the stream and its consumer group exist.
    /// `consumer` names this reader in the group.
    pub fn connect(url: &str, prefix: &str, consumer: &str, options: StoreOptions) -> Result<Self> {
        let client = redis::Client::open(url).map_err(|e| Error::Store {
            store: redacted(url),
            reason: format!(
                "not a usable Redis URL (redis://[[USER]:PASSWORD@]HOST:PORT/DB or rediss://... for TLS): {e}"
            ),
        })?;
        if options.key.as_ref().is_some_and(|k| k.is_empty()) {
            return Err(Error::arg("key", "is empty"));
        }
        let info = client.get_connection_info().clone();
        let login = info.redis_settings().clone();
        // Without the library name redis-rs would send on connecting (two more replies to wait
        // for); the login is ours.
        let bare = info.set_redis_settings(RedisConnectionInfo::default().set_skip_set_lib_name());
        let store = RedisStore {
            url: redacted(url),
            client: redis::Client::open(bare).map_err(|e| Error::Store {
                store: redacted(url),
                reason: e.to_string(),
            })?,
            login,
            conn: Mutex::new(None),
            prefix: prefix.to_string(),
            consumer: consumer.to_string(),
            pending_read: AtomicBool::new(false),
            pending_after: Mutex::new("0".into()),
            options,
        };
        store.create_group()?;
        Ok(store)
    }

    fn create_group(&self) -> Result<()> {
        let stream = key(&self.prefix, "experience");
        self.run("create the consumer group", |c| {
            let created: redis::RedisResult<Value> = redis::cmd("XGROUP")
                .arg("CREATE")
                .arg(&stream)
                .arg(GROUP)
                .arg("0")
                .arg("MKSTREAM")
                .query(c);
            match created {
                Err(e) if e.code() == Some("BUSYGROUP") => Ok(Value::Okay),
                other => other,
            }
        })?;
        Ok(())
    }

    fn error(&self, reason: String) -> Error {
        Error::Store {
            store: format!("{} (prefix `{}`)", self.url, self.prefix),
            reason,
        }
    }

    /// Runs `f` on a connection, reconnecting and retrying on failure, at most [`ATTEMPTS`]
    /// times; each attempt (connecting, sending, every reply) ends by one deadline, the store
    /// timeout plus `extra` (a blocking read's block time) from its start, so a command gives
    /// up within `ATTEMPTS` times that plus the back-off. A refused password is not retried.
    fn run_for<T>(
        &self,
        what: &str,
        extra: Duration,
        f: impl Fn(&mut Within) -> RedisResult<T>,
    ) -> Result<T> {
        let mut guard = lock(&self.conn);
        let timeout = self.options.timeout;
        let mut last = String::new();
        let mut timed_out = false;
        for attempt in 0..ATTEMPTS {
            if attempt > 0 {
                sleep(backoff(attempt));
            }
            let deadline = Instant::now() + timeout + extra;
            if guard.is_none() {
                match self.open(deadline) {
                    Ok(c) => {
                        // Entries delivered on a lost connection are pending: read them again.
                        self.pending_read.store(false, Ordering::SeqCst);
                        *lock(&self.pending_after) = "0".into();
                        *guard = Some(c);
                    }
                    Err(e) if refused(&e) => return Err(self.refusal(what, &e)),
                    Err(e) => {
                        timed_out = e.is_timeout();
                        last = e.to_string();
                        continue;
                    }
                }
            }
            let conn = guard.as_mut().expect("connected above");
            match f(&mut Within { conn, deadline }) {
                Ok(v) => return Ok(v),
                Err(e) if refused(&e) => return Err(self.refusal(what, &e)),
                Err(e) if e.is_io_error() || e.is_connection_dropped() || e.is_timeout() => {
                    timed_out = e.is_timeout();
                    last = e.to_string();
                    *guard = None;
                }
                Err(e) => return Err(self.error(format!("{what}: {e}"))),
            }
        }
        Err(self.error(if timed_out {
            format!(
                "timed out: no reply within {:.1} s ({what}; {ATTEMPTS} attempts): is the server frozen or overloaded?",
                timeout.as_secs_f64()
            )
        } else {
            format!("unreachable ({what}; {ATTEMPTS} attempts): {last}")
        }))
    }

    /// [`RedisStore::run_for`] of a command that does not block.
    fn run<T>(&self, what: &str, f: impl Fn(&mut Within) -> RedisResult<T>) -> Result<T> {
        self.run_for(what, Duration::ZERO, f)
    }

    /// A new connection, logged in and on the URL's database by `deadline`.
    fn open(&self, deadline: Instant) -> RedisResult<Connection> {
        let left = deadline.saturating_duration_since(Instant::now());
        let mut conn = self
            .client
            .get_connection_with_timeout(left.max(Duration::from_millis(1)))?;
        let mut within = Within {
            conn: &mut conn,
            deadline,
        };
        if let Some(password) = self.login.password() {
            let mut auth = redis::cmd("AUTH");
            auth.arg(self.login.username()).arg(password);
            auth.query::<()>(&mut within)?;
        }
        if self.login.db() != 0 {
            redis::cmd("SELECT")
                .arg(self.login.db())
                .query::<()>(&mut within)?;
        }
        Ok(conn)
    }

    fn refusal(&self, what: &str, e: &redis::RedisError) -> Error {
        self.error(format!(
            "authentication failed ({what}): {e}; give the password in the URL as redis://:PASSWORD@HOST:PORT/DB or redis://USER:PASSWORD@HOST:PORT/DB"
        ))
    }

    fn read_group(&self, id: &str, max: usize, block: Option<Duration>) -> Result<Vec<Entry>> {
        let stream = key(&self.prefix, "experience");
        let extra = block.unwrap_or_default();
        let reply: Value = self.run_for("read experience", extra, |c| {
            let mut cmd = redis::cmd("XREADGROUP");
            cmd.arg("GROUP")
                .arg(GROUP)
                .arg(&self.consumer)
                .arg("COUNT")
                .arg(max);
            if let Some(b) = block {
                cmd.arg("BLOCK").arg(b.as_millis().max(1) as u64);
            }
            cmd.arg("STREAMS").arg(&stream).arg(id).query(c)
        })?;
        Ok(parse_entries(&reply, self.options.key.as_deref()))
    }
}

/// Whether the server refused this client's credentials (not worth retrying).
fn refused(e: &redis::RedisError) -> bool {
    e.kind() == redis::ErrorKind::AuthenticationFailed
        || matches!(e.code(), Some("WRONGPASS" | "NOAUTH" | "NOPERM"))
}

/// Entries of an XREADGROUP reply: `[[stream, [[id, [field, value, ...]], ...]]]`.
fn parse_entries(reply: &Value, key: Option<&[u8]>) -> Vec<Entry> {
    let Value::Array(streams) = reply else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for stream in streams {
        let Value::Array(parts) = stream else {
            continue;
        };
        let Some(Value::Array(entries)) = parts.get(1) else {
            continue;
        };
        for entry in entries {
            let Value::Array(pair) = entry else { continue };
            let Some(id) = pair.first().and_then(text) else {
                continue;
            };
            out.push(Entry {
                segment: decode_entry(pair.get(1), key),
                id,
            });
        }
    }
    out
}

/// The segment of an entry's `fields`, or why it cannot be used (the trainer's note names the
/// entry).
fn decode_entry(
    fields: Option<&Value>,
    key: Option<&[u8]>,
) -> std::result::Result<Segment, (DropReason, String)> {
    let malformed = |why: String| (DropReason::Malformed, why);
    let Some(Value::Array(fields)) = fields else {
        return Err(malformed("has no fields (deleted?)".into()));
    };
    let field = |name: &str| {
        fields
            .chunks(2)
            .find(|kv| kv.first().and_then(text).as_deref() == Some(name))
            .and_then(|kv| kv.get(1))
    };
    match field("format").and_then(text) {
        Some(f) if f == SEGMENT_FORMAT => {}
        Some(f) => {
            return Err((
                DropReason::Foreign,
                format!("format `{f}`, expected `{SEGMENT_FORMAT}`"),
            ))
        }
        None => return Err(malformed("has no `format` field".into())),
    }
    let Some(Value::BulkString(bytes)) = field("data") else {
        return Err(malformed("has no `data` field".into()));
    };
    if let Some(key) = key {
        let unauthenticated = |why: &str| {
            Err((
                DropReason::Unauthenticated,
                format!("{why} (the trainer has a key: --key-file)"),
            ))
        };
        match field("mac") {
            None => return unauthenticated("unsigned"),
            Some(Value::BulkString(mac)) if verify(key, bytes, mac) => {}
            Some(_) => return unauthenticated("wrongly signed"),
        }
    }
    Segment::from_bytes(bytes, "segment").map_err(|e| malformed(e.to_string()))
}

impl ExperienceStore for RedisStore {
    fn push(&self, segment: &Segment) -> Result<()> {
        let bytes = segment.to_bytes()?;
        let stream = key(&self.prefix, "experience");
        let mac = self.options.key.as_deref().map(|k| sign(k, &bytes));
        self.run("push experience", |c| {
            let mut cmd = redis::cmd("XADD");
            cmd.arg(&stream)
                .arg("*")
                .arg("format")
                .arg(SEGMENT_FORMAT)
                .arg("data")
                .arg(&bytes[..]);
            if let Some(mac) = &mac {
                cmd.arg("mac").arg(mac);
            }
            cmd.query::<Value>(c)
        })?;
        Ok(())
    }

    fn pull(&self, max: usize, timeout: Duration) -> Result<Vec<Entry>> {
        if !self.pending_read.load(Ordering::SeqCst) {
            let after = lock(&self.pending_after).clone();
            let pending = self.read_group(&after, max, None)?;
            if let Some(last) = pending.last() {
                *lock(&self.pending_after) = last.id.clone();
                return Ok(pending);
            }
            self.pending_read.store(true, Ordering::SeqCst);
        }
        self.read_group(">", max, Some(timeout))
    }

    fn ack(&self, ids: &[String]) -> Result<()> {
        if ids.is_empty() {
            return Ok(());
        }
        let stream = key(&self.prefix, "experience");
        self.run("acknowledge experience", |c| {
            redis::pipe()
                .cmd("XACK")
                .arg(&stream)
                .arg(GROUP)
                .arg(ids)
                .cmd("XDEL")
                .arg(&stream)
                .arg(ids)
                .query::<Value>(c)
        })?;
        Ok(())
    }

    fn publish(&self, version: u64, params: Vec<u8>) -> Result<()> {
        let (p, v, m) = (
            key(&self.prefix, "params"),
            key(&self.prefix, "params:version"),
            key(&self.prefix, "params:mac"),
        );
        let mac = self
            .options
            .key
            .as_deref()
            .map(|k| sign(k, &params))
            .unwrap_or_default();
        self.run("publish parameters", |c| {
            redis::pipe()
                .atomic()
                .cmd("MSET")
                .arg(&p)
                .arg(&params[..])
                .arg(&v)
                .arg(version)
                .arg(&m)
                .arg(&mac)
                .cmd("PUBLISH")
                .arg(&p)
                .arg(version)
                .query::<Value>(c)
        })?;
        Ok(())
    }

    fn latest(&self, current: Option<(&str, u64)>) -> Result<Option<(u64, Arc<Vec<u8>>)>> {
        let (r, p, v, m) = (
            key(&self.prefix, "run"),
            key(&self.prefix, "params"),
            key(&self.prefix, "params:version"),
            key(&self.prefix, "params:mac"),
        );
        // The cheap check first: the parameters are read only when they are new.
        let (run, version): (Option<String>, Option<String>) = self
            .run("read the run and parameter version", |c| {
                redis::cmd("MGET").arg(&r).arg(&v).query(c)
            })?;
        let Some(version) = version else {
            return Ok(None);
        };
        let held = run
            .as_deref()
            .zip(version.parse::<u64>().ok())
            .is_some_and(|published| Some(published) == current);
        if held {
            return Ok(None);
        }
        // Version, parameters and signature together, so they belong to each other.
        let (ver, bytes, mac): (Option<String>, Option<Vec<u8>>, Option<Vec<u8>>) = self
            .run("read the parameters", |c| {
                redis::cmd("MGET").arg(&v).arg(&p).arg(&m).query(c)
            })?;
        let (Some(ver), Some(bytes)) = (ver, bytes) else {
            return Ok(None);
        };
        let Ok(ver) = ver.parse::<u64>() else {
            return Err(Error::State(format!(
                "{}: the parameter version `{}` is not a number",
                self.describe(),
                ver.chars().take(40).collect::<String>()
            )));
        };
        if let Some(key) = &self.options.key {
            let why = match mac.as_deref() {
                None | Some([]) => Some("unsigned"),
                Some(mac) if !verify(key, &bytes, mac) => Some("wrongly signed"),
                Some(_) => None,
            };
            if let Some(why) = why {
                return Err(Error::State(format!(
                    "{}: the parameters at {p} are {why} for this --key-file: is the trainer running with the same key?",
                    self.describe()
                )));
            }
        }
        Ok(Some((ver, Arc::new(bytes))))
    }

    fn request_stop(&self) -> Result<()> {
        let k = key(&self.prefix, "stop");
        self.run("request stop", |c| {
            redis::cmd("SET").arg(&k).arg(1).query::<Value>(c)
        })?;
        Ok(())
    }

    fn clear_stop(&self) -> Result<()> {
        let k = key(&self.prefix, "stop");
        self.run("clear stop", |c| {
            redis::cmd("DEL").arg(&k).query::<Value>(c)
        })?;
        Ok(())
    }

    fn stop_requested(&self) -> Result<bool> {
        let k = key(&self.prefix, "stop");
        self.run("read stop", |c| {
            redis::cmd("EXISTS").arg(&k).query::<bool>(c)
        })
    }

    fn backlog(&self) -> Result<usize> {
        let stream = key(&self.prefix, "experience");
        // Acknowledged entries are deleted, so the stream holds what awaits training: the
        // entries not yet delivered, plus those a trainer holds in the batch it is building.
        let (len, pending): (usize, Value) = self.run("read the backlog", |c| {
            redis::pipe()
                .cmd("XLEN")
                .arg(&stream)
                .cmd("XPENDING")
                .arg(&stream)
                .arg(GROUP)
                .query(c)
        })?;
        let pending = match pending {
            Value::Array(summary) => summary
                .first()
                .and_then(text)
                .and_then(|n| n.parse().ok())
                .unwrap_or(0),
            _ => 0,
        };
        Ok(len.saturating_sub(pending))
    }

    fn produced(&self) -> Result<u64> {
        let stream = key(&self.prefix, "experience");
        let info: Value = self.run("read stream info", |c| {
            redis::cmd("XINFO").arg("STREAM").arg(&stream).query(c)
        })?;
        let Value::Array(fields) = info else {
            return Ok(0);
        };
        Ok(fields
            .chunks(2)
            .find(|kv| kv.first().and_then(text).as_deref() == Some("entries-added"))
            .and_then(|kv| kv.get(1).and_then(text))
            .and_then(|n| n.parse().ok())
            .unwrap_or(0))
    }

    fn heartbeat(&self, sampler: &str, alive_for: Duration) -> Result<()> {
        let k = key(&self.prefix, &format!("sampler:{sampler}"));
        let ms = alive_for.as_millis().max(1) as u64;
        self.run("heartbeat", |c| {
            redis::cmd("SET")
                .arg(&k)
                .arg(1)
                .arg("PX")
                .arg(ms)
                .query::<Value>(c)
        })?;
        Ok(())
    }

    fn leave(&self, sampler: &str) -> Result<()> {
        let k = key(&self.prefix, &format!("sampler:{sampler}"));
        self.run("leave", |c| redis::cmd("DEL").arg(&k).query::<Value>(c))?;
        Ok(())
    }

    fn live_samplers(&self) -> Result<usize> {
        let pattern = key(&self.prefix, "sampler:*");
        let keys: Vec<String> = self.run("list samplers", |c| {
            redis::cmd("KEYS").arg(&pattern).query(c)
        })?;
        Ok(keys.len())
    }

    fn run_id(&self) -> Result<Option<String>> {
        let k = key(&self.prefix, "run");
        self.run("read the run id", |c| redis::cmd("GET").arg(&k).query(c))
    }

    fn set_run_id(&self, run: &str) -> Result<()> {
        let k = key(&self.prefix, "run");
        self.run("write the run id", |c| {
            redis::cmd("SET").arg(&k).arg(run).query::<Value>(c)
        })?;
        Ok(())
    }

    fn holds_state(&self) -> Result<bool> {
        let keys = ["run", "params", "params:version"].map(|n| key(&self.prefix, n));
        let stream = key(&self.prefix, "experience");
        let (exist, len): (usize, usize) = self.run("look for a run's state", |c| {
            redis::pipe()
                .cmd("EXISTS")
                .arg(&keys[..])
                .cmd("XLEN")
                .arg(&stream)
                .query(c)
        })?;
        Ok(exist > 0 || len > 0)
    }

    fn clear(&self) -> Result<()> {
        let pattern = key(&self.prefix, "*");
        self.run("delete the run's state", |c| {
            let keys: Vec<String> = redis::cmd("KEYS").arg(&pattern).query(c)?;
            if keys.is_empty() {
                return Ok(Value::Nil);
            }
            redis::cmd("DEL").arg(&keys).query::<Value>(c)
        })?;
        self.pending_read.store(false, Ordering::SeqCst);
        *lock(&self.pending_after) = "0".into();
        self.create_group()
    }

    fn describe(&self) -> String {
        format!("the Redis store {} (prefix `{}`)", self.url, self.prefix)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passwords_are_redacted_from_urls() {
        for (url, shown) in [
            ("redis://h:6379/0", "redis://h:6379/0"),
            ("redis://:pw@h:6379/0", "redis://:***@h:6379/0"),
            ("rediss://alice:pw@h:6380/1", "rediss://alice:***@h:6380/1"),
            ("redis://h:6379/0?x=a@b", "redis://h:6379/0?x=a@b"),
            ("redis://:p@ss@h:6379", "redis://:***@h:6379"),
        ] {
            assert_eq!(redacted(url), shown);
        }
    }

    #[test]
    fn signatures_verify_only_with_the_key_and_the_bytes() {
        let mac = sign(b"key", b"data");
        assert_eq!(mac.len(), 64);
        assert!(verify(b"key", b"data", mac.as_bytes()));
        assert!(!verify(b"other", b"data", mac.as_bytes()));
        assert!(!verify(b"key", b"datb", mac.as_bytes()));
        for forged in ["", "zz", "abc", &mac[..62], "é"] {
            assert!(!verify(b"key", b"data", forged.as_bytes()), "{forged}");
        }
    }
}
