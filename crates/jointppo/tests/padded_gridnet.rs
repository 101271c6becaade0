//! A gridnet with `padded = true` (training on maps of several sizes at once, each zero-padded
//! to the largest): every sample of a padded batch gives the actor outputs, values and
//! parameter gradients of its map unpadded, in libtorch and in the play-only runtime, and an
//! agent trains on such batches.

use std::collections::BTreeMap;

use jointppo::torch::network::ActorCritic;
use jointppo::{Agent, Config};
use jointppo_policy::network::NetworkConfig;
use jointppo_policy::rng::Rng;
use jointppo_policy::space::DiscreteSpace;
use jointppo_policy::Policy;
use tch::{nn, Device, Kind, Tensor};

const PLANES: usize = 5;
/// The canvas: the largest map of the batch.
const HEIGHT: usize = 12;
const WIDTH: usize = 10;
/// Each sample's own map: the canvas itself, maps the decoder crops, a single row or column.
const MAPS: [(usize, usize); 7] = [(12, 10), (8, 8), (5, 3), (11, 10), (12, 4), (1, 7), (7, 1)];
/// Logits per cell after its entity logit.
const LATER: usize = 6 + 4 + 7;

fn space(h: usize, w: usize) -> DiscreteSpace {
    DiscreteSpace {
        heads: vec![h * w, 6, 4, 7],
        autoregressive: true,
        per_entity_logits: true,
        active_when: Vec::new(),
    }
}

fn gridnet(h: usize, w: usize, padded: bool) -> NetworkConfig {
    NetworkConfig::Gridnet {
        obs_shape: [PLANES, h, w],
        channels: vec![4, 8, 8],
        padded,
    }
}

/// An `h x w` map's observation with no zero entry, and the same map on the canvas.
fn observation(h: usize, w: usize, rng: &mut Rng) -> (Vec<f32>, Vec<f32>) {
    let own: Vec<f32> = (0..PLANES * h * w)
        .map(|_| rng.normal() as f32 + 3.0)
        .collect();
    let mut canvas = vec![0.0; PLANES * HEIGHT * WIDTH];
    for p in 0..PLANES {
        for y in 0..h {
            let from = (p * h + y) * w;
            let to = (p * HEIGHT + y) * WIDTH;
            canvas[to..to + w].copy_from_slice(&own[from..from + w]);
        }
    }
    (own, canvas)
}

fn grads(vs: &nn::VarStore) -> BTreeMap<String, Tensor> {
    vs.variables()
        .into_iter()
        .map(|(name, t)| (name, t.grad().detach().copy()))
        .collect()
}

fn values(t: &Tensor) -> Vec<f32> {
    Vec::try_from(t.detach().flatten(0, -1)).unwrap()
}

fn assert_close(what: &str, a: &[f32], b: &[f32]) {
    assert_eq!(a.len(), b.len(), "{what}");
    let scale = b.iter().fold(1f32, |m, x| m.max(x.abs()));
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= 1e-4 * scale, "{what}[{i}]: {x} vs {y}");
    }
}

