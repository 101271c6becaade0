//! What the Redis test files share: a real `redis-server` (Debian's package) on a free loopback
//! port, the trainer and sampler processes of a small run, and the accounting check (every
//! entry the stream accepted is trained on or counted as dropped).
#![allow(dead_code)] // each test file uses its own part

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::thread::sleep;
use std::time::{Duration, Instant};

use jointppo::experience::segment::Segment;

pub struct Redis {
    pub port: u16,
    dir: PathBuf,
    child: Child,
    /// Extra `redis-server` arguments (a password, ...), kept for restarts.
    extra: Vec<String>,
    /// `:PASSWORD@` or `USER:PASSWORD@` for URLs, empty without a password.
    auth: String,
    /// `redis://127.0.0.1`, or `rediss://localhost` for a server that speaks only TLS.
    base: String,
}

/// A free loopback port, and `dir` created for the server's files.
fn free_port(dir: &Path) -> u16 {
    std::fs::create_dir_all(dir).unwrap();
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

impl Redis {
    pub fn start(dir: &Path) -> Redis {
        Self::start_with(dir, &[], "")
    }

    /// A server started with `extra` arguments; `auth` is the URLs' `USER:PASSWORD@` part.
    pub fn start_with(dir: &Path, extra: &[&str], auth: &str) -> Redis {
        let port = free_port(dir);
        let extra: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
        let mut redis = Redis {
            port,
            dir: dir.to_path_buf(),
            child: Self::spawn(port, dir, &extra),
            extra,
            auth: auth.to_string(),
            base: "redis://127.0.0.1".into(),
        };
        redis.wait_ready();
        redis
    }

    /// A server that speaks only TLS, with the certificate `certs/server.crt` (for `localhost`)
    /// signed by `certs/ca.crt`; ready once `redis-cli --tls` gets an answer.
    pub fn start_tls(dir: &Path, certs: &Path) -> Redis {
        let port = free_port(dir);
        let file = |name: &str| certs.join(name).to_str().unwrap().to_string();
        let extra = vec![
            "--port".to_string(),
            "0".to_string(),
            "--tls-port".to_string(),
            port.to_string(),
            "--tls-cert-file".to_string(),
            file("server.crt"),
            "--tls-key-file".to_string(),
            file("server.key"),
            "--tls-ca-cert-file".to_string(),
            file("ca.crt"),
            "--tls-auth-clients".to_string(),
            "no".to_string(),
        ];
        let mut redis = Redis {
            port,
            dir: dir.to_path_buf(),
            child: Self::spawn(port, dir, &extra),
            extra,
            auth: String::new(),
            base: "rediss://localhost".into(),
        };
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            let ping = Command::new("redis-cli")
                .args(["--tls", "--cacert", &file("ca.crt"), "-h", "localhost"])
                .args(["-p", &port.to_string(), "PING"])
                .output()
                .unwrap();
            if String::from_utf8_lossy(&ping.stdout).contains("PONG") {
                return redis;
            }
            if Instant::now() > deadline {
                let _ = redis.child.kill();
                panic!("redis-server did not answer TLS on port {port}");
            }
            sleep(Duration::from_millis(100));
        }
    }

    fn spawn(port: u16, dir: &Path, extra: &[String]) -> Child {
        Command::new("redis-server")
            .args([
                "--port",
                &port.to_string(),
                "--bind",
                "127.0.0.1",
                "--save",
                "",
            ])
            .args([
                "--appendonly",
                "yes",
                "--appendfsync",
                "always",
                "--dir",
                dir.to_str().unwrap(),
            ])
            .args(extra)
            .stdout(Stdio::null())
            .spawn()
            .expect("redis-server must be installed (scripts/setup installs Debian's redis-server)")
    }

    fn wait_ready(&mut self) {
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline {
            // A server with a password answers NOAUTH, which is an answer too.
            if Self::command(self.port, "PING")
                .is_some_and(|r| r.contains("PONG") || r.contains("NOAUTH"))
            {
                return;
            }
            sleep(Duration::from_millis(50));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        panic!("redis-server did not answer on port {}", self.port);
    }

    /// Sends one inline command and returns the raw reply (servers without a password).
    pub fn command(port: u16, line: &str) -> Option<String> {
        let mut s = TcpStream::connect(("127.0.0.1", port)).ok()?;
        s.set_read_timeout(Some(Duration::from_secs(2))).ok()?;
        s.write_all(format!("{line}\r\n").as_bytes()).ok()?;
        let mut buf = vec![0u8; 65536];
        let n = s.read(&mut buf).ok()?;
        Some(String::from_utf8_lossy(&buf[..n]).into_owned())
    }

    pub fn url(&self) -> String {
        let (scheme, host) = self.base.split_once("://").unwrap();
        format!("{scheme}://{}{host}:{}/0", self.auth, self.port)
    }

    /// A client connection (with the server's password), for binary commands.
    pub fn client(&self) -> redis::Connection {
        let c = redis::Client::open(self.url()).unwrap();
        let conn = c
            .get_connection_with_timeout(Duration::from_secs(5))
            .unwrap();
        conn.set_read_timeout(Some(Duration::from_secs(10)))
            .unwrap();
        conn
    }

    /// Entries the experience stream ever accepted.
    pub fn entries_added(&self) -> u64 {
        let info: redis::Value = redis::cmd("XINFO")
            .arg("STREAM")
            .arg("jointppo:experience")
            .query(&mut self.client())
            .unwrap();
        let redis::Value::Array(fields) = info else {
            panic!("XINFO: {info:?}")
        };
        fields
            .chunks(2)
            .find(|kv| kv[0] == redis::Value::BulkString(b"entries-added".to_vec()))
            .and_then(|kv| match kv[1] {
                redis::Value::Int(n) => Some(n as u64),
                _ => None,
            })
            .expect("entries-added in XINFO")
    }

    pub fn restart(&mut self) {
        let _ = redis::cmd("SHUTDOWN").query::<redis::Value>(&mut self.client());
        let _ = self.child.wait();
        sleep(Duration::from_millis(300));
        self.child = Self::spawn(self.port, &self.dir, &self.extra);
        self.wait_ready();
    }

    /// Sends the server a signal (`STOP` freezes it, `CONT` thaws it).
    pub fn signal(&self, signal: &str) -> bool {
        Command::new("kill")
            .args([&format!("-{signal}"), &self.child.id().to_string()])
            .status()
            .is_ok_and(|s| s.success())
    }

    /// Adds an entry to the experience stream, as a forger would.
    pub fn xadd(&self, conn: &mut redis::Connection, fields: &[(&str, &[u8])]) {
        let mut cmd = redis::cmd("XADD");
        cmd.arg("jointppo:experience").arg("*");
        for (k, v) in fields {
            cmd.arg(*k).arg(*v);
        }
        let _: String = cmd.query(conn).unwrap();
    }

    /// The `data` of entries in the stream now (pending or not yet read).
    pub fn entries(&self, conn: &mut redis::Connection) -> Vec<Vec<u8>> {
        let reply: redis::Value = redis::cmd("XRANGE")
            .arg("jointppo:experience")
            .arg("-")
            .arg("+")
            .query(conn)
            .unwrap();
        let redis::Value::Array(entries) = reply else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for entry in entries {
            let redis::Value::Array(pair) = entry else {
                continue;
            };
            let Some(redis::Value::Array(fields)) = pair.get(1) else {
                continue;
            };
            for kv in fields.chunks(2) {
                if let [redis::Value::BulkString(k), redis::Value::BulkString(v)] = kv {
                    if k == b"data" {
                        out.push(v.clone());
                    }
                }
            }
        }
        out
    }

    /// Waits for a sampler's segment to appear in the stream and returns a copy of its bytes.
    pub fn capture_segment(&self) -> Vec<u8> {
        let mut conn = self.client();
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            if let Some(data) = self.entries(&mut conn).pop() {
                return data;
            }
            assert!(
                Instant::now() < deadline,
                "no segment appeared in the stream"
            );
            sleep(Duration::from_millis(5));
        }
    }
}

