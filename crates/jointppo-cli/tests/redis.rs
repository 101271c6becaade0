//! Distributed asynchronous training through a real `redis-server` (Debian's package, started
//! here on a free loopback port): trainer and sampler processes, a sampler killed and replaced,
//! the trainer killed and resumed, Redis restarted mid-run, garbage stream entries, and Redis
//! unreachable. After every run, each entry the stream accepted is trained on or counted as
//! dropped, and the trainer's TensorBoard events match its metrics.jsonl.

mod events;
mod redis_server;

use std::time::{Duration, Instant};

use redis_server::*;

#[test]
fn trainer_and_two_samplers_with_a_sampler_killed_and_replaced() {
    let dir = tmp("e2e");
    let redis = Redis::start(&dir.join("redis"));
    let out = dir.join("run");
    let trainer = start_trainer(&redis, &out, false);
    let s1 = start_sampler(&redis, "s1", &[]);
    let mut s2 = start_sampler(&redis, "s2", &[]);
    wait_for_updates(&out, 3);
    s2.kill().unwrap();
    let _ = s2.wait();
    // Foreign and malformed entries in the stream are counted, not fatal.
    for entry in [
        "format jointppo-segment data garbage",
        "format something-else data x",
        "hello world",
    ] {
        Redis::command(redis.port, &format!("XADD jointppo:experience * {entry}")).unwrap();
    }
    let s3 = start_sampler(&redis, "s3", &[]);
    let t = finish(trainer, "trainer");
    finish(s1, "sampler s1");
    finish(s3, "sampler s3");
    assert!(
        String::from_utf8_lossy(&t.stdout).contains("trained 12"),
        "{}",
        String::from_utf8_lossy(&t.stdout)
    );
    let acc = assert_nothing_lost(&redis, &out);
    assert!(acc["dropped"]["malformed"].as_u64().unwrap() >= 2, "{acc}");
    assert!(acc["dropped"]["foreign"].as_u64().unwrap() >= 1, "{acc}");
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(out.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    for key in [
        "policy_lag_min",
        "policy_lag_mean",
        "policy_lag_max",
        "segments_received",
        "segments_dropped",
        "samples_per_s_by_sampler",
        "sps",
        "unclipped_sample_frac",
    ] {
        assert!(
            lines.last().unwrap().get(key).is_some(),
            "metrics lack {key}"
        );
    }
    events::assert_mirrors_metrics(&out);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn trainer_killed_and_resumed_and_redis_restarted() {
    let dir = tmp("faults");
    let mut redis = Redis::start(&dir.join("redis"));
    let out = dir.join("run");
    let mut trainer = start_trainer(&redis, &out, false);
    let s1 = start_sampler(&redis, "s1", &[]);
    let s2 = start_sampler(&redis, "s2", &[]);
    wait_for_updates(&out, 3);
    trainer.kill().unwrap();
    let _ = trainer.wait();
    let trainer = start_trainer(&redis, &out, true);
    wait_for_updates(&out, 8);
    redis.restart();
    finish(trainer, "resumed trainer");
    finish(s1, "sampler s1");
    finish(s2, "sampler s2");
    assert_nothing_lost(&redis, &out);
    // The resumed trainer rebuilt the event file from metrics.jsonl, then appended to it.
    events::assert_mirrors_metrics(&out);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn mismatched_configs_and_unreachable_redis_fail_clearly() {
    let dir = tmp("errors");
    let redis = Redis::start(&dir.join("redis"));
    let out = dir.join("run");
    let mut trainer = start_trainer(&redis, &out, false);
    let other = start_sampler(
        &redis,
        "other",
        &["--set", "network.kind=mlp", "--set", "network.hidden=[32]"],
    );
    let result = other.wait_with_output().unwrap();
    trainer.kill().unwrap();
    let _ = trainer.wait();
    assert!(!result.status.success());
    assert!(
        String::from_utf8_lossy(&result.stderr).contains("another config"),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let started = Instant::now();
    let unreachable = bin()
        .args([
            "trainer",
            "--store",
            "redis://127.0.0.1:1/0",
            "--config",
            &config(),
            "--out",
        ])
        .arg(dir.join("nowhere"))
        .output()
        .unwrap();
    assert!(!unreachable.status.success());
    let err = String::from_utf8_lossy(&unreachable.stderr);
    assert!(
        err.contains("redis://127.0.0.1:1/0") && err.contains("unreachable"),
        "{err}"
    );
    assert!(
        started.elapsed() < Duration::from_secs(40),
        "bounded retries, no hang"
    );
    let bad_url = bin()
        .args(["sampler", "--store", "http://nope", "--config", &config()])
        .output()
        .unwrap();
    assert!(
        !bad_url.status.success() && String::from_utf8_lossy(&bad_url.stderr).contains("Redis URL")
    );
    let _ = std::fs::remove_dir_all(dir);
}