#[test]
fn each_sample_of_a_padded_batch_is_read_as_its_map_unpadded() {
    let mut rng = Rng::new(3);
    tch::manual_seed(5);
    let vs = nn::VarStore::new(Device::Cpu);
    let cells = HEIGHT * WIDTH;
    let net = ActorCritic::new(
        &vs.root(),
        &gridnet(HEIGHT, WIDTH, true),
        PLANES * cells,
        space(HEIGHT, WIDTH).n_outputs(),
        false,
    );
    let samples: Vec<_> = MAPS
        .iter()
        .map(|&(h, w)| {
            let (own, canvas) = observation(h, w, &mut rng);
            // The source cell at the map's far corner, the others random.
            let action = [
                (h - 1) * WIDTH + w - 1,
                rng.below(6),
                rng.below(4),
                rng.below(7),
            ];
            let weights: Vec<f32> = (0..h * w + LATER).map(|_| rng.normal() as f32).collect();
            (h, w, own, canvas, action, weights)
        })
        .collect();
    let batch = samples.len() as i64;
    let obs: Vec<f32> = samples.iter().flat_map(|s| s.3.clone()).collect();
    let obs = Tensor::from_slice(&obs).view([batch, (PLANES * cells) as i64]);
    let actions: Vec<i64> = samples.iter().flat_map(|s| s.4.map(|a| a as i64)).collect();
    let actions = Tensor::from_slice(&actions).view([batch, 4]);

    let (all, all_values) = net.forward(&obs);
    let (heads, head_values) = net.forward_heads(&obs, &space(HEIGHT, WIDTH), &actions);
    assert_close("values", &values(&head_values), &values(&all_values));
    assert_close("value", &values(&net.value(&obs)), &values(&all_values));
    // The loss of each sample's map cells and later logits, summed over the batch.
    let mut loss = head_values.sum(Kind::Float);
    for (b, (h, w, .., weights)) in samples.iter().enumerate() {
        let row = heads.get(b as i64);
        for y in 0..*h {
            let own = Tensor::from_slice(&weights[y * w..(y + 1) * w]);
            loss += (row.narrow(0, (y * WIDTH) as i64, *w as i64) * own).sum(Kind::Float);
        }
        let later = Tensor::from_slice(&weights[h * w..]);
        loss += (row.narrow(0, cells as i64, LATER as i64) * later).sum(Kind::Float);
    }
    loss.backward();
    let padded_grads = grads(&vs);
    let mut summed: BTreeMap<String, Tensor> = BTreeMap::new();

    for (b, (h, w, own, _, action, weights)) in samples.iter().enumerate() {
        let (h, w) = (*h, *w);
        let what = format!("{h}x{w}");
        let mut alone_vs = nn::VarStore::new(Device::Cpu);
        let alone = ActorCritic::new(
            &alone_vs.root(),
            &gridnet(h, w, false),
            PLANES * h * w,
            space(h, w).n_outputs(),
            false,
        );
        alone_vs.copy(&vs).unwrap();
        let own = Tensor::from_slice(own).view([1, (PLANES * h * w) as i64]);
        let (reference, reference_values) = alone.forward(&own);
        let reference = values(&reference);
        let row = values(&all.get(b as i64));
        assert_close(
            &format!("{what}: value"),
            &values(&all_values.get(b as i64)),
            &values(&reference_values),
        );
        for y in 0..h {
            assert_close(
                &format!("{what}: entity logits of row {y}"),
                &row[y * WIDTH..y * WIDTH + w],
                &reference[y * w..(y + 1) * w],
            );
            assert_close(
                &format!("{what}: later logits of row {y}"),
                &row[cells + y * WIDTH * LATER..cells + (y * WIDTH + w) * LATER],
                &reference[h * w + y * w * LATER..h * w + (y + 1) * w * LATER],
            );
        }
        // The same loss on the map alone; its gradients summed over the samples.
        let own_action = [(h - 1) * w + w - 1, action[1], action[2], action[3]];
        let own_action = Tensor::from_slice(&own_action.map(|a| a as i64)).view([1, 4]);
        let (own_heads, own_values) = alone.forward_heads(&own, &space(h, w), &own_action);
        let own_heads = own_heads.get(0);
        assert_close(
            &format!("{what}: chosen cell's later logits"),
            &values(&heads.get(b as i64).narrow(0, cells as i64, LATER as i64)),
            &values(&own_heads.narrow(0, (h * w) as i64, LATER as i64)),
        );
        let loss = own_values.sum(Kind::Float)
            + (own_heads * Tensor::from_slice(weights)).sum(Kind::Float);
        loss.backward();
        for (name, g) in grads(&alone_vs) {
            let total = summed.remove(&name).map_or(g.shallow_clone(), |t| t + g);
            summed.insert(name, total);
        }
    }
    for (name, g) in &padded_grads {
        assert_close(
            &format!("gradient of {name}"),
            &values(g),
            &values(&summed[name]),
        );
    }
}

