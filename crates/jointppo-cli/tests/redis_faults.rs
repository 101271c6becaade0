//! Faults of a distributed run against a real `redis-server`, one test per fault: forged stream
//! entries with overflowing or short shapes (the trainer survives, they are dropped), replays,
//! reconnections and future versions (nothing trained twice), a frozen server (every command
//! times out, within the documented bound), corrupted parameters (the trainer republishes them),
//! another run's state on the prefix (refused, or cleared with --fresh, its segments foreign; a
//! new run's parameters new to the store whatever their version), who may write (passwords, ACL
//! users, a shared key signing segments and parameters), the trainer ending between checkpoint
//! and publish (every checkpointed update has its metrics line), another run's checkpoint or an
//! edited config.toml in a run directory (refused), and a warning for every drop.

mod redis_server;

use std::path::Path;
use std::thread::sleep;
use std::time::{Duration, Instant};

use jointppo::asynchronous::redis_store::{RedisStore, StoreOptions};
use jointppo::asynchronous::store::ExperienceStore;
use jointppo::experience::segment::Segment;
use redis_server::*;

const FORMAT: &[u8] = b"jointppo-segment";

fn forge(redis: &Redis, conn: &mut redis::Connection, segment: &Segment) {
    redis.xadd(
        conn,
        &[("format", FORMAT), ("data", &segment.to_bytes().unwrap())],
    );
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn write_key(dir: &Path, name: &str, key: &str) -> String {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, key).unwrap();
    path.to_str().unwrap().to_string()
}

/// Item 10: an `n_envs` whose products wrap around to the real lengths, and a segment of half
/// the steps, used to end the trainer ("capacity overflow", "lengths differ").
#[test]
fn forged_shapes_are_dropped_and_the_trainer_survives() {
    let dir = tmp("shapes");
    let redis = Redis::start(&dir.join("redis"));
    let out = dir.join("run");
    let trainer = start_trainer(&redis, &out, false);
    let s1 = start_sampler(&redis, "s1", &[]);
    let real = Segment::from_bytes(&redis.capture_segment(), "captured").unwrap();
    let mut conn = redis.client();
    let mut huge = real.clone();
    huge.incarnation ^= 1;
    huge.n_envs = WRAPPING_N_ENVS;
    let mut half = with_half_the_steps(&real);
    half.incarnation ^= 2;
    for _ in 0..3 {
        forge(&redis, &mut conn, &huge);
        forge(&redis, &mut conn, &half);
        huge.seq += 1;
        half.seq += 1;
    }
    let t = finish(trainer, "trainer");
    finish(s1, "sampler s1");
    let acc = assert_nothing_lost(&redis, &out);
    assert!(dropped(&acc, "malformed") >= 6, "{acc}");
    assert!(stderr(&t).contains("steps of"), "{}", stderr(&t));
    let _ = std::fs::remove_dir_all(dir);
}

/// Item 11: replays of an entry, versions ahead of the trainer's and connections killed while a
/// batch is being built: nothing is trained twice and the accounting holds.
#[test]
fn replays_reconnections_and_future_versions_are_not_trained_twice() {
    let dir = tmp("replays");
    let redis = Redis::start(&dir.join("redis"));
    let out = dir.join("run");
    // Batches of 8 segments, more than the samplers keep in the stream: the trainer spends
    // most of its time with a batch half built, where a killed connection makes it re-read
    // the entries it holds.
    let trainer = trainer(&redis, &out, &["--set", "async.batch_size=1024"]);
    let s1 = start_sampler(&redis, "s1", &[]);
    let s2 = start_sampler(&redis, "s2", &[]);
    let captured = redis.capture_segment();
    let mut conn = redis.client();
    // The same entry twice more: one of the three copies at most is trained.
    for _ in 0..2 {
        redis.xadd(&mut conn, &[("format", FORMAT), ("data", &captured)]);
    }
    let mut future = Segment::from_bytes(&captured, "captured").unwrap();
    future.incarnation ^= 7;
    future.version += 1000;
    forge(&redis, &mut conn, &future);
    for _ in 0..10 {
        let _: redis::Value = redis::cmd("CLIENT")
            .arg("KILL")
            .arg("TYPE")
            .arg("normal")
            .query(&mut conn)
            .unwrap();
        sleep(Duration::from_millis(300));
    }
    finish(trainer, "trainer");
    finish(s1, "sampler s1");
    finish(s2, "sampler s2");
    let acc = assert_nothing_lost(&redis, &out);
    assert!(dropped(&acc, "duplicate") >= 2, "{acc}");
    assert_eq!(dropped(&acc, "from_the_future"), 1, "{acc}");
    let _ = std::fs::remove_dir_all(dir);
}

