//! Generative tests with fixed seeds: hostile checkpoints (bytes of the file, values of the
//! state JSON, elements of the tensors) and configs (every numeric key), each case either
//! refused with an error or giving an agent that acts and trains; hostile policy files,
//! sampling temperatures of every float class and random masks, each either refused or giving
//! only legal, finite actions. A panic anywhere fails the case and names it.

mod common;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::time::Instant;

use common::{config, step, Parts};
use jointppo::envs::VecEnv;
use jointppo::{Agent, Config};
use jointppo_policy::container;
use jointppo_policy::rng::Rng;

/// Acts and observes until one update ran (at most `num_steps` steps: a loaded agent may be
/// mid-rollout), on environments built from the agent's config. An error is a clean outcome.
fn act_and_train(agent: &mut Agent) -> Result<(), String> {
    let cfg = agent.config().clone();
    let env = cfg.env.as_ref().ok_or("no env")?;
    let mut envs = VecEnv::from_config(env, cfg.num_envs, 11).map_err(|e| e.to_string())?;
    let mut obs = envs.reset();
    if agent.awaiting_observe() {
        let s = envs.step(&vec![0.0; cfg.num_envs * agent.action_space().n_sub()]);
        agent
            .observe(&s.rewards, &s.terminated, &s.truncated, &s.obs, None)
            .map_err(|e| e.to_string())?;
    }
    for _ in 0..cfg.num_steps {
        let out = agent.act(&obs, &envs.masks()).map_err(|e| e.to_string())?;
        let s = envs.step(&out.actions);
        let trained = agent
            .observe(
                &s.rewards,
                &s.terminated,
                &s.truncated,
                &s.obs,
                Some(&s.final_obs),
            )
            .map_err(|e| e.to_string())?;
        obs = s.obs;
        if trained {
            return Ok(());
        }
    }
    Err("no update within num_steps steps".into())
}

/// Runs `case` and fails the test, naming the case, if it panicked.
fn no_panic(name: &str, case: impl FnOnce()) {
    if let Err(p) = catch_unwind(AssertUnwindSafe(case)) {
        panic!(
            "{name}: panicked: {}",
            jointppo::error::panic_message(p.as_ref())
        );
    }
}

fn good_checkpoint(dir: &Path, name: &str, extra: &[&str]) -> std::path::PathBuf {
    let mut overrides = vec![
        "num_envs=2",
        "num_steps=8",
        "ppo.num_minibatches=2",
        "ppo.update_epochs=1",
        "total_timesteps=100000",
    ];
    overrides.extend_from_slice(extra);
    let cfg = config(name, &overrides);
    let mut envs = VecEnv::from_config(cfg.env.as_ref().unwrap(), cfg.num_envs, 2).unwrap();
    let mut obs = envs.reset();
    let mut agent = Agent::new(cfg).unwrap();
    for _ in 0..13 {
        step(&mut agent, &mut envs, &mut obs);
    }
    let path = dir.join(format!("{name}.safetensors"));
    agent.save(&path).unwrap();
    path
}

/// A value to put in place of a JSON number.
fn hostile_json(rng: &mut Rng) -> serde_json::Value {
    use serde_json::json;
    let choices = [
        json!(0),
        json!(-1),
        json!(-1e30),
        json!(1e30),
        json!(1e300),
        json!(u64::MAX),
        json!(null),
        json!("NaN"),
        json!([]),
        json!(0.5),
    ];
    choices[rng.below(choices.len())].clone()
}

/// Every numeric leaf of `value`, as JSON pointers.
fn numeric_leaves(value: &serde_json::Value, at: String, out: &mut Vec<String>) {
    match value {
        serde_json::Value::Number(_) => out.push(at),
        serde_json::Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                numeric_leaves(v, format!("{at}/{i}"), out);
            }
        }
        serde_json::Value::Object(map) => {
            for (k, v) in map {
                numeric_leaves(
                    v,
                    format!("{at}/{}", k.replace('~', "~0").replace('/', "~1")),
                    out,
                );
            }
        }
        _ => {}
    }
}

