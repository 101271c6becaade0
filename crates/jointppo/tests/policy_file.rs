//! The play-only runtime (`jointppo-policy`) against the libtorch agent it stands in for: for
//! every network kind (MLP tanh and relu, CNN with a shared or a separate critic, gridnet) and both kinds
//! of action space (continuous; discrete with autoregressive masks; the config allows the CNN
//! for discrete actions only), after a few updates, the
//! actor outputs agree within 1e-5 on many observations, greedy actions are equal and sampled
//! ones legal under the masks; from the agent in memory, its policy file and its checkpoint.
//! A gridnet trained on one map size acts on others as libtorch does with the same weights.
//! And the committed microRTS model and its export act greedily as the libtorch agent does;
//! sampling at a temperature draws from the tempered policy.

mod common;

use std::path::{Path, PathBuf};

use common::{config, run};
use jointppo::envs::VecEnv;
use jointppo::{ActionSpace, Agent, Config};
use jointppo_policy::rng::Rng;
use jointppo_policy::space::DiscreteSpace;
use jointppo_policy::Policy;

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!(
        "jointppo-policy-file-{}-{name}",
        std::process::id()
    ))
}

/// The largest absolute difference; asserts each is within 1e-5 (relative above 1).
fn assert_close(what: &str, plain: &[f32], tch: &[f32]) -> f32 {
    assert_eq!(plain.len(), tch.len(), "{what}: lengths");
    let mut max = 0f32;
    for (i, (x, y)) in plain.iter().zip(tch).enumerate() {
        let tol = 1e-5 * x.abs().max(y.abs()).max(1.0);
        assert!((x - y).abs() <= tol, "{what}[{i}]: plain {x} vs tch {y}");
        max = max.max((x - y).abs());
    }
    max
}

/// Masks as a game gives them: at least one legal entity, and for each entity a legal choice
/// in every head that always takes part.
fn masks_for(space: &ActionSpace, rows: usize, rng: &mut Rng) -> Vec<bool> {
    let ActionSpace::Discrete(d) = space else {
        return Vec::new();
    };
    let mut masks: Vec<bool> = (0..rows * d.mask_len())
        .map(|_| rng.uniform() < 0.3)
        .collect();
    let ungated: Vec<usize> = (0..d.heads.len())
        .filter(|&h| !d.active_when.iter().any(|c| c.head == h))
        .collect();
    let offsets = d.offsets();
    for row in masks.chunks_exact_mut(d.mask_len()) {
        let mut ensure = |start: usize, n: usize, row: &mut [bool]| {
            if !row[start..start + n].iter().any(|&m| m) {
                row[start + rng.below(n)] = true;
            }
        };
        if d.autoregressive {
            ensure(0, d.heads[0], row);
            let rest = d.n_logits() - d.heads[0];
            for e in 0..d.heads[0] {
                for &h in ungated.iter().filter(|&&h| h > 0) {
                    let start = d.heads[0] + e * rest + offsets[h] - d.heads[0];
                    ensure(start, d.heads[h], row);
                }
            }
        } else {
            for &h in &ungated {
                ensure(offsets[h], d.heads[h], row);
            }
        }
    }
    masks
}

/// Whether `actions` (one row) are legal under `mask` (one row): each head that takes part
/// chose a legal entry, each that does not is 0.
fn legal(d: &DiscreteSpace, actions: &[f32], mask: &[bool]) -> bool {
    let offsets = d.offsets();
    let rest = d.n_logits() - d.heads[0];
    (0..d.heads.len()).all(|h| {
        let a = actions[h] as usize;
        let open = d
            .active_when
            .iter()
            .filter(|c| c.head == h)
            .all(|c| c.values.contains(&(actions[c.if_head] as usize)));
        let at = if d.autoregressive && h > 0 {
            d.heads[0] + actions[0] as usize * rest + offsets[h] - d.heads[0] + a
        } else {
            offsets[h] + a
        };
        if open {
            mask[at] || !mask[at - a..at - a + d.heads[h]].iter().any(|&m| m)
        } else {
            a == 0
        }
    })
}