/// Item 12: a frozen server (SIGSTOP) ends the sampler and the trainer with a timeout naming the
/// store, instead of a wait forever; the sampler within the documented bound: six attempts of at
/// most --store-timeout each (0.5 s more for a blocking read), connecting and every reply
/// included, and 15.5 s of back-off. (Each reconnection once waited two timeouts more, for the
/// client name redis-rs sends, and a pipeline one per command: about 60 s here.) The trainer may
/// be amid an update when the server freezes, so its limit is looser.
#[test]
fn a_frozen_redis_times_out_every_command_within_the_bound() {
    let dir = tmp("frozen");
    let redis = Redis::start(&dir.join("redis"));
    let out = dir.join("run");
    let timeout = 4.0;
    let fast = ["--store-timeout", "4"];
    let trainer = trainer(&redis, &out, &fast);
    let s1 = start_sampler(&redis, "s1", &fast);
    wait_for_updates(&out, 2);
    assert!(redis.signal("STOP"));
    let started = Instant::now();
    let bound = Duration::from_secs_f64(6.0 * (timeout + 0.5) + 15.5);
    let limit = bound.mul_f64(1.25);
    let sampler = exits_within(s1, limit, "a sampler on a frozen Redis");
    let trainer = exits_within(
        trainer,
        (2 * bound).saturating_sub(started.elapsed()),
        "a trainer on a frozen Redis",
    );
    assert!(redis.signal("CONT"));
    eprintln!("both gave up after {:?}", started.elapsed());
    for (what, out) in [("sampler", sampler), ("trainer", trainer)] {
        let err = stderr(&out);
        assert!(!out.status.success(), "{what}: {err}");
        assert!(
            err.contains("timed out") && err.contains(&redis.url()) && !err.contains("os error"),
            "{what}: {err}"
        );
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// Item 13: corrupted parameters (and version) are republished by the waiting trainer, and a
/// sampler that found them corrupted waits for good ones instead of the run stalling.
#[test]
fn corrupted_parameters_are_republished() {
    let dir = tmp("params");
    let redis = Redis::start(&dir.join("redis"));
    let out = dir.join("run");
    let trainer = start_trainer(&redis, &out, false);
    let mut conn = redis.client();
    let deadline = Instant::now() + Duration::from_secs(30);
    while redis::cmd("EXISTS")
        .arg("jointppo:params")
        .query::<u64>(&mut conn)
        .unwrap()
        == 0
    {
        assert!(Instant::now() < deadline, "no parameters published");
        sleep(Duration::from_millis(50));
    }
    let _: () = redis::cmd("MSET")
        .arg("jointppo:params")
        .arg(&b"\x08\x00\x00\x00\x00\x00\x00\x00{garbage"[..])
        .arg("jointppo:params:version")
        .arg(7)
        .query(&mut conn)
        .unwrap();
    let s1 = start_sampler(&redis, "s1", &[]);
    let t = finish(trainer, "trainer");
    finish(s1, "sampler s1");
    assert!(
        stderr(&t).contains("republished parameters"),
        "{}",
        stderr(&t)
    );
    assert_nothing_lost(&redis, &out);
    let _ = std::fs::remove_dir_all(dir);
}

/// Item 14: a fresh trainer on a prefix holding a killed run is refused (naming the prefix and
/// --fresh); with --fresh it clears it, and the old run's segments are dropped as foreign.
#[test]
fn another_runs_state_is_refused_or_cleared_and_its_segments_are_foreign() {
    let dir = tmp("runs");
    let redis = Redis::start(&dir.join("redis"));
    let (first, second) = (dir.join("first"), dir.join("second"));
    let mut killed = start_trainer(&redis, &first, false);
    let s1 = start_sampler(&redis, "s1", &[]);
    wait_for_updates(&first, 2);
    let old = redis.capture_segment();
    killed.kill().unwrap();
    let _ = killed.wait();
    let refused = exits_within(
        trainer(&redis, &second, &[]),
        Duration::from_secs(30),
        "a trainer on another run's prefix",
    );
    let err = stderr(&refused);
    assert!(
        !refused.status.success()
            && err.contains("prefix `jointppo`")
            && err.contains("another run")
            && err.contains("--fresh"),
        "{err}"
    );
    assert!(!second.join("metrics.jsonl").exists());
    let fresh = trainer(&redis, &second, &["--fresh"]);
    wait_for_updates(&second, 1);
    let mut conn = redis.client();
    redis.xadd(&mut conn, &[("format", FORMAT), ("data", &old)]);
    finish(fresh, "trainer with --fresh");
    // The sampler of the killed run followed the new run's parameters.
    finish(s1, "sampler s1");
    let acc = assert_nothing_lost(&redis, &second);
    assert!(dropped(&acc, "foreign") >= 1, "{acc}");
    let _ = std::fs::remove_dir_all(dir);
}

/// The store's side of following a new run: the parameters a sampler holds are "nothing new"
/// only for the same run and version, because every run counts its versions from 0.
#[test]
fn a_new_run_publishing_the_held_version_is_new_to_the_store() {
    let dir = tmp("held");
    let redis = Redis::start(&dir.join("redis"));
    let options = StoreOptions {
        timeout: Duration::from_secs(10),
        key: None,
    };
    let store = RedisStore::connect(&redis.url(), "held", "test", options).unwrap();
    assert!(
        store.latest(None).unwrap().is_none(),
        "nothing published yet"
    );
    store.set_run_id("old").unwrap();
    store.publish(0, b"old parameters".to_vec()).unwrap();
    let fetched = |held| store.latest(held).unwrap().map(|(v, p)| (v, p.to_vec()));
    assert_eq!(fetched(Some(("old", 0))), None);
    assert_eq!(
        fetched(Some(("old", 1))),
        Some((0, b"old parameters".to_vec()))
    );
    store.clear().unwrap();
    store.set_run_id("new").unwrap();
    store.publish(0, b"new parameters".to_vec()).unwrap();
    assert_eq!(
        fetched(Some(("old", 0))),
        Some((0, b"new parameters".to_vec()))
    );
    assert_eq!(fetched(Some(("new", 0))), None);
    let _ = std::fs::remove_dir_all(dir);
}

/// Passwords (`redis://:PASSWORD@`, an ACL user's `redis://USER:PASSWORD@`) and a shared key: a
/// sampler without the key is dropped as unauthenticated, one with another key refuses the
/// parameters, a wrong password is an authentication failure.
#[test]
fn passwords_and_a_shared_key_decide_who_may_write() {
    let dir = tmp("auth");
    let redis = Redis::start_with(&dir.join("redis"), &["--requirepass", "s3cret"], ":s3cret@");
    let mut conn = redis.client();
    let _: () = redis::cmd("ACL")
        .arg(&["SETUSER", "alice", "on", ">pw", "~*", "&*", "+@all"])
        .query(&mut conn)
        .unwrap();
    let key = write_key(&dir, "key", "a shared secret\n");
    let other_key = write_key(&dir, "other", "another secret");
    let out = dir.join("run");
    let signed = ["--key-file", key.as_str()];
    let trainer = trainer(&redis, &out, &signed);
    let alice = format!("redis://alice:pw@127.0.0.1:{}/0", redis.port);
    let s1 = sampler_on(&alice, "s1", &["--key-file", &key]);
    let unsigned = start_sampler(&redis, "unsigned", &[]);
    let wrong = start_sampler(&redis, "wrong", &["--key-file", &other_key, "--wait", "3"]);
    // A copy of a segment without a signature.
    let copy = redis.capture_segment();
    redis.xadd(&mut conn, &[("format", FORMAT), ("data", &copy)]);
    let wrong = exits_within(wrong, Duration::from_secs(60), "a sampler with another key");
    assert!(
        !wrong.status.success() && stderr(&wrong).contains("wrongly signed"),
        "{}",
        stderr(&wrong)
    );
    let t = finish(trainer, "trainer");
    finish(s1, "sampler s1");
    finish(unsigned, "unsigned sampler");
    assert!(stderr(&t).contains("unsigned"), "{}", stderr(&t));
    let acc = assert_nothing_lost(&redis, &out);
    assert!(dropped(&acc, "unauthenticated") >= 2, "{acc}");
    for url in [
        format!("redis://:wrong@127.0.0.1:{}/0", redis.port),
        format!("redis://127.0.0.1:{}/0", redis.port),
    ] {
        let started = Instant::now();
        let refused = bin()
            .args(["sampler", "--config", &config(), "--store", &url])
            .output()
            .unwrap();
        let err = stderr(&refused);
        assert!(
            !refused.status.success()
                && err.contains("authentication failed")
                && !err.contains("unreachable")
                && !err.contains("wrong@"),
            "{err}"
        );
        assert!(started.elapsed() < Duration::from_secs(10), "not retried");
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// A CA and a certificate for `localhost` signed by it, in `dir`.
fn make_certs(dir: &Path) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(
        dir.join("san.ext"),
        "subjectAltName=DNS:localhost,IP:127.0.0.1\n",
    )
    .unwrap();
    let ec = "-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 2";
    let steps = [
        format!("req -x509 {ec} -keyout ca.key -out ca.crt -subj /CN=jointppo-test-CA"),
        format!("req {ec} -keyout server.key -out server.csr -subj /CN=localhost"),
        "x509 -req -in server.csr -CA ca.crt -CAkey ca.key -CAcreateserial -out server.crt -days 2 -extfile san.ext".to_string(),
    ];
    for args in steps {
        let out = std::process::Command::new("openssl")
            .args(args.split(' '))
            .current_dir(dir)
            .output()
            .unwrap();
        assert!(out.status.success(), "openssl {args:?}: {}", stderr(&out));
    }
}

/// `rediss://`: a whole run over TLS, the server's CA trusted through `SSL_CERT_FILE` (the
/// system's trust store otherwise); a server whose certificate is not trusted is refused.
#[test]
fn a_run_over_tls() {
    let dir = tmp("tls");
    let certs = dir.join("certs");
    make_certs(&certs);
    let redis = Redis::start_tls(&dir.join("redis"), &certs);
    assert!(redis.url().starts_with("rediss://localhost:"));
    // Children inherit it; no other test of this file speaks TLS.
    std::env::set_var("SSL_CERT_FILE", certs.join("ca.crt"));
    let out = dir.join("run");
    let trainer = start_trainer(&redis, &out, false);
    let s1 = start_sampler(&redis, "s1", &[]);
    let untrusted = bin()
        .env_remove("SSL_CERT_FILE")
        .args(["sampler", "--config", &config(), "--store", &redis.url()])
        .args(["--store-timeout", "1"])
        .output()
        .unwrap();
    let err = stderr(&untrusted);
    assert!(
        !untrusted.status.success() && err.contains("certificate"),
        "{err}"
    );
    finish(trainer, "trainer over TLS");
    finish(s1, "sampler over TLS");
    assert_nothing_lost(&redis, &out);
    let _ = std::fs::remove_dir_all(dir);
}

/// Item 7: every checkpointed update has its metrics line, written whole. A trainer ended right
/// after a checkpoint (its publish refused by the store) has logged that update; a resume cuts
/// metrics.jsonl back to its checkpoint, without a line of a later update or one torn by a kill.
#[test]
fn a_checkpointed_update_always_has_its_metrics_line() {
    let dir = tmp("metrics");
    let redis = Redis::start(&dir.join("redis"));
    let mut conn = redis.client();
    let acl = |conn: &mut redis::Connection, rules: &[&str]| {
        let _: () = redis::cmd("ACL")
            .arg("SETUSER")
            .arg("trainer")
            .arg(rules)
            .query(conn)
            .unwrap();
    };
    acl(&mut conn, &["on", ">pw", "~*", "&*", "+@all"]);
    let url = format!("redis://trainer:pw@127.0.0.1:{}/0", redis.port);
    let out = dir.join("run");
    let trainer = trainer_on(&url, &out, &[]);
    let s1 = start_sampler(&redis, "s1", &[]);
    wait_for_updates(&out, 2);
    // The publish after the next checkpoint fails: the trainer ends there.
    acl(&mut conn, &["-mset"]);
    let ended = exits_within(trainer, Duration::from_secs(300), "a trainer refused MSET");
    assert!(!ended.status.success(), "{}", stderr(&ended));
    assert!(
        stderr(&ended).contains("publish parameters"),
        "{}",
        stderr(&ended)
    );
    let checkpointed = checkpointed_updates(&out);
    assert_eq!(logged_updates(&out), (1..=checkpointed).collect::<Vec<_>>());
    // As if killed after the next update's line (before its checkpoint), then amid the line after.
    let metrics = out.join("metrics.jsonl");
    let mut text = std::fs::read_to_string(&metrics).unwrap();
    let next = text.lines().last().unwrap().replace(
        &format!("\"update\":{checkpointed}"),
        &format!("\"update\":{}", checkpointed + 1),
    );
    text.push_str(&format!("{next}\n{}", &next[..next.len() / 2]));
    std::fs::write(&metrics, text).unwrap();
    acl(&mut conn, &["+mset"]);
    finish(trainer_on(&url, &out, &["--resume"]), "resumed trainer");
    finish(s1, "sampler s1");
    let updates = logged_updates(&out);
    assert_eq!(
        updates,
        (1..=checkpointed_updates(&out)).collect::<Vec<_>>()
    );
    assert_nothing_lost(&redis, &out);
    let _ = std::fs::remove_dir_all(dir);
}

/// Item 8: a distributed run's directory holds its run id, the one at PREFIX:run and in its
/// checkpoint, so a resume refuses another run's checkpoint there before touching the store;
/// and (item 10d) a config.toml edited since the checkpoint, naming the key.
#[test]
fn a_resumed_trainer_refuses_another_runs_checkpoint_and_an_edited_config() {
    let dir = tmp("rundir");
    let redis = Redis::start(&dir.join("redis"));
    let (ours, theirs) = (dir.join("ours"), dir.join("theirs"));
    for (out, prefix) in [(&ours, "ours"), (&theirs, "theirs")] {
        let mut t = trainer(&redis, out, &["--prefix", prefix]);
        let mut s = start_sampler(&redis, prefix, &["--prefix", prefix]);
        wait_for_checkpoint(out);
        for child in [&mut t, &mut s] {
            child.kill().unwrap();
            let _ = child.wait();
        }
        let id = std::fs::read_to_string(out.join("run_id.txt")).unwrap();
        let stored = Redis::command(redis.port, &format!("GET {prefix}:run")).unwrap();
        assert!(stored.contains(id.trim()), "{prefix}: {stored} vs {id}");
    }
    let checkpoint = ours.join("checkpoint.safetensors");
    let kept = dir.join("ours.safetensors");
    std::fs::rename(&checkpoint, &kept).unwrap();
    std::fs::copy(theirs.join("checkpoint.safetensors"), &checkpoint).unwrap();
    let resume = |out: &Path| {
        let child = trainer(&redis, out, &["--resume", "--prefix", "empty"]);
        exits_within(child, Duration::from_secs(60), "a refused resume")
    };
    let refused = resume(&ours);
    assert!(
        !refused.status.success() && stderr(&refused).contains("belongs to another run"),
        "{}",
        stderr(&refused)
    );
    let stored = Redis::command(redis.port, "EXISTS empty:run").unwrap();
    assert!(stored.contains(":0"), "the store was touched: {stored}");
    std::fs::rename(&kept, &checkpoint).unwrap();
    let config = ours.join("config.toml");
    let text = std::fs::read_to_string(&config).unwrap();
    std::fs::write(
        &config,
        text.replace("total_timesteps = 12288", "total_timesteps = 24576"),
    )
    .unwrap();
    let refused = resume(&ours);
    assert!(
        !refused.status.success()
            && stderr(&refused)
                .contains("total_timesteps (12288 in the checkpoint, 24576 in config.toml)"),
        "{}",
        stderr(&refused)
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// Item 10b: every drop is one warning line naming its entry and reason, those of the entries
/// left when the run ends (`run_ended`) too: a sampler far ahead of the trainer leaves many.
#[test]
fn every_drop_is_a_warning_naming_its_entry() {
    let dir = tmp("warnings");
    let redis = Redis::start(&dir.join("redis"));
    let out = dir.join("run");
    let trainer = trainer(&redis, &out, &["--set", "total_timesteps=2048"]);
    let s1 = start_sampler(&redis, "s1", &["--set", "async.queue_capacity=64"]);
    wait_for_updates(&out, 1);
    // Malformed, or `run_ended` when it comes after the last batch: warned either way.
    Redis::command(
        redis.port,
        "XADD jointppo:experience * format jointppo-segment data x",
    )
    .unwrap();
    let t = finish(trainer, "trainer");
    finish(s1, "sampler s1");
    let acc = assert_nothing_lost(&redis, &out);
    assert!(dropped(&acc, "run_ended") > 0, "{acc}");
    assert_every_drop_warned(&t, &acc);
    let _ = std::fs::remove_dir_all(dir);
}