/// Rewrites `ckpt` with one hostile change to its state JSON or to one tensor element, with a
/// consistent checksum, so that the loader's validation (not the checksum) is what meets it.
fn structured_mutation(ckpt: &container::Checkpoint, rng: &mut Rng, out: &Path) -> String {
    let mut parts = Parts::of(ckpt);
    let what = if rng.uniform() < 0.5 {
        let key = ["state", "config"][rng.below(2)];
        let mut value: serde_json::Value = serde_json::from_str(&parts.metadata[key]).unwrap();
        let mut leaves = Vec::new();
        numeric_leaves(&value, String::new(), &mut leaves);
        let at = leaves[rng.below(leaves.len())].clone();
        let new = hostile_json(rng);
        *value.pointer_mut(&at).unwrap() = new.clone();
        parts.metadata.insert(key.into(), value.to_string());
        format!("{key}{at} = {new}")
    } else {
        let i = rng.below(parts.f32s.len());
        let (name, _, data) = &mut parts.f32s[i];
        if data.is_empty() {
            return "nothing (an empty tensor)".into();
        }
        let j = rng.below(data.len());
        let new = [f32::NAN, f32::INFINITY, -1e30, 1e30, 99.0, -1.0, 0.5][rng.below(7)];
        data[j] = new;
        format!("{name}[{j}] = {new}")
    };
    parts.write(out);
    what
}