/// The play-only policy against `agent` on `obs` / `masks`; returns the largest difference of
/// the actor outputs.
fn check(agent: &Agent, play: &mut Policy, obs: &[f32], masks: &[bool], what: &str) -> f32 {
    let (tch_out, _) = agent.policy().forward_tch(&agent.normalised(obs));
    let diff = assert_close(
        &format!("{what}: actor outputs"),
        &play.actor_outputs(obs).unwrap(),
        &tch_out,
    );
    assert_eq!(
        play.act_greedy(obs, masks).unwrap(),
        agent.act_greedy(obs, masks).unwrap().actions,
        "{what}: greedy actions"
    );
    let sampled = play.act(obs, masks).unwrap();
    let space = agent.action_space();
    assert_eq!(sampled.len(), obs.len() / agent.obs_dim() * space.n_sub());
    assert!(sampled.iter().all(|a| a.is_finite()), "{what}: sampled");
    if let ActionSpace::Discrete(d) = space {
        let (k, m) = (d.heads.len(), d.mask_len());
        for (r, row) in sampled.chunks_exact(k).enumerate() {
            assert!(
                legal(d, row, &masks[r * m..(r + 1) * m]),
                "{what}: sampled row {r} {row:?} is not legal"
            );
        }
    }
    diff
}

/// Observations in the range of `env`'s (a builtin one's, or random 0/1 planes without one).
fn observations(agent: &Agent, seen: &[f32], rows: usize, rng: &mut Rng) -> Vec<f32> {
    let d = agent.obs_dim();
    let mut obs = seen.to_vec();
    while obs.len() < rows * d {
        if seen.is_empty() {
            obs.push((rng.uniform() < 0.2) as u8 as f32);
        } else {
            // Perturbed copies of what the environments showed.
            let i = obs.len() % seen.len();
            obs.push(seen[i] + (rng.uniform() as f32 - 0.5) * 0.5);
        }
    }
    obs.truncate(rows * d);
    obs
}

/// Trains `cfg` a few updates: on its builtin environment, or (without one) on random 0/1
/// observations, masks and rewards. Returns the agent and the last observations.
fn trained(cfg: Config) -> (Agent, Vec<f32>) {
    let updates = 3;
    if let Some(env) = cfg.env.clone() {
        let mut envs = VecEnv::from_config(&env, cfg.num_envs, cfg.seed).unwrap();
        let mut agent = Agent::new(cfg).unwrap();
        let mut obs = envs.reset();
        let steps = agent.config().num_steps * updates + 1;
        run(&mut agent, &mut envs, &mut obs, steps);
        assert!(agent.stats().updates >= updates as u64);
        return (agent, obs);
    }
    let n = cfg.num_envs;
    let mut agent = Agent::new(cfg).unwrap();
    let mut rng = Rng::new(11);
    let space = agent.action_space().clone();
    let mut obs = observations(&agent, &[], n, &mut rng);
    while agent.stats().updates < updates as u64 {
        let masks = masks_for(&space, n, &mut rng);
        let out = agent.act(&obs, &masks).unwrap();
        // Reward the entity head's choice, so the update has something to follow.
        let rewards: Vec<f32> = (0..n)
            .map(|r| (out.actions[r * space.n_sub()] as usize % 3) as f32 - 1.0)
            .collect();
        obs = observations(&agent, &[], n, &mut rng);
        agent
            .observe(&rewards, &vec![false; n], &vec![false; n], &obs, None)
            .unwrap();
    }
    (agent, obs)
}

