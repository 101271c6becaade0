//! The minibatch objective the learner backpropagates against the textbook PPO loss
//! (`loss::tensor::policy_loss - ent_coef * entropy + vf_coef * value loss`, all through
//! autograd): the same parameter gradients for every loss kind, with and without value
//! clipping and the dual clip, for Gaussian and masked multi-categorical policies.

use jointppo::loss::tensor::{policy_loss, LossTensors};
use jointppo::network::NetworkConfig;
use jointppo::objective::{minibatch_objective, Coefficients, Minibatch};
use jointppo::policy::Policy;
use jointppo::rng::Rng;
use jointppo::tensors::{bool_2d, tensor_2d};
use jointppo::{ActionSpace, Config, LossConfig, LossKind};
use tch::{Kind, Tensor};

/// The loss of DESIGN.md, written out with tensors.
fn textbook_loss(policy: &Policy, loss: &LossConfig, coef: Coefficients, mb: &Minibatch) -> Tensor {
    let k = policy.space.n_sub();
    let continuous = matches!(policy.space, ActionSpace::Continuous { .. });
    let active = bool_2d(mb.active, k).to_kind(Kind::Float);
    let masks = (!continuous).then(|| bool_2d(mb.head_masks, policy.space.n_outputs()));
    let (new_logp, entropy, values) = policy.evaluate(
        &tensor_2d(mb.obs, policy.obs_dim),
        &tensor_2d(mb.actions, k),
        masks.as_ref(),
        &active,
    );
    let pg = policy_loss(
        loss,
        &LossTensors {
            new_logp: &new_logp,
            old_logp: &tensor_2d(mb.old_logp, k),
            adv: &Tensor::from_slice(mb.adv),
            active: (!continuous).then_some(&active),
        },
    );
    let returns = Tensor::from_slice(mb.returns);
    let old = Tensor::from_slice(mb.old_values);
    let plain = (&values - &returns).square();
    let v_loss = match coef.value_clip {
        Some(eps) => {
            let clipped = &old + (&values - &old).clamp(-eps, eps);
            plain
                .maximum(&(clipped - &returns).square())
                .mean(Kind::Float)
                * 0.5
        }
        None => plain.mean(Kind::Float) * 0.5,
    };
    pg - entropy.mean(Kind::Float) * coef.ent_coef + v_loss * coef.vf_coef
}

fn gradients(policy: &Policy, objective: Tensor) -> Vec<(String, Vec<f32>)> {
    for (_, p) in policy.named_parameters() {
        let mut g = p.grad();
        if g.defined() {
            let _ = g.zero_();
        }
    }
    objective.backward();
    policy
        .named_parameters()
        .iter()
        .map(|(name, p)| (name.clone(), jointppo::tensors::to_vec(&p.grad())))
        .collect()
}

/// Rows of experience acted by `policy`, with behaviour log-probs perturbed so that ratios
/// spread across and beyond the clip range.
struct Experience {
    obs: Vec<f32>,
    actions: Vec<f32>,
    old_logp: Vec<f32>,
    adv: Vec<f32>,
    returns: Vec<f32>,
    old_values: Vec<f32>,
    active: Vec<bool>,
    head_masks: Vec<bool>,
}

fn experience(policy: &Policy, masks: &[bool], batch: usize, rng: &mut Rng) -> Experience {
    let obs: Vec<f32> = (0..batch * policy.obs_dim)
        .map(|_| rng.normal() as f32)
        .collect();
    let act = policy.act(&obs, masks, Some(rng)).unwrap();
    let noisy = |x: &[f32], scale: f64, rng: &mut Rng| -> Vec<f32> {
        x.iter()
            .map(|&v| v + (scale * rng.normal()) as f32)
            .collect()
    };
    Experience {
        old_logp: noisy(&act.logp, 0.3, rng),
        adv: (0..batch).map(|_| rng.normal() as f32).collect(),
        returns: noisy(&act.values, 1.0, rng),
        old_values: noisy(&act.values, 0.3, rng),
        obs,
        actions: act.actions,
        active: act.active,
        head_masks: act.head_masks,
    }
}

fn check(policy: &Policy, masks: &[bool], what: &str) {
    let mut rng = Rng::new(3);
    let batch = 64;
    let e = experience(policy, masks, batch, &mut rng);
    let mb = Minibatch {
        obs: &e.obs,
        actions: &e.actions,
        old_logp: &e.old_logp,
        adv: &e.adv,
        returns: &e.returns,
        old_values: &e.old_values,
        active: &e.active,
        head_masks: &e.head_masks,
    };
    for kind in LossKind::ALL {
        for (value_clip, dual_clip) in [(Some(0.2), None), (None, Some(3.0))] {
            let loss = LossConfig {
                w: 0.3,
                dual_clip,
                ..LossConfig::new(kind)
            };
            let coef = Coefficients {
                ent_coef: 0.01,
                vf_coef: 0.5,
                value_clip,
            };
            let case = format!("{what} {kind:?} value_clip {value_clip:?} dual_clip {dual_clip:?}");
            let ours = minibatch_objective(policy, &loss, coef, &mb).unwrap();
            let expected = gradients(policy, textbook_loss(policy, &loss, coef, &mb));
            let got = gradients(policy, ours.objective);
            let mut largest = 0f32;
            for ((name, want), (_, have)) in expected.iter().zip(&got) {
                for (i, (w, h)) in want.iter().zip(have).enumerate() {
                    largest = largest.max(w.abs());
                    assert!(
                        (w - h).abs() <= 1e-5 + 1e-4 * w.abs(),
                        "{case}: d loss / d {name}[{i}]: objective {h} vs textbook {w}"
                    );
                }
            }
            assert!(largest > 1e-3, "{case}: the gradients are all about zero");
            assert!(ours.stats.clip_frac > 0.0, "{case}: nothing was clipped");
        }
    }
}

#[test]
fn the_objective_has_the_textbook_gradient() {
    let network = NetworkConfig::default();
    let gaussian = Policy::new(7, ActionSpace::Continuous { dim: 3 }, &network, 5);
    check(&gaussian, &[], "gaussian");

    let path = format!(
        "{}/../../configs/code-lock.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let cfg =
        Config::from_toml_with_overrides(&std::fs::read_to_string(path).unwrap(), &[]).unwrap();
    let (obs_dim, space) = cfg.spaces().unwrap();
    let ActionSpace::Discrete(discrete) = &space else {
        panic!("code-lock has discrete actions");
    };
    let batch = 64;
    // Random masks with at least one legal entry in every head and entity.
    let mut rng = Rng::new(11);
    let masks: Vec<bool> = (0..batch * discrete.mask_len())
        .map(|i| i % 5 == 0 || rng.uniform() < 0.6)
        .collect();
    let categorical = Policy::new(obs_dim, space, &network, 5);
    check(&categorical, &masks, "categorical");
}
