//! The second hardening pass, through the C signatures of `jp_agent_*` and `jp_policy_*`: a
//! refused update leaves the agent usable; sampling never returns a masked-out choice or an
//! infinite action at any temperature the library takes; a version 1 file loads only after
//! `upgrade`; map sizes past the machine are refused; the agent's and the play-only loader
//! check the same things; save targets that are no file are I/O errors; a killed save's
//! temporary file is removed by the next save.

mod common;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::ptr;

use common::{assert_fails, c_path, info, last_error, new_agent, ok, stats};
use jointppo_capi::*;
use jointppo_policy::container::{self, Array};

/// A discrete agent (heads 3 and 2, not autoregressive) of rollouts of 2 x 4 steps.
const DISCRETE: &str = r#"
seed = 5
total_timesteps = 100000
num_envs = 2
num_steps = 4
obs_dim = 3

[action]
kind = "discrete"
heads = [3, 2]

[ppo]
num_minibatches = 2
update_epochs = 2

[network]
kind = "mlp"
hidden = [8]
"#;

/// A continuous agent of two action dimensions.
const CONTINUOUS: &str = r#"
seed = 6
total_timesteps = 100000
num_envs = 2
num_steps = 4
obs_dim = 3

[action]
kind = "continuous"
dim = 2

[ppo]
num_minibatches = 2
update_epochs = 2

[network]
kind = "mlp"
hidden = [8]
"#;

/// A small gridnet on a 4x4 map, microRTS's heads.
const GRIDNET: &str = r#"
seed = 7
total_timesteps = 100000
num_envs = 1
num_steps = 4
obs_dim = 432

[action]
kind = "discrete"
heads = [16, 6, 4, 4, 4, 4, 7, 49]
autoregressive = true
per_entity_logits = true

[ppo]
num_minibatches = 1
update_epochs = 1
norm_obs = false

[network]
kind = "gridnet"
obs_shape = [27, 4, 4]
channels = [8, 16, 16]
"#;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("jointppo-capi-hardening-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// An agent of `config` with each `(table, lines)` of `overrides` added at the head of its table.
fn agent_with(config: &str, overrides: &[(&str, &str)]) -> *mut Agent {
    let mut text = config.to_string();
    for (key, value) in overrides {
        text = text.replace(&format!("[{key}]"), &format!("[{key}]\n{value}"));
    }
    new_agent(&text)
}

/// `jp_agent_act` on observations `obs` with every entry legal; the actions.
fn act(agent: *mut Agent, obs: &[f32]) -> (i32, Vec<f32>) {
    let i = info(agent);
    let masks = vec![1u8; i.num_envs * i.mask_len];
    let (mut actions, mut logp, mut values) = (
        vec![0f32; i.num_envs * i.n_sub],
        vec![0f32; i.num_envs * i.n_sub],
        vec![0f32; i.num_envs],
    );
    // SAFETY: owned arrays of the lengths given.
    let rc = unsafe {
        jp_agent_act(
            agent,
            i.num_envs,
            obs.as_ptr(),
            obs.len(),
            masks.as_ptr(),
            masks.len(),
            actions.as_mut_ptr(),
            actions.len(),
            logp.as_mut_ptr(),
            logp.len(),
            values.as_mut_ptr(),
            values.len(),
        )
    };
    (rc, actions)
}

/// `jp_agent_observe` of `rewards` (no episode ends); the code and whether it trained.
fn observe(agent: *mut Agent, rewards: &[f32], next_obs: &[f32]) -> (i32, bool) {
    let flags = vec![0u8; rewards.len()];
    let mut updated = 0;
    // SAFETY: owned arrays of the lengths given.
    let rc = unsafe {
        jp_agent_observe(
            agent,
            rewards.as_ptr(),
            flags.as_ptr(),
            flags.as_ptr(),
            rewards.len(),
            next_obs.as_ptr(),
            next_obs.len(),
            ptr::null(),
            0,
            &mut updated,
        )
    };
    (rc, updated == 1)
}