fn microrts(extra: &[&str]) -> Config {
    let text = std::fs::read_to_string(format!(
        "{}/../../configs/paper-microrts.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let mut overrides: Vec<String> = [
        "num_envs=4",
        "num_steps=8",
        "ppo.num_minibatches=2",
        "ppo.update_epochs=2",
        "ppo.learning_rate=3e-3",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    overrides.extend(extra.iter().map(|s| s.to_string()));
    Config::from_toml_with_overrides(&text, &overrides).unwrap()
}

#[test]
fn the_play_only_runtime_matches_libtorch_for_every_network_kind() {
    let cases: Vec<(&str, Config)> = vec![
        (
            "mlp tanh, continuous",
            config("smoke", &["num_envs=8", "num_steps=64"]),
        ),
        (
            "mlp relu, continuous",
            config(
                "smoke",
                &[
                    "num_envs=3",
                    "num_steps=64",
                    "network.kind=\"mlp\"",
                    "network.hidden=[32, 17, 9]",
                    "network.activation=\"relu\"",
                ],
            ),
        ),
        (
            "mlp tanh, discrete autoregressive",
            config("code-lock", &["num_envs=8", "num_steps=64"]),
        ),
        (
            "mlp relu, microRTS heads",
            microrts(&["network={ kind = \"mlp\", hidden = [64, 32], activation = \"relu\" }"]),
        ),
        (
            "cnn shared critic, microRTS heads",
            microrts(&["network.shared_critic=true"]),
        ),
        (
            "cnn separate critic, microRTS heads",
            microrts(&["network.shared_critic=false"]),
        ),
        ("gridnet, microRTS heads", gridnet(10)),
    ];
    for (what, cfg) in cases {
        let (agent, seen) = trained(cfg);
        let mut rng = Rng::new(5);
        let rows = 64;
        let obs = observations(&agent, &seen, rows, &mut rng);
        let masks = masks_for(agent.action_space(), rows, &mut rng);

        let mut from_agent = agent.play_policy().unwrap();
        let d0 = check(
            &agent,
            &mut from_agent,
            &obs,
            &masks,
            &format!("{what} (in memory)"),
        );

        let file = tmp(&format!(
            "{}.policy.safetensors",
            what.replace([' ', ','], "_")
        ));
        agent.export_policy(&file).unwrap();
        let mut from_file = Policy::load(&file).unwrap();
        let d1 = check(
            &agent,
            &mut from_file,
            &obs,
            &masks,
            &format!("{what} (policy file)"),
        );

        let ckpt = tmp(&format!(
            "{}.ckpt.safetensors",
            what.replace([' ', ','], "_")
        ));
        agent.save(&ckpt).unwrap();
        // A checkpoint loads as it is when its config names the spaces; one whose built-in
        // environment gives them says to export it.
        let d2 = if agent.config().env.is_none() {
            let mut from_ckpt = Policy::load(&ckpt).unwrap();
            check(
                &agent,
                &mut from_ckpt,
                &obs,
                &masks,
                &format!("{what} (checkpoint)"),
            )
        } else {
            let e = Policy::load(&ckpt).unwrap_err().to_string();
            assert!(e.contains("jointppo export"), "{what}: {e}");
            f32::NAN
        };
        let (file_len, ckpt_len) = (len(&file), len(&ckpt));
        assert!(
            file_len < ckpt_len,
            "{what}: policy {file_len} bytes, checkpoint {ckpt_len}"
        );
        std::fs::remove_file(&file).unwrap();
        std::fs::remove_file(&ckpt).unwrap();

        // One row at a time acts as the batch does.
        let d = agent.obs_dim();
        let m = agent.action_space().mask_len();
        let k = agent.action_space().n_sub();
        let batch = from_file.act_greedy(&obs, &masks).unwrap();
        for r in [0, rows / 2, rows - 1] {
            let one = from_file
                .act_greedy(&obs[r * d..(r + 1) * d], &masks[r * m..(r + 1) * m])
                .unwrap();
            assert_eq!(one, batch[r * k..(r + 1) * k], "{what}: row {r} alone");
        }
        // Seeded sampling is reproducible.
        from_file.seed(9);
        let a = from_file.act(&obs, &masks).unwrap();
        from_file.seed(9);
        assert_eq!(
            a,
            from_file.act(&obs, &masks).unwrap(),
            "{what}: seeded sampling"
        );
        println!(
            "{what}: max |plain - libtorch| = {:.2e} / {:.2e} / {:.2e} (memory / file / checkpoint); {rows} rows",
            d0, d1, d2
        );
    }
}

/// The microRTS settings with a small gridnet on a `side x side` map.
fn gridnet(side: usize) -> Config {
    microrts(&[
        &format!("obs_dim={}", 27 * side * side),
        &format!("action.heads=[{}, 6, 4, 4, 4, 4, 7, 49]", side * side),
        "action.per_entity_logits=true",
        &format!("network={{ kind = \"gridnet\", obs_shape = [27, {side}, {side}], channels = [8, 16, 16] }}"),
    ])
}

#[test]
fn a_gridnet_trained_on_one_map_size_plays_others() {
    let (agent, _) = trained(gridnet(10));
    let ckpt_file = tmp("gridnet-10.ckpt.safetensors");
    agent.save(&ckpt_file).unwrap();
    let ckpt = jointppo_policy::container::read(&ckpt_file).unwrap();
    let file = tmp("gridnet-10.policy.safetensors");
    agent.export_policy(&file).unwrap();
    let trained_on_10 = Policy::load(&file).unwrap();
    let mut rng = Rng::new(8);
    // 8x8 and 12x12 crop the decoder's map (8 -> 1 -> 16, 12 -> 2 -> 16), 16x16 fills it.
    for side in [8, 12, 16] {
        let cfg = gridnet(side);
        let action = cfg.action.clone().unwrap();
        let network = cfg.network.clone();
        // libtorch with the 10x10 agent's weights, on this map.
        let mut reference =
            jointppo::torch::TorchPolicy::new(cfg.obs_dim.unwrap(), action.clone(), &network, 1);
        reference.load_parameters(&ckpt).unwrap();
        let mut play = trained_on_10.for_map(side, side).unwrap();
        assert_eq!(play.obs_dim(), 27 * side * side);
        assert_eq!(play.mask_len(), reference.space.mask_len());
        let rows = 6;
        let obs: Vec<f32> = (0..rows * 27 * side * side)
            .map(|_| (rng.uniform() < 0.2) as u8 as f32)
            .collect();
        let masks = masks_for(&action, rows, &mut rng);
        let (tch_out, _) = reference.forward_tch(&obs);
        let diff = assert_close(
            &format!("{side}x{side}: actor outputs"),
            &play.actor_outputs(&obs).unwrap(),
            &tch_out,
        );
        let greedy = play.act_greedy(&obs, &masks).unwrap();
        assert_eq!(
            greedy,
            reference.act(&obs, &masks, None).unwrap().actions,
            "{side}x{side}: greedy actions"
        );
        let ActionSpace::Discrete(d) = &action else {
            unreachable!()
        };
        let m = d.mask_len();
        for (r, row) in play
            .act(&obs, &masks)
            .unwrap()
            .chunks_exact(d.heads.len())
            .enumerate()
        {
            assert!(
                legal(d, row, &masks[r * m..(r + 1) * m]),
                "{side}x{side}: row {r}"
            );
        }
        // The map's size policy file: written and read back, it is that map's policy.
        let resized = tmp(&format!("gridnet-{side}.policy.safetensors"));
        play.save(&resized).unwrap();
        let back = Policy::load(&resized).unwrap();
        assert_eq!(back.obs_dim(), play.obs_dim());
        assert_eq!(back.act_greedy(&obs, &masks).unwrap(), greedy);
        std::fs::remove_file(&resized).unwrap();
        println!("gridnet trained on 10x10, on {side}x{side}: max |plain - libtorch| = {diff:.2e}");
    }
    // Training goes on on another map: the checkpoint resumed with the 16x16 sizes is the same
    // network, its optimiser state carried over.
    let sizes16: Vec<String> = [
        format!("obs_dim={}", 27 * 16 * 16),
        "action.heads=[256, 6, 4, 4, 4, 4, 7, 49]".to_string(),
        "network.obs_shape=[27, 16, 16]".to_string(),
    ]
    .into();
    let (mut moved, _) = Agent::load_overriding(&ckpt_file, &sizes16).unwrap();
    assert_eq!(moved.obs_dim(), 27 * 256);
    assert_eq!(moved.stats().updates, agent.stats().updates);
    let mut rng16 = Rng::new(2);
    let obs16: Vec<f32> = (0..4 * 27 * 256)
        .map(|_| (rng16.uniform() < 0.2) as u8 as f32)
        .collect();
    let (moved_out, _) = moved.policy().forward_tch(&obs16);
    let on_16 = trained_on_10.for_map(16, 16).unwrap();
    assert_close(
        "resumed on 16x16",
        &on_16.actor_outputs(&obs16).unwrap(),
        &moved_out,
    );
    let masks16 = masks_for(moved.action_space(), 4, &mut rng16);
    moved.act(&obs16, &masks16).unwrap();
    // ... but not with a rollout of the old map in it, nor for another network.
    let partial = tmp("gridnet-16-partial.ckpt.safetensors");
    moved.save(&partial).unwrap();
    let back_to_10: Vec<String> = [
        format!("obs_dim={}", 27 * 100),
        "action.heads=[100, 6, 4, 4, 4, 4, 7, 49]".to_string(),
        "network.obs_shape=[27, 10, 10]".to_string(),
    ]
    .into();
    let e = Agent::load_overriding(&partial, &back_to_10)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("rollout on its own map size"), "{e}");
    std::fs::remove_file(&partial).unwrap();
    let mlp_ckpt = tmp("mlp-10.ckpt.safetensors");
    Agent::new(microrts(&["network={ kind = \"mlp\", hidden = [16] }"]))
        .unwrap()
        .save(&mlp_ckpt)
        .unwrap();
    let e = Agent::load_overriding(&mlp_ckpt, &sizes16[..2])
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("cannot change when resuming"), "{e}");
    std::fs::remove_file(&mlp_ckpt).unwrap();

    // Only a gridnet plays other map sizes, and only on maps with cells.
    let mlp = microrts(&["network={ kind = \"mlp\", hidden = [16] }"]);
    let e = Agent::new(mlp)
        .unwrap()
        .play_policy()
        .unwrap()
        .for_map(8, 8)
        .unwrap_err()
        .to_string();
    assert!(e.contains("only a gridnet"), "{e}");
    let e = trained_on_10.for_map(0, 8).unwrap_err().to_string();
    assert!(e.contains("0x8"), "{e}");
    std::fs::remove_file(&file).unwrap();
    std::fs::remove_file(&ckpt_file).unwrap();
}