/// The microRTS preset with a small padded gridnet on the canvas, 27 planes.
fn padded_agent_config() -> Config {
    let text = std::fs::read_to_string(format!(
        "{}/../../configs/paper-microrts.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let cells = HEIGHT * WIDTH;
    let overrides = [
        "num_envs=4".to_string(),
        "num_steps=8".to_string(),
        "ppo.num_minibatches=2".to_string(),
        "ppo.update_epochs=2".to_string(),
        format!("obs_dim={}", 27 * cells),
        format!("action.heads=[{cells}, 6, 4, 4, 4, 4, 7, 49]"),
        "action.per_entity_logits=true".to_string(),
        format!("network={{ kind = \"gridnet\", obs_shape = [27, {HEIGHT}, {WIDTH}], channels = [8, 16, 16], padded = true }}"),
    ];
    Config::from_toml_with_overrides(&text, &overrides).unwrap()
}

/// Env `e`'s map of [`MAPS`], an observation of it on the canvas (0/1 planes, every cell of
/// the map holding a one) and its mask: a few of the map's cells free, each with random legal
/// choices; nothing outside the map.
fn microrts_step(e: usize, rng: &mut Rng) -> (Vec<f32>, Vec<bool>) {
    let (h, w) = MAPS[e % MAPS.len()];
    let cells = HEIGHT * WIDTH;
    let mut obs = vec![0.0; 27 * cells];
    let unit = 78;
    let mut mask = vec![false; cells * (1 + unit)];
    for y in 0..h {
        for x in 0..w {
            let cell = y * WIDTH + x;
            obs[rng.below(27) * cells + cell] = 1.0;
            if rng.uniform() < 0.2 || (y, x) == (0, 0) {
                mask[cell] = true;
                let entries = &mut mask[cells + cell * unit..cells + (cell + 1) * unit];
                let mut start = 0;
                for size in [6, 4, 4, 4, 4, 7, 49] {
                    entries[start + rng.below(size)] = true;
                    for entry in &mut entries[start..start + size] {
                        *entry |= rng.uniform() < 0.3;
                    }
                    start += size;
                }
            }
        }
    }
    (obs, mask)
}

#[test]
fn an_agent_trains_on_maps_of_several_sizes_and_plays_them_as_the_play_only_runtime() {
    let mut agent = Agent::new(padded_agent_config()).unwrap();
    let mut rng = Rng::new(9);
    let n = 4;
    let heads = 8;
    let step = |rng: &mut Rng| -> (Vec<f32>, Vec<bool>) {
        let rows: Vec<_> = (0..n)
            .map(|e| microrts_step(e + rng.below(3), rng))
            .collect();
        (
            rows.iter().flat_map(|r| r.0.clone()).collect(),
            rows.iter().flat_map(|r| r.1.clone()).collect(),
        )
    };
    let (mut obs, mut masks) = step(&mut rng);
    while agent.stats().updates < 3 {
        let out = agent.act(&obs, &masks).unwrap();
        for r in 0..n {
            let cell = out.actions[r * heads] as usize;
            assert!(
                masks[r * masks.len() / n + cell],
                "row {r} chose cell {cell}, not free"
            );
        }
        let rewards: Vec<f32> = (0..n)
            .map(|r| (out.actions[r * heads] as usize % 3) as f32 - 1.0)
            .collect();
        (obs, masks) = step(&mut rng);
        agent
            .observe(&rewards, &vec![false; n], &vec![false; n], &obs, None)
            .unwrap();
    }
    let last = agent.stats().last_update.clone();
    assert!(
        last.policy_loss.is_finite() && last.value_loss.is_finite(),
        "{last:?}"
    );

    // Resumed on other maps: another canvas, padded or not, is the same network; other
    // widths are not.
    let ckpt = std::env::temp_dir().join(format!(
        "jointppo-padded-{}.ckpt.safetensors",
        std::process::id()
    ));
    agent.save(&ckpt).unwrap();
    let on_16 = [
        format!("obs_dim={}", 27 * 256),
        "action.heads=[256, 6, 4, 4, 4, 4, 7, 49]".to_string(),
        "network.obs_shape=[27, 16, 16]".to_string(),
    ];
    for padded in ["true", "false"] {
        let mut o = on_16.to_vec();
        o.push(format!("network.padded={padded}"));
        let (moved, _) = Agent::load_overriding(&ckpt, &o).unwrap();
        assert_eq!(moved.stats().updates, 3);
    }
    let mut wider = on_16.to_vec();
    wider.push("network.channels=[8, 16, 32]".to_string());
    let Err(refused) = Agent::load_overriding(&ckpt, &wider) else {
        panic!("a gridnet of other widths was resumed")
    };
    let refused = refused.to_string();
    assert!(refused.contains("network"), "{refused}");
    std::fs::remove_file(&ckpt).unwrap();

    let file = std::env::temp_dir().join(format!(
        "jointppo-padded-{}.policy.safetensors",
        std::process::id()
    ));
    agent.export_policy(&file).unwrap();
    let play = Policy::load(&file).unwrap();
    std::fs::remove_file(&file).unwrap();
    assert_eq!(
        play.act_greedy(&obs, &masks).unwrap(),
        agent.act_greedy(&obs, &masks).unwrap().actions,
        "greedy actions on the padded batch"
    );
    // Actor outputs agree on each map's own cells (outside them, the mask decides).
    let (tch_out, _) = agent.policy().forward_tch(&agent.normalised(&obs));
    let plain = play.actor_outputs(&obs).unwrap();
    let cells = HEIGHT * WIDTH;
    let per_row = cells * (1 + 6 + 4 + 4 + 4 + 4 + 7 + 49);
    for r in 0..n {
        let row = r * per_row;
        let free: Vec<usize> = (0..cells)
            .filter(|&c| masks[r * masks.len() / n + c])
            .collect();
        for c in free {
            assert_close(
                &format!("row {r} cell {c}"),
                &plain[row + c..row + c + 1],
                &tch_out[row + c..row + c + 1],
            );
        }
    }
}