impl Drop for Redis {
    fn drop(&mut self) {
        self.signal("CONT");
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The binary under test; `JOINTPPO_BIN` runs these tests against another build (e.g. one
/// without a fix, to see its test fail).
pub fn bin() -> Command {
    let path = std::env::var("JOINTPPO_BIN").unwrap_or(env!("CARGO_BIN_EXE_jointppo").into());
    let mut c = Command::new(path);
    c.env("RUST_BACKTRACE", "0");
    c
}

pub fn config() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs/smoke.toml")
        .to_str()
        .unwrap()
        .to_string()
}

pub const RUN: [&str; 10] = [
    "--set",
    "total_timesteps=12288",
    "--set",
    "num_envs=4",
    "--set",
    "num_steps=64",
    "--set",
    "async.segment_len=32",
    "--set",
    "ppo.num_minibatches=4",
];

pub fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("jointppo-redis-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// A trainer starting a run in `out` (or resuming it, with `--resume` in `extra`).
pub fn trainer(redis: &Redis, out: &Path, extra: &[&str]) -> Child {
    trainer_on(&redis.url(), out, extra)
}

/// [`trainer`] on the store at `url`.
pub fn trainer_on(url: &str, out: &Path, extra: &[&str]) -> Child {
    let mut c = bin();
    c.args([
        "trainer",
        "--quiet",
        "--store",
        url,
        "--out",
        out.to_str().unwrap(),
    ]);
    if !extra.contains(&"--resume") {
        c.args(["--config", &config()]).args(RUN);
    }
    c.args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

pub fn start_trainer(redis: &Redis, out: &Path, resume: bool) -> Child {
    trainer(redis, out, if resume { &["--resume"] } else { &[] })
}

pub fn start_sampler(redis: &Redis, id: &str, extra: &[&str]) -> Child {
    sampler_on(&redis.url(), id, extra)
}

/// A sampler of the small run on the store at `url`.
pub fn sampler_on(url: &str, id: &str, extra: &[&str]) -> Child {
    let mut c = bin();
    c.args(["sampler", "--store", url, "--config", &config(), "--id", id]);
    if !extra.contains(&"--wait") {
        c.args(["--wait", "30"]);
    }
    c.args(RUN)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

pub fn updates_so_far(out: &Path) -> usize {
    std::fs::read_to_string(out.join("metrics.jsonl"))
        .map(|t| t.lines().count())
        .unwrap_or(0)
}

/// Waits until the trainer writing to `out` has logged `n` updates. The deadline is generous:
/// the suite's Redis tests run side by side, each with a trainer and samplers, and on a busy
/// two-core machine one update of the small run has taken over two minutes.
pub fn wait_for_updates(out: &Path, n: usize) {
    let deadline = Instant::now() + Duration::from_secs(300);
    while updates_so_far(out) < n {
        assert!(Instant::now() < deadline, "the trainer made no progress");
        sleep(Duration::from_millis(50));
    }
}

pub fn finish(child: Child, what: &str) -> Output {
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{what} failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Waits at most `limit` for `child` to exit; kills it (and panics) when it does not.
pub fn exits_within(mut child: Child, limit: Duration, what: &str) -> Output {
    let deadline = Instant::now() + limit;
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "{what} still ran after {limit:?}:\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        sleep(Duration::from_millis(100));
    }
    child.wait_with_output().unwrap()
}

/// Waits until the trainer writing to `out` has saved its first checkpoint.
pub fn wait_for_checkpoint(out: &Path) {
    let deadline = Instant::now() + Duration::from_secs(300);
    while !out.join("checkpoint.safetensors").exists() {
        assert!(Instant::now() < deadline, "the trainer saved no checkpoint");
        sleep(Duration::from_millis(50));
    }
}

/// The updates of metrics.jsonl, every line whole.
pub fn logged_updates(out: &Path) -> Vec<u64> {
    std::fs::read_to_string(out.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let line: serde_json::Value = serde_json::from_str(l).expect("whole JSON lines only");
            line["update"].as_u64().unwrap()
        })
        .collect()
}

/// The updates the trainer's checkpoint in `out` holds.
pub fn checkpointed_updates(out: &Path) -> u64 {
    jointppo::Agent::load(&out.join("checkpoint.safetensors"))
        .unwrap()
        .stats()
        .updates
}

/// Every drop the accounting counts was one warning line on the trainer's stderr, naming its
/// entry.
pub fn assert_every_drop_warned(trainer: &Output, acc: &serde_json::Value) {
    let stderr = String::from_utf8_lossy(&trainer.stderr);
    for (reason, count) in acc["dropped"].as_object().unwrap() {
        let warned = stderr
            .lines()
            .filter(|l| {
                l.starts_with(&format!("warning: dropped ({reason})")) && l.contains(" entry ")
            })
            .count();
        assert_eq!(Some(warned as u64), count.as_u64(), "{reason}: {stderr}");
    }
}

/// The trainer's final accounting, from its checkpoint.
pub fn accounting(out: &Path) -> serde_json::Value {
    let ckpt = jointppo_policy::container::read(&out.join("final.safetensors")).unwrap();
    serde_json::from_str(&ckpt.metadata["async_accounting"]).unwrap()
}

/// The trainer's final accounting, once checked: received == trained + sum(dropped).
pub fn assert_accounting_holds(out: &Path) -> serde_json::Value {
    let acc = accounting(out);
    let dropped: u64 = acc["dropped"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    let (received, trained) = (
        acc["received"].as_u64().unwrap(),
        acc["trained"].as_u64().unwrap(),
    );
    assert_eq!(received, trained + dropped, "{acc}");
    acc
}

/// The accounting holds and counts every entry the stream accepted.
pub fn assert_nothing_lost(redis: &Redis, out: &Path) -> serde_json::Value {
    let acc = assert_accounting_holds(out);
    assert_eq!(
        redis.entries_added(),
        acc["received"].as_u64().unwrap(),
        "entries produced vs accounted: {acc}"
    );
    acc
}

/// How many entries were dropped for `reason`.
pub fn dropped(acc: &serde_json::Value, reason: &str) -> u64 {
    acc["dropped"][reason].as_u64().unwrap_or(0)
}

/// An `n_envs` whose products with the small run's 32 steps (and obs_dim, a multiple of 4)
/// wrap around to those of its 4 environments: lengths computed without checks agree.
pub const WRAPPING_N_ENVS: usize = 4 + (1 << 62);

/// `real` cut to half its steps, every array consistent with that.
pub fn with_half_the_steps(real: &Segment) -> Segment {
    let mut half = real.clone();
    half.steps = real.steps / 2;
    let rows = half.steps * real.n_envs;
    let per_row = |v: &[f32]| v.len() / (real.steps * real.n_envs);
    let (obs_dim, k) = (per_row(&real.columns.obs), per_row(&real.columns.actions));
    half.columns.obs.truncate(rows * obs_dim);
    half.columns.actions.truncate(rows * k);
    half.columns.logp.truncate(rows * k);
    half.columns.active.truncate(rows * k);
    half.columns
        .head_masks
        .truncate(rows * (real.columns.head_masks.len() / (real.steps * real.n_envs)));
    half.columns.rewards.truncate(rows);
    half.columns.terminated.truncate(rows);
    half.columns.truncated = vec![false; rows];
    half.final_obs.clear();
    half
}