fn len(p: &Path) -> u64 {
    std::fs::metadata(p).unwrap().len()
}

fn model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/microrts-10x10-coacai.safetensors")
}

/// The committed microRTS model (a version 1 checkpoint) and its export act greedily as the
/// libtorch agent does, and the export is a few MB.
#[test]
fn the_committed_microrts_model_and_its_export_act_as_the_agent() {
    let agent = Agent::load(&model()).unwrap();
    let mut rng = Rng::new(3);
    let rows = 16;
    let obs = observations(&agent, &[], rows, &mut rng);
    let masks = masks_for(agent.action_space(), rows, &mut rng);
    let mut from_ckpt = Policy::load(&model()).unwrap();
    let d0 = check(&agent, &mut from_ckpt, &obs, &masks, "committed model");
    let file = tmp("microrts.policy.safetensors");
    agent.export_policy(&file).unwrap();
    let mut exported = Policy::load(&file).unwrap();
    let d1 = check(
        &agent,
        &mut exported,
        &obs,
        &masks,
        "committed model, exported",
    );
    let size = len(&file);
    std::fs::remove_file(&file).unwrap();
    assert!(size < 5 << 20, "the export is {size} bytes");
    println!(
        "committed model: max |plain - libtorch| = {d0:.2e} (checkpoint) / {d1:.2e} (export); export {size} bytes, checkpoint {} bytes",
        len(&model())
    );
}

