//! Bad input and faults through the core's public interface: configs past the machine's
//! limits, hostile checkpoints, rewards that overflow an update, files that are not files,
//! concurrent saves and flipped bits. Each case fails cleanly and leaves what it touched usable.

mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::{config, run, Parts};
use jointppo::envs::VecEnv;
use jointppo::{Agent, Config, Error};
use jointppo_policy::container;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("jointppo-hard-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The error of building an agent of `configs/{name}.toml` with `overrides`; it must come fast.
fn refused_in(name: &str, overrides: &[&str]) -> String {
    let text = std::fs::read_to_string(format!(
        "{}/../../configs/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let started = Instant::now();
    let err = Config::from_toml_with_overrides(&text, &overrides)
        .and_then(Agent::new)
        .err()
        .unwrap_or_else(|| panic!("{overrides:?} was accepted"));
    assert!(
        started.elapsed() < Duration::from_secs(2),
        "refused only after work"
    );
    err.to_string()
}

fn refused(overrides: &[&str]) -> String {
    refused_in("code-lock", overrides)
}

#[test]
fn configs_past_the_machine_are_refused_before_anything_is_allocated() {
    let threads = refused(&["torch_threads=100000"]);
    assert!(
        threads.contains("`torch_threads`") && threads.contains("per core"),
        "{threads}"
    );
    let envs = refused(&[
        "num_envs=1000000000",
        "num_steps=128",
        "total_timesteps=1000000000000000000",
    ]);
    assert!(
        envs.contains("`num_envs`") && envs.contains("memory limit"),
        "{envs}"
    );
    let dim = refused_in("smoke", &["env.dim=1000000000"]);
    assert!(
        dim.contains("`env.dim`: 1000000000 is not in [1, 65536]"),
        "{dim}"
    );
    let hidden = refused(&["network.kind=\"mlp\"", "network.hidden=[1000000000]"]);
    assert!(
        hidden.contains("`network`") && hidden.contains("networks"),
        "{hidden}"
    );
    let overflow = refused(&["num_envs=4294967296", "num_steps=4294967296"]);
    assert!(overflow.contains("overflows"), "{overflow}");
    let short = refused(&["total_timesteps=10"]);
    assert!(short.contains("less than one rollout"), "{short}");
    // The limit is the config's to set: a small one refuses what the default allows.
    let small = refused(&[
        "memory_limit_mb=1",
        "num_steps=8192",
        "total_timesteps=100000000",
    ]);
    assert!(
        small.contains("memory_limit_mb") && small.contains("would need"),
        "{small}"
    );
}

/// A trained agent's checkpoint, and the envs and observations to go on with.
fn trained(dir: &Path, overrides: &[&str]) -> (PathBuf, Config) {
    let mut extra = vec![
        "num_envs=2",
        "num_steps=8",
        "ppo.num_minibatches=2",
        "total_timesteps=4096",
    ];
    extra.extend_from_slice(overrides);
    let cfg = config("code-lock", &extra);
    let mut envs = VecEnv::from_config(cfg.env.as_ref().unwrap(), 2, 3).unwrap();
    let mut obs = envs.reset();
    let mut agent = Agent::new(cfg.clone()).unwrap();
    run(&mut agent, &mut envs, &mut obs, 21);
    let path = dir.join("good.safetensors");
    agent.save(&path).unwrap();
    (path, cfg)
}

/// Writes `path`'s checkpoint again with `edit` applied to its state JSON and f32 arrays.
fn rewrite(
    path: &Path,
    out: &Path,
    edit: impl FnOnce(&mut serde_json::Value, &mut Vec<(String, Vec<usize>, Vec<f32>)>),
) {
    let mut parts = Parts::of(&container::read(path).unwrap());
    let mut state: serde_json::Value = serde_json::from_str(&parts.metadata["state"]).unwrap();
    edit(&mut state, &mut parts.f32s);
    parts.metadata.insert("state".into(), state.to_string());
    parts.write(out);
}

fn set_array(arrays: &mut [(String, Vec<usize>, Vec<f32>)], name: &str, f: impl Fn(&mut Vec<f32>)) {
    let (_, shape, data) = arrays.iter_mut().find(|(n, _, _)| n == name).unwrap();
    f(data);
    if name.starts_with("rollout.") {
        *shape = vec![data.len()];
    }
}

#[test]
fn hostile_checkpoints_are_refused_naming_what_is_wrong() {
    let dir = tmp("hostile");
    let (good, _) = trained(&dir, &["ppo.norm_reward=true"]);
    type Edit = fn(&mut serde_json::Value, &mut Vec<(String, Vec<usize>, Vec<f32>)>);
    let cases: Vec<(&str, &str, Edit)> = vec![
        (
            "empty obs_norm mean",
            "obs_norm.stats has 0 means",
            |s, _| s["obs_norm"]["stats"]["mean"] = serde_json::json!([]),
        ),
        ("short obs_norm var", "obs_norm.stats has", |s, _| {
            s["obs_norm"]["stats"]["var"].as_array_mut().unwrap().pop();
        }),
        ("negative clip", "obs_norm.clip is -1", |s, _| {
            s["obs_norm"]["clip"] = serde_json::json!(-1.0)
        }),
        ("negative variance", "var element 0 is negative", |s, _| {
            s["obs_norm"]["stats"]["var"][0] = serde_json::json!(-2.0)
        }),
        (
            "reward scaler of other envs",
            "reward_scaler.returns has 3",
            |s, _| s["reward_scaler"]["returns"] = serde_json::json!([0.0, 0.0, 0.0]),
        ),
        (
            "running returns of other envs",
            "episode counters",
            |s, _| s["running_return"] = serde_json::json!([0.0]),
        ),
        ("NaN logp", "rollout.logp element 1 is NaN", |_, a| {
            set_array(a, "rollout.logp", |d| d[1] = f32::NAN)
        }),
        (
            "action out of range",
            "rollout.actions element 0 is 99",
            |_, a| set_array(a, "rollout.actions", |d| d[0] = 99.0),
        ),
        (
            "fractional action",
            "rollout.actions element 2 is 0.5",
            |_, a| set_array(a, "rollout.actions", |d| d[2] = 0.5),
        ),
        ("short rollout column", "rollout.rewards has", |_, a| {
            set_array(a, "rollout.rewards", |d| {
                d.pop();
            })
        }),
        (
            "NaN weight",
            "`actor.0.weight`: element 0 is NaN",
            |_, a| set_array(a, "actor.0.weight", |d| d[0] = f32::NAN),
        ),
        (
            "negative second moment",
            "optim.v.actor.0.bias` element 0 is negative",
            |_, a| set_array(a, "optim.v.actor.0.bias", |d| d[0] = -1.0),
        ),
    ];
    for (case, fragment, edit) in cases {
        let bad = dir.join("bad.safetensors");
        rewrite(&good, &bad, edit);
        let err = match Agent::load(&bad) {
            Ok(_) => panic!("{case}: accepted"),
            Err(e) => e,
        };
        assert!(
            matches!(
                err,
                Error::Policy(jointppo_policy::Error::Checkpoint { .. })
            ),
            "{case}: {err:?}"
        );
        assert!(err.to_string().contains(fragment), "{case}: {err}");
    }
    // The unedited rewrite loads (the edits, not the rewriting, were refused).
    rewrite(&good, &dir.join("same.safetensors"), |_, _| {});
    Agent::load(&dir.join("same.safetensors")).unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_flipped_bit_anywhere_is_caught_by_the_checksum() {
    let dir = tmp("bitflip");
    let (good, _) = trained(&dir, &[]);
    let bytes = std::fs::read(&good).unwrap();
    let header = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize + 8;
    // A bit in a weight, in the rollout, at the end; each file stays a readable safetensors.
    for at in [
        header + 3,
        header + (bytes.len() - header) / 2,
        bytes.len() - 1,
    ] {
        let mut flipped = bytes.clone();
        flipped[at] ^= 0x10;
        let path = dir.join("flipped.safetensors");
        std::fs::write(&path, &flipped).unwrap();
        let err = Agent::load(&path)
            .err()
            .expect("a flipped bit was accepted")
            .to_string();
        assert!(
            err.contains("is corrupted: its checksum"),
            "byte {at}: {err}"
        );
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn devices_fifos_and_directories_are_refused_without_reading_them() {
    let dir = tmp("special");
    let fifo = dir.join("fifo");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    for path in [Path::new("/dev/zero"), fifo.as_path(), dir.as_path()] {
        let (tx, rx) = std::sync::mpsc::channel();
        let owned = path.to_path_buf();
        std::thread::spawn(move || tx.send(Agent::load(&owned).err().map(|e| e.to_string())));
        let err = rx
            .recv_timeout(Duration::from_secs(5))
            .unwrap_or_else(|_| panic!("loading {} blocked", path.display()))
            .expect("loaded");
        assert!(
            err.contains("is not a regular file"),
            "{}: {err}",
            path.display()
        );
    }
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn concurrent_saves_to_neighbouring_names_never_mix_and_leave_no_temporary_files() {
    let dir = tmp("concurrent");
    let make = |steps: usize| {
        let (path, cfg) = trained(&dir, &[]);
        let mut agent = Agent::load(&path).unwrap();
        let mut envs = VecEnv::from_config(cfg.env.as_ref().unwrap(), 2, 9).unwrap();
        let mut obs = envs.reset();
        run(&mut agent, &mut envs, &mut obs, steps);
        agent
    };
    let (a, b) = (make(1), make(5));
    let (pa, pb) = (dir.join("ckpt.v1"), dir.join("ckpt.v2"));
    let (sa, sb) = (dir.join("a.safetensors"), dir.join("b.safetensors"));
    a.save(&sa).unwrap();
    b.save(&sb).unwrap();
    // Four threads, two per target, each saving its own copy of an agent again and again.
    std::thread::scope(|s| {
        for (source, target) in [(&sa, &pa), (&sb, &pb), (&sa, &pa), (&sb, &pb)] {
            s.spawn(move || {
                let agent = Agent::load(source).unwrap();
                for _ in 0..15 {
                    agent.save(target).unwrap();
                }
            });
        }
    });
    assert_eq!(Agent::load(&pa).unwrap().stats(), a.stats());
    assert_eq!(Agent::load(&pb).unwrap().stats(), b.stats());
    // A save that fails (its target is a directory) leaves nothing behind either.
    assert!(a.save(&dir).is_err());
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_refused_update_drops_its_rollout_and_leaves_the_weights_as_they_were() {
    let dir = tmp("overflow");
    let (path, cfg) = trained(&dir, &["ppo.norm_reward=false"]);
    let mut agent = Agent::load(&path).unwrap();
    let mut envs = VecEnv::from_config(cfg.env.as_ref().unwrap(), 2, 5).unwrap();
    let mut obs = envs.reset();
    // 21 steps were taken: 3 more complete the third rollout, all with huge rewards, whose
    // discounted sums overflow f32.
    let huge = [3e38f32, 3e38];
    for _ in 0..2 {
        let out = agent.act(&obs, &envs.masks()).unwrap();
        let step = envs.step(&out.actions);
        assert!(!agent
            .observe(&huge, &step.terminated, &step.truncated, &step.obs, None)
            .unwrap());
        obs = step.obs;
    }
    let before = agent.policy().parameter_arrays();
    let (updates, steps) = (agent.stats().updates, agent.stats().global_step);
    let out = agent.act(&obs, &envs.masks()).unwrap();
    let step = envs.step(&out.actions);
    let err = agent
        .observe(&huge, &step.terminated, &step.truncated, &step.obs, None)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("not finite") && err.contains("dropped"),
        "{err}"
    );
    assert!(err.contains("set ppo.norm_reward = true"), "{err}");
    // The weights and the update count as before; the steps counted; the rollout gone, so the
    // agent goes on from `act`, and its save loads.
    assert_eq!(agent.policy().parameter_arrays(), before);
    assert_eq!(agent.stats().updates, updates);
    assert_eq!(agent.stats().global_step, steps + 2);
    assert!(!agent.awaiting_observe() && !agent.holds_rollout());
    obs = step.obs;
    let mut trained_again = 0;
    for _ in 0..24 {
        trained_again += common::step(&mut agent, &mut envs, &mut obs) as usize;
    }
    assert_eq!(
        trained_again, 3,
        "three full rollouts of normal rewards train"
    );
    agent.save(&dir.join("after.safetensors")).unwrap();
    Agent::load(&dir.join("after.safetensors")).unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_head_with_no_legal_choice_is_inactive_with_action_and_logp_zero() {
    let cfg = config("code-lock", &["num_envs=1"]);
    let mut agent = Agent::new(cfg).unwrap();
    let (d, m) = (agent.obs_dim(), agent.action_space().mask_len());
    let jointppo::ActionSpace::Discrete(space) = agent.action_space().clone() else {
        panic!("code-lock is discrete")
    };
    // Entity 0 is the only legal choice of head 0, and its operations (head 1) are all masked.
    let entities = space.heads[0];
    let mut masks = vec![true; m];
    masks[1..entities].fill(false);
    masks[entities..entities + space.heads[1]].fill(false);
    let out = agent.act(&vec![0.1; d], &masks).unwrap();
    assert!(!out.active[1]);
    assert_eq!((out.actions[1], out.logp[1]), (0.0, 0.0));
}