fn obs_of(agent: *mut Agent, t: usize) -> Vec<f32> {
    let i = info(agent);
    (0..i.num_envs * i.obs_dim)
        .map(|j| ((j + t) % 7) as f32 * 0.2 - 0.6)
        .collect()
}

/// Runs `steps` act/observe steps with rewards `reward`; the number of updates that ran.
fn run(agent: *mut Agent, steps: usize, reward: f32) -> usize {
    let n = info(agent).num_envs;
    let mut updates = 0;
    for t in 0..steps {
        let (rc, _) = act(agent, &obs_of(agent, t));
        ok(rc);
        let (rc, updated) = observe(agent, &vec![reward; n], &obs_of(agent, t + 1));
        ok(rc);
        updates += updated as usize;
    }
    updates
}

fn save(agent: *mut Agent, path: &Path) {
    // SAFETY: a NUL-terminated path.
    ok(unsafe { jp_agent_save(agent, c_path(path).as_ptr()) });
}

fn free(agent: *mut Agent) {
    ok(jp_agent_free(agent));
}

fn load_agent(path: &Path) -> (i32, *mut Agent) {
    let mut agent = ptr::null_mut();
    // SAFETY: a NUL-terminated path and a writable out pointer.
    let rc = unsafe { jp_agent_load(c_path(path).as_ptr(), &mut agent) };
    (rc, agent)
}

fn load_policy(path: &Path) -> (i32, *mut Policy) {
    let mut policy = ptr::null_mut();
    // SAFETY: a NUL-terminated path and a writable out pointer.
    let rc = unsafe { jp_policy_load(c_path(path).as_ptr(), &mut policy) };
    (rc, policy)
}

fn policy_info(policy: *mut Policy) -> PolicyInfo {
    let mut info = PolicyInfo::default();
    // SAFETY: a writable out pointer.
    ok(unsafe { jp_policy_info(policy, &mut info) });
    info
}

/// `jp_policy_act` (or `_greedy`) on `rows` rows; the code and the actions.
fn policy_act(
    policy: *mut Policy,
    obs: &[f32],
    masks: &[u8],
    rows: usize,
    greedy: bool,
) -> (i32, Vec<f32>) {
    let mut actions = vec![-5f32; rows * policy_info(policy).n_sub];
    let masks_ptr = if masks.is_empty() {
        ptr::null()
    } else {
        masks.as_ptr()
    };
    // SAFETY: owned arrays of the lengths given.
    let rc = unsafe {
        if greedy {
            jp_policy_act_greedy(
                policy,
                rows,
                obs.as_ptr(),
                obs.len(),
                masks_ptr,
                masks.len(),
                actions.as_mut_ptr(),
                actions.len(),
            )
        } else {
            jp_policy_act(
                policy,
                rows,
                obs.as_ptr(),
                obs.len(),
                masks_ptr,
                masks.len(),
                actions.as_mut_ptr(),
                actions.len(),
            )
        }
    };
    (rc, actions)
}

/// The file `source` with its state JSON changed by `edit`, written to `out` with a matching
/// checksum (so that what meets the edit is the loader's validation).
fn with_state(source: &Path, out: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    rewrite(source, out, None, |meta, _| {
        let mut state: serde_json::Value = serde_json::from_str(&meta["state"]).unwrap();
        edit(&mut state);
        meta.insert("state".into(), state.to_string());
    });
}

