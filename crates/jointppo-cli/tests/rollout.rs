//! `jointppo rollout` through the binary: it reproduces a Gymnasium fixture, and bad input
//! (unknown environment, wrong or non-finite action, missing models) is a clear error with a
//! non-zero exit, never a panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("jointppo-rollout-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn rollout(dir: &Path, env: &str, actions: &str, extra: &[&str]) -> Output {
    std::fs::write(dir.join("actions.json"), actions).unwrap();
    Command::new(env!("CARGO_BIN_EXE_jointppo"))
        .args(["rollout", "--env", env, "--actions"])
        .arg(dir.join("actions.json"))
        .arg("--output")
        .arg(dir.join("traj.json"))
        .args(extra)
        .output()
        .expect("the binary runs")
}

fn trajectory(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("traj.json")).unwrap()).unwrap()
}

/// Fails unless the run failed cleanly (exit status 1, not a panic's 101) saying `expected`.
fn assert_clear_error(out: &Output, expected: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    for text in expected {
        assert!(stderr.contains(text), "`{text}` not in: {stderr}");
    }
}

/// Replays the Gymnasium fixture `name` (one that starts from the model's initial state)
/// through `rollout`, its options given as `--option`s, and checks every recorded value.
fn reproduces_fixture(name: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../../tests/fixtures/mujoco/{name}.json"));
    let fixture: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let dir = tmp(name);
    let actions = fixture["actions"].to_string();
    let mut options = vec![format!(
        "max_episode_steps={}",
        fixture["max_episode_steps"]
    )];
    for (key, value) in fixture["options"].as_object().unwrap() {
        if key != "reset_noise_scale" {
            options.push(format!("{key}={value}"));
        }
    }
    let mut extra = vec!["--reset-noise-scale", "0", "--seed", "3"];
    for option in &options {
        extra.extend(["--option", option]);
    }
    let env = fixture["env"].as_str().unwrap();
    let out = rollout(&dir, env, &actions, &extra);
    assert!(
        out.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let traj = trajectory(&dir);
    let steps = fixture["reward"].as_array().unwrap().len();
    assert_eq!(traj["obs"].as_array().unwrap().len(), steps + 1, "{name}");
    assert_eq!(traj["terminated"], fixture["terminated"], "{name}");
    assert_eq!(traj["truncated"], fixture["truncated"], "{name}");
    let close = |a: &Value, b: &Value| (a.as_f64().unwrap() - b.as_f64().unwrap()).abs() <= 1e-9;
    for (ours, theirs) in traj["reward"]
        .as_array()
        .unwrap()
        .iter()
        .zip(fixture["reward"].as_array().unwrap())
    {
        assert!(close(ours, theirs), "{name}: reward {ours} vs {theirs}");
    }
    for recorded in fixture["obs"].as_array().unwrap() {
        let t = recorded[0].as_u64().unwrap() as usize;
        let ours = traj["obs"][t].as_array().unwrap();
        let theirs = recorded[1].as_array().unwrap();
        assert_eq!(ours.len(), theirs.len(), "{name}: obs {t}");
        for (a, b) in ours.iter().zip(theirs) {
            assert!(close(a, b), "{name}: obs {t}: {a} vs {b}");
        }
    }
}

#[test]
fn reproduces_the_gymnasium_hopper_fixture() {
    reproduces_fixture("hopper");
}

/// New ids and v5 options through the command line, from the model's initial state also where
/// Gymnasium's constructor has no reset_noise_scale (Reacher, Pusher, the v4 pendulums).
#[test]
fn reproduces_v5_and_new_task_fixtures() {
    for name in [
        "reacher_v5",
        "pusher_v5",
        "inverted_double_pendulum",
        "humanoid_standup_v5_options",
        "ant_v5_options",
    ] {
        reproduces_fixture(name);
    }
}

#[test]
fn trains_on_reacher_v5() {
    let dir = tmp("train-reacher");
    let out = Command::new(env!("CARGO_BIN_EXE_jointppo"))
        .args(["train", "--quiet", "--env", "Reacher-v5", "--steps", "256"])
        .args(["--seed", "1", "--set", "num_steps=128"])
        .args([
            "--set",
            "ppo.num_minibatches=2",
            "--set",
            "ppo.update_epochs=1",
        ])
        .arg("--out")
        .arg(dir.join("run"))
        .output()
        .expect("the binary runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let metrics = std::fs::read_to_string(dir.join("run/metrics.jsonl")).unwrap();
    let last: Value = serde_json::from_str(metrics.lines().last().unwrap()).unwrap();
    assert_eq!(last["global_step"], 256, "{last}");
    // Reacher's 50-step episodes end within the run.
    assert!(last["episodes"].as_u64().unwrap() > 0, "{last}");
}

#[test]
fn ant_with_contact_forces_observes_111_values() {
    let dir = tmp("ant");
    let out = rollout(
        &dir,
        "Ant-v4",
        "[[0,0,0,0,0,0,0,0]]",
        &["--option", "use_contact_forces=true"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(trajectory(&dir)["obs"][1].as_array().unwrap().len(), 111);
}

#[test]
fn unknown_environment_lists_the_known_ones() {
    let out = rollout(&tmp("unknown"), "Hopper-v3", "[[0,0,0]]", &[]);
    assert_clear_error(
        &out,
        &[
            "unknown environment `Hopper-v3`",
            "HalfCheetah-v4",
            "Humanoid-v4",
        ],
    );
}

#[test]
fn wrong_action_length_names_the_action() {
    let out = rollout(&tmp("length"), "Hopper-v4", "[[0,0,0],[0,0]]", &[]);
    assert_clear_error(&out, &["action 1", "has 2 elements, expected 3"]);
}

#[test]
fn non_finite_actions_are_refused() {
    let out = rollout(&tmp("huge"), "Hopper-v4", "[[0,1e400,0]]", &[]);
    assert_clear_error(&out, &["finite numbers", "out of range"]);
    let out = rollout(&tmp("nan"), "Hopper-v4", "[[NaN,0,0]]", &[]);
    assert_clear_error(&out, &["finite numbers"]);
}

/// An action finite in f64 but too large for the environment gives a reward JSON cannot hold:
/// refused, naming the action and the value, instead of a trajectory with a null in it.
#[test]
fn actions_too_large_for_the_environment_are_refused() {
    let dir = tmp("overflow");
    let out = rollout(&dir, "Hopper-v4", "[[0,0,0],[0,1e308,0]]", &[]);
    assert_clear_error(&out, &["action 1 of", "the reward is -inf"]);
    assert!(!dir.join("traj.json").exists());
}

#[test]
fn missing_models_say_where_they_were_looked_for() {
    let out = rollout(
        &tmp("models"),
        "Walker2d-v4",
        "[]",
        &["--models", "/nonexistent/models"],
    );
    assert_clear_error(
        &out,
        &[
            "/nonexistent/models/walker2d.xml not found",
            "--models",
            "scripts/setup",
        ],
    );
}

#[test]
fn bad_options_are_refused() {
    let out = rollout(
        &tmp("option"),
        "Hopper-v4",
        "[]",
        &["--option", "use_contact_forces=true"],
    );
    assert_clear_error(&out, &["Hopper-v4 has no such option"]);
    let out = rollout(
        &tmp("noise"),
        "Hopper-v4",
        "[]",
        &["--reset-noise-scale", "-1"],
    );
    assert_clear_error(&out, &["reset_noise_scale", "at least 0"]);
}

#[test]
fn options_of_the_other_version_are_refused() {
    let out = rollout(
        &tmp("v4-frame-skip"),
        "HalfCheetah-v4",
        "[]",
        &["--option", "frame_skip=2"],
    );
    assert_clear_error(&out, &["frame_skip", "HalfCheetah-v4 has no such option"]);
    let out = rollout(
        &tmp("v5-contact"),
        "Ant-v5",
        "[]",
        &["--option", "use_contact_forces=true"],
    );
    assert_clear_error(&out, &["use_contact_forces", "Ant-v5 has no such option"]);
    let out = rollout(
        &tmp("reacher-noise"),
        "Reacher-v5",
        "[]",
        &["--reset-noise-scale", "0.1"],
    );
    assert_clear_error(&out, &["reset_noise_scale", "Reacher-v5", "only 0"]);
}

#[test]
fn pusher_v4_is_refused_as_gymnasium_refuses_it() {
    let out = rollout(&tmp("pusher-v4"), "Pusher-v4", "[]", &[]);
    assert_clear_error(&out, &["Pusher-v4", "mujoco<3", "Pusher-v5"]);
    let dir = tmp("train-pusher-v4");
    let out = Command::new(env!("CARGO_BIN_EXE_jointppo"))
        .args(["train", "--quiet", "--env", "Pusher-v4", "--out"])
        .arg(dir.join("run"))
        .output()
        .expect("the binary runs");
    assert_clear_error(&out, &["Pusher-v4", "mujoco<3", "Pusher-v5"]);
}