/// Acting time per row on the committed model: the play-only runtime against the libtorch
/// agent's `act_greedy` (one process, same machine; printed, not asserted).
#[test]
fn act_time_per_row_on_the_committed_model() {
    let agent = Agent::load(&model()).unwrap();
    let play = Policy::load(&model()).unwrap();
    let mut rng = Rng::new(8);
    for rows in [1usize, 24] {
        let obs = observations(&agent, &[], rows, &mut rng);
        let masks = masks_for(agent.action_space(), rows, &mut rng);
        let time = |f: &dyn Fn()| {
            f();
            let reps = 200 / rows.min(8) + 1;
            let t = std::time::Instant::now();
            for _ in 0..reps {
                f();
            }
            t.elapsed().as_secs_f64() / (reps * rows) as f64 * 1e6
        };
        let tch = time(&|| {
            agent.act_greedy(&obs, &masks).unwrap();
        });
        let plain = time(&|| {
            play.act_greedy(&obs, &masks).unwrap();
        });
        // The agent acts through its own plain-Rust copy of an MLP where that is faster (small
        // batches); this is its libtorch forward alone.
        let forward_tch = time(&|| {
            agent.policy().forward_tch(&obs);
        });
        println!(
            "act_greedy, {rows} rows: libtorch agent {tch:.1} us/row (its libtorch forward alone {forward_tch:.1}), play-only {plain:.1} us/row"
        );
    }
}