/// Rewrites the jointppo file `source` to `out`: its metadata (less format, version and
/// checksum) and f32 tensors through `edit`; with `version`, written as that format version
/// without a checksum (a hand-made old file), else with this build's writer.
fn rewrite(
    source: &Path,
    out: &Path,
    version: Option<&str>,
    edit: impl FnOnce(&mut HashMap<String, String>, &mut Vec<(String, Vec<usize>, Vec<f32>)>),
) {
    let bytes = std::fs::read(source).unwrap();
    let format = container::format_of(&bytes, source).unwrap().unwrap();
    let ckpt = container::from_bytes(&bytes, &format, source).unwrap();
    let mut meta = ckpt.metadata.clone();
    for key in [
        container::FORMAT_KEY,
        container::VERSION_KEY,
        container::CHECKSUM_KEY,
    ] {
        meta.remove(key);
    }
    let mut names: Vec<&String> = ckpt.arrays.keys().collect();
    names.sort();
    let (mut f32s, mut bools) = (Vec::new(), Vec::new());
    for name in names {
        let a = &ckpt.arrays[name];
        if a.dtype == safetensors::Dtype::U8 {
            bools.push((
                name.clone(),
                a.shape.clone(),
                a.to_bool(source, name).unwrap(),
            ));
        } else {
            f32s.push((
                name.clone(),
                a.shape.clone(),
                a.to_f32(source, name).unwrap(),
            ));
        }
    }
    edit(&mut meta, &mut f32s);
    let mut arrays = container::f32_arrays(&f32s);
    for (name, shape, data) in &bools {
        let shape = shape.clone();
        arrays.push((name.clone(), Array::Bool { shape, data }));
    }
    let mut written = container::to_bytes(out, &format, arrays, meta).unwrap();
    if let Some(version) = version {
        written = relabelled(&written, version);
    }
    std::fs::write(out, written).unwrap();
}

/// Safetensors bytes with their format version set to `version` and the checksum dropped.
fn relabelled(bytes: &[u8], version: &str) -> Vec<u8> {
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    let meta = header["__metadata__"].as_object_mut().unwrap();
    meta.insert(container::VERSION_KEY.into(), version.into());
    meta.remove(container::CHECKSUM_KEY);
    let mut text = header.to_string().into_bytes();
    while !text.len().is_multiple_of(8) {
        text.push(b' ');
    }
    let mut out = (text.len() as u64).to_le_bytes().to_vec();
    out.extend(text);
    out.extend(&bytes[8 + n..]);
    out
}

#[test]
fn a_refused_update_drops_its_rollout_and_the_agent_goes_on_with_every_normaliser_setting() {
    for (norm_obs, norm_reward) in [(false, false), (false, true), (true, false), (true, true)] {
        let what = format!("norm_obs {norm_obs}, norm_reward {norm_reward}");
        let agent = agent_with(
            DISCRETE,
            &[(
                "ppo",
                &format!("norm_obs = {norm_obs}\nnorm_reward = {norm_reward}"),
            )],
        );
        let n = info(agent).num_envs;
        // One rollout (4 steps) of rewards near f32::MAX.
        let mut outcomes = Vec::new();
        for t in 0..4 {
            let (rc, _) = act(agent, &obs_of(agent, t));
            ok(rc);
            outcomes.push(observe(agent, &vec![3e38; n], &obs_of(agent, t + 1)));
        }
        let (rc, trained) = outcomes[3];
        if norm_reward {
            // Scaled rewards stay within reward_clip: the update trains.
            assert_eq!((rc, trained), (JP_OK, true), "{what}: {}", last_error());
        } else {
            assert_fails(rc, JP_ERR_INVALID_STATE, "rollout of 8 steps dropped");
            assert_fails(rc, JP_ERR_INVALID_STATE, "set ppo.norm_reward = true");
        }
        let before = stats(agent);
        // The agent goes on: 100 normal steps (50 acts of 2 environments) train 12 updates.
        assert_eq!(run(agent, 50, 1.0), 12, "{what}");
        let after = stats(agent);
        assert_eq!(after.updates, before.updates + 12, "{what}");
        assert_eq!(after.global_step, before.global_step + 100, "{what}");
        assert!(after.episodic_return_mean.is_finite() || after.episodes == 0);
        free(agent);
    }
}

