//! The gridnet's training path ([`ActorCritic::forward_heads`], which computes only the chosen
//! cell's logits of the later heads) against its full outputs read through `head_logits`: the
//! same logits and the same parameter gradients, on maps its decoder crops and on one it fills,
//! square or not, with chosen cells at the corners and edges.

use jointppo::torch::distributions::head_logits;
use jointppo::torch::network::ActorCritic;
use jointppo_policy::network::NetworkConfig;
use jointppo_policy::rng::Rng;
use jointppo_policy::space::DiscreteSpace;
use tch::{nn, Device, Kind, Tensor};

fn grads(vs: &nn::VarStore) -> Vec<(String, Vec<f32>)> {
    let mut out: Vec<(String, Vec<f32>)> = vs
        .variables()
        .into_iter()
        .map(|(name, t)| {
            let g = t.grad();
            let g = if g.defined() { g } else { t.zeros_like() };
            (name, Vec::try_from(g.flatten(0, -1)).unwrap())
        })
        .collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

fn zero_grads(vs: &nn::VarStore) {
    for t in vs.variables().values() {
        let mut g = t.grad();
        if g.defined() {
            let _ = g.zero_();
        }
    }
}

#[test]
fn the_training_path_gives_the_heads_logits_of_the_full_outputs() {
    let mut rng = Rng::new(4);
    for (h, w) in [(10, 10), (16, 16), (8, 12), (5, 3)] {
        let space = DiscreteSpace {
            heads: vec![h * w, 6, 4, 7],
            autoregressive: true,
            per_entity_logits: true,
            active_when: Vec::new(),
        };
        let cfg = NetworkConfig::Gridnet {
            obs_shape: [5, h, w],
            channels: vec![4, 8, 8],
            padded: false,
        };
        tch::manual_seed(7);
        let vs = nn::VarStore::new(Device::Cpu);
        let net = ActorCritic::new(&vs.root(), &cfg, 5 * h * w, space.n_outputs(), false);
        let batch = 40;
        let obs: Vec<f32> = (0..batch * 5 * h * w)
            .map(|_| rng.normal() as f32)
            .collect();
        let obs = Tensor::from_slice(&obs).view([batch as i64, (5 * h * w) as i64]);
        // Every corner and edge cell, then random ones; random later choices.
        let corners = [0, w - 1, (h - 1) * w, h * w - 1, w / 2, (h / 2) * w];
        let actions: Vec<i64> = (0..batch)
            .flat_map(|b| {
                let cell = corners.get(b).copied().unwrap_or_else(|| rng.below(h * w));
                [
                    cell as i64,
                    rng.below(6) as i64,
                    rng.below(4) as i64,
                    rng.below(7) as i64,
                ]
            })
            .collect();
        let actions = Tensor::from_slice(&actions).view([batch as i64, 4]);
        // Random weights per logit, so that every entry's gradient matters.
        let weights = Tensor::randn(
            [batch as i64, space.n_logits() as i64],
            (Kind::Float, Device::Cpu),
        );

        let (full, values_full) = net.forward(&obs);
        let reference = head_logits(&space, &full, &actions);
        zero_grads(&vs);
        ((&reference * &weights).sum(Kind::Float) + values_full.sum(Kind::Float)).backward();
        let reference_grads = grads(&vs);

        let (fast, values_fast) = net.forward_heads(&obs, &space, &actions);
        assert_eq!(fast.size(), reference.size(), "{h}x{w}");
        let diff = (&fast - &reference).abs().max().double_value(&[]);
        let scale = reference.abs().max().double_value(&[]);
        assert!(
            diff <= 1e-5 * scale.max(1.0),
            "{h}x{w}: logits differ by {diff} (scale {scale})"
        );
        assert_eq!(
            Vec::<f32>::try_from(values_fast.detach()).unwrap(),
            Vec::<f32>::try_from(values_full.detach()).unwrap()
        );
        zero_grads(&vs);
        ((&fast * &weights).sum(Kind::Float) + values_fast.sum(Kind::Float)).backward();
        for ((name, a), (_, b)) in grads(&vs).iter().zip(&reference_grads) {
            let scale = b.iter().fold(1f32, |m, x| m.max(x.abs()));
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                assert!(
                    (x - y).abs() <= 1e-4 * scale,
                    "{h}x{w}: gradient of {name}[{i}]: {x} vs {y}"
                );
            }
        }
    }
}