/// A policy file taken apart, changed by `edit`, and written back (checksummed anew unless
/// `edit` breaks the bytes themselves).
fn rewritten(
    good: &Path,
    name: &str,
    edit: impl FnOnce(&mut Vec<(String, Vec<usize>, Vec<f32>)>, &mut serde_json::Value),
) -> PathBuf {
    use jointppo_policy::container;
    use jointppo_policy::policy::{FORMAT, META_KEY};
    let bytes = std::fs::read(good).unwrap();
    let ckpt = container::from_bytes(&bytes, FORMAT, good).unwrap();
    let mut arrays: Vec<(String, Vec<usize>, Vec<f32>)> = ckpt
        .arrays
        .iter()
        .map(|(n, a)| (n.clone(), a.shape.clone(), a.to_f32(good, n).unwrap()))
        .collect();
    arrays.sort_by(|a, b| a.0.cmp(&b.0));
    let mut meta: serde_json::Value = serde_json::from_str(&ckpt.metadata[META_KEY]).unwrap();
    edit(&mut arrays, &mut meta);
    let metadata = std::collections::HashMap::from([(META_KEY.to_string(), meta.to_string())]);
    let out = tmp(name);
    let bytes =
        container::to_bytes(&out, FORMAT, container::f32_arrays(&arrays), metadata).unwrap();
    std::fs::write(&out, bytes).unwrap();
    out
}