#[test]
fn a_checkpoint_with_the_largest_adam_step_trains_on() {
    let agent = agent_with(DISCRETE, &[]);
    run(agent, 6, 1.0);
    let (good, crafted) = (temp("adam.safetensors"), temp("adam-max.safetensors"));
    save(agent, &good);
    free(agent);
    with_state(&good, &crafted, |s| s["adam_step"] = u64::MAX.into());
    let (rc, agent) = load_agent(&crafted);
    ok(rc);
    assert_eq!(run(agent, 8, 1.0), 2, "two updates, finite");
    let (rc, policy) = {
        save(agent, &crafted);
        load_policy(&crafted)
    };
    ok(rc);
    let (rc, _) = policy_act(policy, &[0.1; 3], &[1; 5], 1, true);
    ok(rc);
    ok(jp_policy_free(policy));
    free(agent);
}

/// Every class of float: zeros, denormals, normal numbers around the range, the largest,
/// infinities, NaN; and some random bit patterns.
fn float_classes() -> Vec<f32> {
    let mut values = vec![
        0.0,
        -0.0,
        1.4e-45,
        1e-40,
        f32::MIN_POSITIVE,
        1e-20,
        9.9e-5,
        1e-4,
        0.01,
        0.5,
        1.0,
        7.0,
        1e4,
        1.0001e4,
        1e20,
        f32::MAX,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
        -1.0,
        -f32::MAX,
    ];
    let mut rng = jointppo_policy::rng::Rng::new(31);
    values.extend((0..40).map(|_| f32::from_bits(rng.next_u64() as u32)));
    values
}

#[test]
fn sampling_at_any_temperature_never_gives_a_masked_choice_or_an_infinite_action() {
    let (discrete, continuous) = (agent_with(DISCRETE, &[]), agent_with(CONTINUOUS, &[]));
    run(discrete, 4, 1.0);
    run(continuous, 4, 1.0);
    let (d_file, c_file) = (temp("discrete.safetensors"), temp("continuous.safetensors"));
    save(discrete, &d_file);
    save(continuous, &c_file);
    let (rc, d) = load_policy(&d_file);
    ok(rc);
    let (rc, c) = load_policy(&c_file);
    ok(rc);
    let mut rng = jointppo_policy::rng::Rng::new(3);
    let (mut taken, mut refused) = (0, 0);
    for t in float_classes() {
        let rc = jp_policy_set_temperature(d, t);
        if !(1e-4..=1e4).contains(&t) {
            assert_fails(rc, JP_ERR_INVALID_ARGUMENT, "temperature");
            assert_fails(
                jp_policy_set_temperature(c, t),
                JP_ERR_INVALID_ARGUMENT,
                "between",
            );
            refused += 1;
            continue;
        }
        ok(rc);
        ok(jp_policy_set_temperature(c, t));
        taken += 1;
        // Observations of every size, the huge ones giving logits of ±inf or NaN.
        for scale in [0.1f32, 10.0, 1e30, 3e38] {
            let rows = 16;
            let obs: Vec<f32> = (0..rows * 3)
                .map(|_| (rng.uniform() as f32 * 2.0 - 1.0) * scale)
                .collect();
            let masks: Vec<u8> = (0..rows * 5).map(|_| (rng.below(3) > 0) as u8).collect();
            let (rc, actions) = policy_act(d, &obs, &masks, rows, false);
            if rc == JP_OK {
                for r in 0..rows {
                    let (m, a) = (&masks[r * 5..r * 5 + 5], &actions[r * 2..r * 2 + 2]);
                    let (a0, a1) = (a[0] as usize, a[1] as usize);
                    assert!(
                        m[a0] == 1 || m[..3].iter().all(|&x| x == 0),
                        "t {t:e}: head 0 {a0} {m:?}"
                    );
                    assert!(
                        m[3 + a1] == 1 || m[3..].iter().all(|&x| x == 0),
                        "t {t:e}: head 1 {a1} {m:?}"
                    );
                }
            } else {
                assert_fails(rc, JP_ERR_NON_FINITE, "logits");
            }
            let (rc, actions) = policy_act(c, &obs, &[], rows, false);
            if rc == JP_OK {
                assert!(
                    actions.iter().all(|a| a.is_finite()),
                    "t {t:e}: {actions:?}"
                );
            } else {
                assert_fails(rc, JP_ERR_NON_FINITE, "actions computed from obs");
            }
        }
    }
    assert!(
        taken > 5 && refused > 10,
        "{taken} taken, {refused} refused"
    );
    // The agent itself: huge observations are refused as non-finite actions, never returned.
    ok(jp_agent_set_training(continuous, 0));
    let (rc, _) = act(continuous, &[3e38; 6]);
    assert!(rc == JP_OK || rc == JP_ERR_NON_FINITE, "{}", last_error());
    // A policy file with a log-std of 100 is refused by both loaders.
    let wide = temp("wide.safetensors");
    rewrite(&c_file, &wide, None, |_, tensors| {
        for (name, _, data) in tensors.iter_mut() {
            if name == "log_std" {
                data[0] = 100.0;
            }
        }
    });
    assert_fails(
        load_policy(&wide).0,
        JP_ERR_CHECKPOINT,
        "log_std` element 0 is 100",
    );
    assert_fails(
        load_agent(&wide).0,
        JP_ERR_CHECKPOINT,
        "log_std` element 0 is 100",
    );
    for p in [d, c] {
        ok(jp_policy_free(p));
    }
    free(discrete);
    free(continuous);
}

