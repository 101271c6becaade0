//! The minibatch gradients the learner steps with against the textbook PPO loss
//! (`loss::tensor::policy_loss - ent_coef * entropy + vf_coef * value loss`, all through
//! autograd): the same parameter gradients for every loss kind, with and without value
//! clipping and the dual clip, for Gaussian and masked multi-categorical policies through
//! libtorch, and for Gaussian tanh and relu MLPs through the plain-Rust backward.

use jointppo::loss::tensor::{policy_loss, LossTensors};
use jointppo::mlp_grad::Tape;
use jointppo::objective::{minibatch_objective, plain_gradient, Coefficients, Minibatch};
use jointppo::torch::tensors::{bool_2d, tensor_2d, to_vec};
use jointppo::torch::TorchPolicy;
use jointppo::{ActionSpace, Config, LossConfig, LossKind};
use jointppo_policy::network::{Activation, NetworkConfig};
use jointppo_policy::rng::Rng;
use tch::{Kind, Tensor};

/// The loss of DESIGN.md, written out with tensors.
fn textbook_loss(
    policy: &TorchPolicy,
    loss: &LossConfig,
    coef: Coefficients,
    mb: &Minibatch,
) -> Tensor {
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

fn gradients(policy: &TorchPolicy, objective: Tensor) -> Vec<(String, Vec<f32>)> {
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
        .map(|(name, p)| (name.clone(), to_vec(&p.grad())))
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

fn experience(policy: &TorchPolicy, masks: &[bool], batch: usize, rng: &mut Rng) -> Experience {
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

/// Checks every loss kind; returns how many cases the plain-Rust backward was checked in.
fn check(policy: &TorchPolicy, masks: &[bool], what: &str) -> usize {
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
    let mut plain_cases = 0;
    // One tape for every case, as the learner keeps one for every minibatch.
    let mut tape = Tape::default();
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
            let expected = gradients(policy, textbook_loss(policy, &loss, coef, &mb));
            let ours = minibatch_objective(policy, &loss, coef, &mb).unwrap();
            let clip_frac = ours.terms.stats.clip_frac;
            assert!(clip_frac > 0.0, "{case}: nothing was clipped");
            assert_close(
                &case,
                "libtorch",
                &expected,
                &gradients(policy, ours.objective),
            );
            if let Some(layout) = policy.plain_backward() {
                let params: Vec<f32> = policy
                    .named_parameters()
                    .iter()
                    .flat_map(|(_, p)| to_vec(p))
                    .collect();
                let mut grad = vec![f32::NAN; params.len()];
                let terms = plain_gradient(layout, &params, &loss, coef, &mb, &mut tape, &mut grad)
                    .unwrap();
                assert_eq!(
                    terms.stats.clip_frac, clip_frac,
                    "{case}: plain clip fraction"
                );
                let mut plain = Vec::new();
                for (name, want) in &expected {
                    let rest = grad.split_off(want.len());
                    plain.push((name.clone(), std::mem::replace(&mut grad, rest)));
                }
                assert_close(&case, "plain", &expected, &plain);
                plain_cases += 1;
            }
        }
    }
    plain_cases
}

/// Gradients within 1e-5 (plus 1e-4 relative) of the textbook's, and not all about zero.
fn assert_close(
    case: &str,
    path: &str,
    expected: &[(String, Vec<f32>)],
    got: &[(String, Vec<f32>)],
) {
    let mut largest = 0f32;
    assert_eq!(expected.len(), got.len(), "{case}: {path}: parameters");
    for ((name, want), (_, have)) in expected.iter().zip(got) {
        assert_eq!(want.len(), have.len(), "{case}: {path}: {name}");
        for (i, (w, h)) in want.iter().zip(have).enumerate() {
            largest = largest.max(w.abs());
            assert!(
                (w - h).abs() <= 1e-5 + 1e-4 * w.abs(),
                "{case}: d loss / d {name}[{i}]: {path} {h} vs textbook {w}"
            );
        }
    }
    assert!(largest > 1e-3, "{case}: the gradients are all about zero");
}

#[test]
fn the_objective_has_the_textbook_gradient() {
    let tanh = NetworkConfig::default();
    let relu = NetworkConfig::Mlp {
        hidden: vec![32, 17, 9],
        activation: Activation::Relu,
    };
    for (network, what) in [
        (&tanh, "gaussian tanh 64-64"),
        (&relu, "gaussian relu 32-17-9"),
    ] {
        let gaussian = TorchPolicy::new(7, ActionSpace::Continuous { dim: 3 }, network, 5);
        assert_eq!(
            check(&gaussian, &[], what),
            8,
            "{what}: the plain backward covers it"
        );
    }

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
    let categorical = TorchPolicy::new(obs_dim, space, &tanh, 5);
    check(&categorical, &masks, "categorical");
}