/// Corrupted and hostile policy files are refused with an error that names the problem;
/// nothing panics.
#[test]
fn hostile_policy_files_are_refused_by_name() {
    let agent = Agent::new(config("code-lock", &["num_envs=4", "num_steps=32"])).unwrap();
    let good = tmp("hostile-good.policy.safetensors");
    agent.export_policy(&good).unwrap();
    Policy::load(&good).unwrap();
    let refused = |path: &Path, needle: &str| {
        let e = Policy::load(path).unwrap_err().to_string();
        assert!(e.contains(needle), "expected `{needle}` in: {e}");
        std::fs::remove_file(path).unwrap();
    };
    let bytes = std::fs::read(&good).unwrap();
    let raw = |name: &str, bytes: &[u8]| {
        let p = tmp(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    refused(
        &raw("truncated", &bytes[..bytes.len() / 2]),
        "truncated or corrupted",
    );
    refused(&raw("header", &bytes[..7]), "not a safetensors file");
    let mut flipped = bytes.clone();
    *flipped.last_mut().unwrap() ^= 0x40;
    refused(&raw("flipped", &flipped), "checksum");
    refused(&raw("empty", b""), "not a safetensors file");

    refused(
        &rewritten(&good, "shape", |a, _| {
            let w = a.iter_mut().find(|t| t.0 == "actor.0.weight").unwrap();
            w.1.reverse();
        }),
        "tensor `actor.0.weight` has shape",
    );
    refused(&rewritten(&good, "nan", |a, _| a[0].2[0] = f32::NAN), "NaN");
    refused(
        &rewritten(&good, "missing", |a, _| a.retain(|t| t.0 != "actor.1.bias")),
        "has no tensor `actor.1.bias`",
    );
    refused(
        &rewritten(&good, "version", |_, m| m["version"] = 2.into()),
        "policy format version 2",
    );
    refused(
        &rewritten(&good, "format", |_, m| {
            m["format"] = "something-else".into()
        }),
        "does not name the format",
    );
    refused(
        &rewritten(&good, "unknown-field", |_, m| m["extra"] = 1.into()),
        "unreadable",
    );
    refused(
        &rewritten(&good, "heads", |_, m| {
            m["action"]["heads"] = serde_json::json!([u64::MAX, u64::MAX, 3])
        }),
        "too large",
    );
    refused(
        &rewritten(&good, "obs-dim", |_, m| m["obs_dim"] = 7.into()),
        "24 means and 24 variances, expected 7",
    );
    refused(
        &rewritten(&good, "variance", |_, m| {
            m["obs_norm"]["stats"]["var"][0] = (-1.0).into()
        }),
        "obs_norm.stats.var element 0 is negative",
    );
    refused(
        &rewritten(&good, "norm-len", |_, m| {
            m["obs_norm"]["stats"]["mean"].as_array_mut().unwrap().pop();
        }),
        "obs_norm.stats has",
    );
    let dir = tmp("a-directory");
    std::fs::create_dir_all(&dir).unwrap();
    let e = Policy::load(&dir).unwrap_err().to_string();
    assert!(e.contains("not a regular file"), "{e}");
    std::fs::remove_dir(&dir).unwrap();
    let e = Policy::load(&tmp("does-not-exist"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("No such file"), "{e}");

    // Bad input to a good policy.
    let policy = Policy::load(&good).unwrap();
    let (d, m) = (policy.obs_dim(), policy.mask_len());
    let obs = vec![0.5f32; 2 * d];
    let masks = vec![true; 2 * m];
    policy.act_greedy(&obs, &masks).unwrap();
    let err = |r: jointppo_policy::Result<Vec<f32>>| r.unwrap_err().to_string();
    assert!(err(policy.act_greedy(&obs[..d + 1], &masks)).contains("obs_dim"));
    assert!(err(policy.act_greedy(&[], &[])).contains("obs"));
    assert!(err(policy.act_greedy(&obs, &masks[1..])).contains("masks"));
    let mut nan = obs.clone();
    nan[d + 2] = f32::INFINITY;
    assert!(err(policy.act_greedy(&nan, &masks)).contains("finite"));
    // A row with no legal choice: its heads take no part (0), as the agent's do.
    let mut none = masks.clone();
    none[m..].iter_mut().for_each(|b| *b = false);
    let k = policy.n_sub();
    assert_eq!(policy.act_greedy(&obs, &none).unwrap()[k..], vec![0.0; k]);
    std::fs::remove_file(&good).unwrap();
}

/// Sampling at a temperature: discrete heads draw from `softmax(logits / t)` (the entity head's
/// frequencies over many draws match it, and differ from the policy's own), a vanishing
/// temperature gives the greedy actions, Gaussian noise scales by `t`; temperature 1 is the
/// policy as loaded, and a temperature that is not positive and finite is refused by name.
#[test]
fn sampling_temperature_sharpens_the_policy_towards_greedy() {
    let mut rng = Rng::new(21);
    let agent = Agent::load(&model()).unwrap();
    let ActionSpace::Discrete(space) = agent.action_space().clone() else {
        unreachable!("the microRTS model is discrete")
    };
    let rows = 16;
    let obs = observations(&agent, &[], rows, &mut rng);
    let masks = masks_for(agent.action_space(), rows, &mut rng);
    let mut play = Policy::load(&model()).unwrap();
    play.seed(5);
    let as_loaded = play.act(&obs, &masks).unwrap();
    play.set_temperature(1.0).unwrap();
    play.seed(5);
    assert_eq!(play.act(&obs, &masks).unwrap(), as_loaded, "temperature 1");
    play.set_temperature(1e-4).unwrap();
    assert_eq!(
        play.act(&obs, &masks).unwrap(),
        play.act_greedy(&obs, &masks).unwrap(),
        "a vanishing temperature"
    );

    // The entity head of one row, drawn many times at t = 0.5.
    let (d, m, entities) = (agent.obs_dim(), space.mask_len(), space.heads[0]);
    let (row_obs, row_mask) = (&obs[..d], &masks[..m]);
    let logits = &play.actor_outputs(row_obs).unwrap()[..entities];
    let softmax = |t: f64| -> Vec<f64> {
        let w: Vec<f64> = (0..entities)
            .map(|e| match row_mask[e] {
                true => (logits[e] as f64 / t).exp(),
                false => 0.0,
            })
            .collect();
        let sum: f64 = w.iter().sum();
        w.iter().map(|x| x / sum).collect()
    };
    let (t, draws) = (0.5, 4000);
    play.set_temperature(t as f32).unwrap();
    let mut counts = vec![0usize; entities];
    for _ in 0..draws {
        counts[play.act(row_obs, row_mask).unwrap()[0] as usize] += 1;
    }
    let (expected, untempered) = (softmax(t), softmax(1.0));
    let top = (0..entities)
        .max_by(|&a, &b| expected[a].total_cmp(&expected[b]))
        .unwrap();
    let (p, seen) = (expected[top], counts[top] as f64 / draws as f64);
    let sigma = (p * (1.0 - p) / draws as f64).sqrt();
    println!("entity {top}: drawn {seen:.4}, softmax(l / {t}) {p:.4}, softmax(l) {:.4}, sigma {sigma:.4}", untempered[top]);
    assert!(
        (seen - p).abs() < 5.0 * sigma,
        "entity {top}: drawn {seen}, expected {p}"
    );
    assert!(
        (seen - untempered[top]).abs() > 5.0 * sigma,
        "the draws cannot tell t = {t} from t = 1 here"
    );
    assert!(
        (0..entities).all(|e| row_mask[e] || counts[e] == 0),
        "a masked entity was drawn"
    );

    // Gaussian actions: the noise scales by t.
    let continuous = Agent::new(config("smoke", &[])).unwrap();
    let file = tmp("temperature.policy.safetensors");
    continuous.export_policy(&file).unwrap();
    let mut gaussian = Policy::load(&file).unwrap();
    std::fs::remove_file(&file).unwrap();
    let obs = observations(&continuous, &[], 8, &mut rng);
    let mean = gaussian.actor_outputs(&obs).unwrap();
    gaussian.seed(3);
    let at_one = gaussian.act(&obs, &[]).unwrap();
    gaussian.set_temperature(0.25).unwrap();
    gaussian.seed(3);
    let at_quarter = gaussian.act(&obs, &[]).unwrap();
    let scaled: Vec<f32> = mean
        .iter()
        .zip(&at_one)
        .map(|(mu, a)| mu + 0.25 * (a - mu))
        .collect();
    assert_close("noise at t = 0.25", &at_quarter, &scaled);

    for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        let err = gaussian.set_temperature(bad).unwrap_err().to_string();
        assert!(err.contains("temperature"), "{bad}: {err}");
    }
    assert_eq!(
        gaussian.temperature(),
        0.25,
        "a refused temperature changes nothing"
    );
}