#[test]
fn a_version_1_file_loads_only_after_an_upgrade() {
    let agent = agent_with(DISCRETE, &[]);
    run(agent, 3, 1.0);
    let (good, old) = (temp("v2.safetensors"), temp("v1.safetensors"));
    save(agent, &good);
    // Relabelled as version 1 (no checksum) with a weight changed: refused by both.
    rewrite(&good, &old, Some("1"), |_, tensors| tensors[0].2[0] += 1.0);
    assert_fails(load_agent(&old).0, JP_ERR_CHECKPOINT, "jointppo upgrade");
    assert_fails(load_policy(&old).0, JP_ERR_CHECKPOINT, "version 1");
    // The explicit opt-in: rewritten as version 2, it loads in both.
    let upgraded = temp("upgraded.safetensors");
    assert_eq!(
        container::upgrade(&old, &upgraded).unwrap(),
        container::FORMAT
    );
    let (rc, loaded) = load_agent(&upgraded);
    ok(rc);
    let (rc, policy) = load_policy(&upgraded);
    ok(rc);
    assert!(container::upgrade(&upgraded, &old)
        .unwrap_err()
        .to_string()
        .contains("already"));
    // A policy file likewise.
    let (policy_file, old_policy) = (temp("v2.policy.safetensors"), temp("v1.policy.safetensors"));
    jointppo::Agent::load(&good)
        .unwrap()
        .export_policy(&policy_file)
        .unwrap();
    rewrite(&policy_file, &old_policy, Some("1"), |_, tensors| {
        tensors[0].2[0] += 1.0
    });
    assert_fails(
        load_policy(&old_policy).0,
        JP_ERR_CHECKPOINT,
        "jointppo upgrade",
    );
    ok(jp_policy_free(policy));
    free(loaded);
    free(agent);
}

#[test]
fn map_sizes_past_the_machine_are_refused() {
    let agent = agent_with(GRIDNET, &[]);
    let file = temp("gridnet.safetensors");
    save(agent, &file);
    let (rc, policy) = load_policy(&file);
    ok(rc);
    for (h, w) in [
        (65536, 65536),
        (1_000_000, 1_000_000),
        (usize::MAX, 2),
        (1 << 32, 1 << 32),
    ] {
        let mut resized = ptr::null_mut();
        // SAFETY: a writable out pointer.
        let rc = unsafe { jp_policy_for_map(policy, h, w, &mut resized) };
        assert_fails(rc, JP_ERR_INVALID_ARGUMENT, "too large");
        assert!(resized.is_null(), "nothing written");
    }
    let mut resized = ptr::null_mut();
    // SAFETY: a writable out pointer.
    ok(unsafe { jp_policy_for_map(policy, 64, 48, &mut resized) });
    assert_eq!(policy_info(resized).obs_dim, 27 * 64 * 48);
    ok(jp_policy_free(resized));
    ok(jp_policy_free(policy));
    free(agent);
}