#[test]
fn hostile_checkpoints_are_refused_or_give_a_working_agent() {
    let dir = std::env::temp_dir().join(format!("jointppo-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let started = Instant::now();
    let mut rng = Rng::new(2026);
    let (mut refused, mut working, mut cases) = (0, 0, 0);
    for (name, extra) in [
        ("code-lock", &["ppo.norm_reward=true"][..]),
        ("smoke", &[][..]),
    ] {
        let good = good_checkpoint(&dir, name, extra);
        let bytes = std::fs::read(&good).unwrap();
        let ckpt = container::read(&good).unwrap();
        let bad = dir.join("bad.safetensors");
        for i in 0..300 {
            // Bytes: flips, truncation, garbage appended, a forged header length.
            let mut b = bytes.clone();
            let what = match rng.below(4) {
                0 => {
                    let at = rng.below(b.len());
                    b[at] ^= 1 << rng.below(8);
                    format!("bit flip at {at}")
                }
                1 => {
                    b.truncate(rng.below(b.len()));
                    format!("truncated to {}", b.len())
                }
                2 => {
                    b.extend((0..rng.below(64) + 1).map(|_| rng.below(256) as u8));
                    "garbage appended".into()
                }
                _ => {
                    let len = [0u64, 1, u64::MAX, b.len() as u64, 1 << 40][rng.below(5)];
                    b[..8].copy_from_slice(&len.to_le_bytes());
                    format!("header length {len}")
                }
            };
            std::fs::write(&bad, &b).unwrap();
            let case = format!("{name} bytes {i}: {what}");
            no_panic(&case, || match Agent::load(&bad) {
                Err(_) => refused += 1,
                Ok(mut agent) => {
                    let _ = act_and_train(&mut agent);
                    working += 1;
                }
            });
            // Values: the state JSON or the config, and tensor elements.
            let what = structured_mutation(&ckpt, &mut rng, &bad);
            let case = format!("{name} values {i}: {what}");
            no_panic(&case, || match Agent::load(&bad) {
                Err(_) => refused += 1,
                Ok(mut agent) => {
                    // Loaded: it must act and train, or fail cleanly (e.g. a weight of 1e30
                    // whose update cannot proceed), never panic.
                    let _ = act_and_train(&mut agent);
                    working += 1;
                }
            });
            cases += 2;
        }
    }
    eprintln!(
        "{cases} hostile checkpoints in {:.1} s: {refused} refused, {working} loaded and driven",
        started.elapsed().as_secs_f64()
    );
    assert_eq!(refused + working, cases);
    assert!(refused > cases / 2, "most hostile files are refused");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn hostile_numbers_in_every_numeric_config_key_are_refused_or_train() {
    let started = Instant::now();
    let base = std::fs::read_to_string(format!(
        "{}/../../configs/code-lock.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let small = [
        "num_envs=2",
        "num_steps=4",
        "ppo.num_minibatches=2",
        "ppo.update_epochs=1",
        "total_timesteps=1000",
    ];
    let keys = [
        "seed",
        "total_timesteps",
        "num_envs",
        "num_steps",
        "torch_threads",
        "memory_limit_mb",
        "ppo.learning_rate",
        "ppo.gamma",
        "ppo.gae_lambda",
        "ppo.num_minibatches",
        "ppo.update_epochs",
        "ppo.ent_coef",
        "ppo.vf_coef",
        "ppo.max_grad_norm",
        "ppo.target_kl",
        "ppo.obs_clip",
        "ppo.reward_clip",
        "ppo.adam_eps",
        "loss.w",
        "loss.w_final",
        "loss.clip_coef",
        "loss.dual_clip",
        "env.entities",
        "env.args",
        "env.max_episode_steps",
        "network.hidden",
        "async.samplers",
        "async.segment_len",
        "async.batch_size",
        "async.max_policy_lag",
        "async.queue_capacity",
        "async.idle_timeout_s",
    ];
    let values = [
        "0",
        "1",
        "-1",
        "2",
        "3",
        "0.5",
        "1e-12",
        "-0.5",
        "1e300",
        "-1e300",
        "nan",
        "inf",
        "1000000000",
        "4294967296",
        "18446744073709551615",
        "9223372036854775807",
        "[]",
        "[0]",
        "[1000000000]",
        "\"x\"",
    ];
    let mut rng = Rng::new(16);
    let (mut refused, mut trained, mut failed_cleanly) = (0, 0, 0);
    let cases = 2000;
    for i in 0..cases {
        let mut overrides: Vec<String> = small.iter().map(|s| s.to_string()).collect();
        for _ in 0..1 + rng.below(3) {
            let key = keys[rng.below(keys.len())];
            let mut value = values[rng.below(values.len())].to_string();
            if key == "network.hidden" && !value.starts_with('[') {
                value = format!("[{value}]");
            }
            overrides.push(format!("{key}={value}"));
        }
        let case = format!("config {i}: {overrides:?}");
        no_panic(&case, || {
            let agent = Config::from_toml_with_overrides(&base, &overrides).and_then(Agent::new);
            match agent {
                Err(_) => refused += 1,
                Ok(mut agent) => match act_and_train(&mut agent) {
                    Ok(()) => trained += 1,
                    Err(_) => failed_cleanly += 1,
                },
            }
        });
    }
    eprintln!(
        "{cases} hostile configs in {:.1} s: {refused} refused, {trained} trained, {failed_cleanly} built but failed cleanly",
        started.elapsed().as_secs_f64()
    );
    assert_eq!(refused + trained + failed_cleanly, cases);
    assert!(refused > 0 && trained > 0);
}

/// Whether `actions` (one row) are legal under `mask` (one row) of `space`: a choice whose mask
/// entry is false is only the 0 of a head that takes no part (no legal entry, or a gated head).
fn legal_row(
    space: &jointppo_policy::space::DiscreteSpace,
    mask: &[bool],
    actions: &[f32],
) -> bool {
    let offsets = space.offsets();
    let entity = actions[0] as usize;
    (0..space.heads.len()).all(|h| {
        let start = match h {
            0 => 0,
            _ if space.autoregressive => space.entity_start(entity) + offsets[h] - space.heads[0],
            _ => offsets[h],
        };
        let head = &mask[start..start + space.heads[h]];
        let a = actions[h];
        let gated = space.active_when.iter().any(|c| c.head == h);
        a.fract() == 0.0
            && (a as usize) < head.len()
            && (head[a as usize] || (a == 0.0 && (gated || !head.iter().any(|&m| m))))
    })
}

/// A float of a random class: zeros, denormals, normal numbers of every size, the extremes,
/// infinities, NaN, or a random bit pattern.
fn any_float(rng: &mut Rng) -> f32 {
    let classes = [
        0.0,
        -0.0,
        1.4e-45,
        1e-40,
        f32::MIN_POSITIVE,
        1e-5,
        1e-4,
        0.3,
        1.0,
        3.0,
        1e4,
        1e5,
        1e30,
        f32::MAX,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
        -1.0,
    ];
    match rng.below(classes.len() + 1) {
        i if i < classes.len() => classes[i],
        _ => f32::from_bits(rng.next_u64() as u32),
    }
}

#[test]
fn hostile_policy_files_temperatures_and_masks_never_give_an_illegal_or_infinite_action() {
    use jointppo_policy::{policy, Policy};
    let dir = std::env::temp_dir().join(format!("jointppo-fuzz-policy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let started = Instant::now();
    let mut rng = Rng::new(77);
    let (mut refused, mut acted, mut cases) = (0, 0, 0);
    for name in ["code-lock", "smoke"] {
        let agent = Agent::load(&good_checkpoint(&dir, name, &[])).unwrap();
        let good = dir.join(format!("{name}.policy.safetensors"));
        agent.export_policy(&good).unwrap();
        let bytes = std::fs::read(&good).unwrap();
        let parts = Parts::of(&container::from_bytes(&bytes, policy::FORMAT, &good).unwrap());
        let bad = dir.join("bad.policy.safetensors");
        for i in 0..1000 {
            // The file: a bit flip, a truncation, or one hostile value (the policy JSON, a
            // tensor element) under a checksum that matches.
            let what = match rng.below(3) {
                0 => {
                    let mut b = bytes.clone();
                    let at = rng.below(b.len());
                    b[at] ^= 1 << rng.below(8);
                    std::fs::write(&bad, &b).unwrap();
                    format!("bit flip at {at}")
                }
                1 => {
                    std::fs::write(&bad, &bytes[..rng.below(bytes.len())]).unwrap();
                    "truncated".into()
                }
                _ => {
                    let mut p = Parts {
                        metadata: parts.metadata.clone(),
                        f32s: parts.f32s.clone(),
                        bools: Vec::new(),
                    };
                    let what = if rng.uniform() < 0.5 {
                        let mut meta: serde_json::Value =
                            serde_json::from_str(&p.metadata[policy::META_KEY]).unwrap();
                        let mut leaves = Vec::new();
                        numeric_leaves(&meta, String::new(), &mut leaves);
                        let at = leaves[rng.below(leaves.len())].clone();
                        let new = hostile_json(&mut rng);
                        *meta.pointer_mut(&at).unwrap() = new.clone();
                        p.metadata.insert(policy::META_KEY.into(), meta.to_string());
                        format!("policy{at} = {new}")
                    } else {
                        let t = rng.below(p.f32s.len());
                        let (name, _, data) = &mut p.f32s[t];
                        let j = rng.below(data.len());
                        data[j] = any_float(&mut rng);
                        format!("{name}[{j}] = {}", data[j])
                    };
                    p.write_as(&bad, policy::FORMAT);
                    what
                }
            };
            let case = format!("{name} file {i}: {what}");
            no_panic(&case, || {
                let Ok(mut policy) = Policy::load(&bad) else {
                    refused += 1;
                    return;
                };
                // At a hostile temperature (refused, or taken and sampled at), on observations
                // of any size and masks of any pattern.
                let t = any_float(&mut rng);
                let taken = policy.set_temperature(t).is_ok();
                assert_eq!(
                    taken,
                    policy::TEMPERATURES.contains(&t),
                    "{case}: temperature {t:e}"
                );
                let rows = 1 + rng.below(4);
                let scale = [1.0, 1e3, 1e20, 3e38][rng.below(4)];
                let obs: Vec<f32> = (0..rows * policy.obs_dim())
                    .map(|_| (rng.uniform() as f32 * 2.0 - 1.0) * scale)
                    .collect();
                let m = policy.mask_len();
                let masks: Vec<bool> = (0..rows * m).map(|_| rng.below(3) > 0).collect();
                for greedy in [false, true] {
                    let result = if greedy {
                        policy.act_greedy(&obs, &masks)
                    } else {
                        policy.act(&obs, &masks)
                    };
                    let Ok(actions) = result else { continue };
                    acted += 1;
                    let k = policy.n_sub();
                    match policy.action_space() {
                        jointppo::ActionSpace::Discrete(space) => {
                            for r in 0..rows {
                                let row = &actions[r * k..(r + 1) * k];
                                assert!(
                                    legal_row(space, &masks[r * m..(r + 1) * m], row),
                                    "{case}: t {t:e}, row {r}: {row:?}"
                                );
                            }
                        }
                        _ => assert!(actions.iter().all(|a| a.is_finite()), "{case}: {actions:?}"),
                    }
                }
            });
            cases += 1;
        }
    }
    eprintln!(
        "{cases} hostile policy files in {:.1} s: {refused} refused, {acted} acts checked",
        started.elapsed().as_secs_f64()
    );
    assert!(
        refused > cases / 4 && acted > cases / 4,
        "{refused} refused, {acted} acted"
    );
    std::fs::remove_dir_all(dir).unwrap();
}
