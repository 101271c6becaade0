//! A run directory under faults: a checkpoint of another run, a metrics line torn by a kill, an
//! edited config.toml, a run that failed before its first checkpoint, a budget shorter than one
//! rollout; and the resolved config.toml, which must be the run's config as TOML.

mod common;

use std::path::Path;

use common::{jointppo, text, tmp, train_small as train};

fn resume(dir: &Path) -> std::process::Output {
    jointppo(&["train", "--quiet", "--resume", dir.to_str().unwrap()])
}

#[test]
fn a_resume_refuses_another_runs_checkpoint() {
    let (a, b) = (tmp("run-a"), tmp("run-b"));
    for dir in [&a, &b] {
        let out = train(dir, &["--stop-after-updates", "2"]);
        assert!(out.status.success(), "{}", text(&out));
    }
    let before = std::fs::read_to_string(a.join("metrics.jsonl")).unwrap();
    std::fs::copy(
        b.join("checkpoint.safetensors"),
        a.join("checkpoint.safetensors"),
    )
    .unwrap();
    let out = resume(&a);
    assert!(!out.status.success());
    assert!(
        text(&out).contains("belongs to another run"),
        "{}",
        text(&out)
    );
    let after = std::fs::read_to_string(a.join("metrics.jsonl")).unwrap();
    assert_eq!(before, after, "the refused resume touched metrics.jsonl");
    std::fs::remove_dir_all(a).unwrap();
    std::fs::remove_dir_all(b).unwrap();
}

#[test]
fn a_metrics_line_torn_by_a_kill_is_dropped_on_resume() {
    let dir = tmp("torn");
    assert!(train(&dir, &["--stop-after-updates", "3"]).status.success());
    let metrics = dir.join("metrics.jsonl");
    let mut text_now = std::fs::read_to_string(&metrics).unwrap();
    text_now.push_str("{\"global_step\": 1024, \"upd");
    std::fs::write(&metrics, text_now).unwrap();
    let out = resume(&dir);
    assert!(out.status.success(), "{}", text(&out));
    let updates: Vec<u64> = std::fs::read_to_string(&metrics)
        .unwrap()
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).expect("whole JSON lines only");
            v["update"].as_u64().unwrap()
        })
        .collect();
    assert_eq!(updates, (1..=12).collect::<Vec<_>>());
    std::fs::remove_dir_all(dir).unwrap();
}

/// A resume goes on with the checkpoint's config: an edit of config.toml is refused, naming
/// the key, rather than silently ignored.
#[test]
fn a_resume_refuses_an_edited_config_toml() {
    let dir = tmp("edited");
    assert!(train(&dir, &["--stop-after-updates", "2"]).status.success());
    let path = dir.join("config.toml");
    let config = std::fs::read_to_string(&path).unwrap();
    assert!(config.contains("total_timesteps = 3072"), "{config}");
    std::fs::write(
        &path,
        config.replace("total_timesteps = 3072", "total_timesteps = 6144"),
    )
    .unwrap();
    let out = resume(&dir);
    assert!(!out.status.success(), "{}", text(&out));
    for expected in [
        "config.toml was edited",
        "total_timesteps (3072 in the checkpoint, 6144 in config.toml)",
        "restore",
    ] {
        assert!(text(&out).contains(expected), "{}", text(&out));
    }
    std::fs::write(&path, config).unwrap();
    let out = resume(&dir);
    assert!(out.status.success(), "{}", text(&out));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_run_that_failed_before_its_first_checkpoint_can_be_started_again() {
    let dir = tmp("failed-early");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("metrics.jsonl"), "{\"update\": 1}\n").unwrap();
    let out = resume(&dir);
    assert!(!out.status.success());
    assert!(
        text(&out).contains("start it again with the same --out"),
        "{}",
        text(&out)
    );
    let out = train(&dir, &[]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("ended before its first checkpoint"),
        "{}",
        text(&out)
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_budget_shorter_than_one_rollout_is_refused() {
    let dir = tmp("short");
    let out = train(&dir, &["--set", "total_timesteps=100"]);
    assert!(!out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("`total_timesteps`: 100 is less than one rollout"),
        "{}",
        text(&out)
    );
}

#[test]
fn config_toml_is_the_resolved_config() {
    let dir = tmp("config-toml");
    assert!(train(&dir, &["--stop-after-updates", "1"]).status.success());
    let written = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(!written.contains("not representable"), "{written}");
    let reread = jointppo::Config::from_toml_with_overrides(&written, &[]).unwrap();
    let ckpt = jointppo_policy::container::read(&dir.join("checkpoint.safetensors")).unwrap();
    let resolved: jointppo::Config = ckpt.meta_json("config").unwrap();
    assert_eq!(reread, resolved);
    std::fs::remove_dir_all(dir).unwrap();
}