#[test]
fn both_loaders_refuse_what_either_refuses() {
    let agent = agent_with(DISCRETE, &[]);
    run(agent, 2, 1.0);
    let good = temp("loaders.safetensors");
    save(agent, &good);
    free(agent);
    let bad = temp("loaders-bad.safetensors");
    // Observation statistics missing though the config normalises observations.
    with_state(&good, &bad, |s| s["obs_norm"] = serde_json::Value::Null);
    assert_fails(
        load_agent(&bad).0,
        JP_ERR_CHECKPOINT,
        "state.obs_norm is missing",
    );
    assert_fails(
        load_policy(&bad).0,
        JP_ERR_CHECKPOINT,
        "state.obs_norm is missing",
    );
    // A random stream that never leaves zero.
    with_state(&good, &bad, |s| {
        s["rng"]["s"] = serde_json::json!([0, 0, 0, 0])
    });
    assert_fails(load_agent(&bad).0, JP_ERR_CHECKPOINT, "all zeros");
}

#[test]
fn a_head_with_no_legal_choice_takes_no_part_in_both_libraries() {
    let agent = agent_with(DISCRETE, &[]);
    let file = temp("masked.safetensors");
    save(agent, &file);
    let (rc, policy) = load_policy(&file);
    ok(rc);
    // Head 1 (entries 3 and 4) fully masked in both rows.
    let masks = [1, 0, 1, 0, 0, 0, 1, 1, 0, 0];
    let obs = obs_of(agent, 0);
    for greedy in [false, true] {
        let (rc, actions) = policy_act(policy, &obs, &masks, 2, greedy);
        ok(rc);
        assert_eq!((actions[1], actions[3]), (0.0, 0.0), "inactive head 1");
        assert!(masks[actions[0] as usize] == 1 && masks[5 + actions[2] as usize] == 1);
    }
    ok(jp_agent_set_training(agent, 0));
    let i = info(agent);
    let mut out = (vec![0f32; 4], vec![9f32; 4], vec![0f32; 2]);
    // SAFETY: owned arrays of the lengths given.
    ok(unsafe {
        jp_agent_act(
            agent,
            i.num_envs,
            obs.as_ptr(),
            obs.len(),
            masks.as_ptr(),
            masks.len(),
            out.0.as_mut_ptr(),
            4,
            out.1.as_mut_ptr(),
            4,
            out.2.as_mut_ptr(),
            2,
        )
    });
    assert_eq!(
        (out.0[1], out.0[3], out.1[1], out.1[3]),
        (0.0, 0.0, 0.0, 0.0)
    );
    ok(jp_policy_free(policy));
    free(agent);
}

#[test]
fn saving_onto_a_directory_or_a_device_is_an_io_error_and_stale_temporaries_go() {
    let agent = agent_with(DISCRETE, &[]);
    let dir = temp("a-directory");
    std::fs::create_dir_all(&dir).unwrap();
    for target in [
        dir.clone(),
        PathBuf::from(format!("{}/", dir.display())),
        "/dev/null".into(),
    ] {
        // SAFETY: a NUL-terminated path.
        let rc = unsafe { jp_agent_save(agent, c_path(&target).as_ptr()) };
        assert_fails(rc, JP_ERR_IO, "not a regular file");
    }
    // A killed save's temporary file (its process gone) is removed by the next save there;
    // a live writer's (this process's) is left alone.
    let target = dir.join("agent.safetensors");
    let stale = dir.join(".agent.safetensors.999999999-0-00000000.partial");
    let live = dir.join(format!(
        ".agent.safetensors.{}-999-0.partial",
        std::process::id()
    ));
    std::fs::write(&stale, b"torn").unwrap();
    std::fs::write(&live, b"being written").unwrap();
    save(agent, &target);
    assert!(!stale.exists(), "the stale temporary file is removed");
    assert!(live.exists(), "a running writer's is kept");
    std::fs::write(&stale, b"torn").unwrap();
    ok(load_agent(&target).0);
    assert!(!stale.exists(), "a load removes it too");
    free(agent);
}
