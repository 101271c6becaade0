//! The plain-Rust acting path against the libtorch forward it stands in for: actor outputs,
//! values and log-probabilities within 1e-5, after training changed the weights and after a
//! checkpoint was loaded (so a stale copy would show).

mod common;

use common::{config, run};
use jointppo::envs::VecEnv;
use jointppo::torch::distributions::{categorical_log_prob, gaussian_log_prob};
use jointppo::torch::tensors::{bool_2d, tensor_2d, to_vec};
use jointppo::torch::TorchPolicy;
use jointppo::{ActionSpace, Agent, Config};
use tch::{Kind, Tensor};

fn assert_close(what: &str, a: &[f32], b: &[f32]) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let tol = 1e-5 * x.abs().max(y.abs()).max(1.0);
        assert!((x - y).abs() <= tol, "{what}[{i}]: plain {x} vs tch {y}");
    }
}

/// Trains for a few updates so the weights are no longer the initial ones; returns the agent
/// and some observations it met.
fn trained(cfg: Config) -> (Agent, Vec<f32>, Vec<bool>) {
    let mut envs = VecEnv::from_config(cfg.env.as_ref().unwrap(), cfg.num_envs, cfg.seed).unwrap();
    let mut agent = Agent::new(cfg).unwrap();
    let mut obs = envs.reset();
    let steps = agent.config().num_steps * 3 + 1;
    run(&mut agent, &mut envs, &mut obs, steps);
    assert!(agent.stats().updates >= 3);
    let masks = envs.masks();
    (agent, obs, masks)
}

/// Acting through the plain copy gives what the tch forward and distributions give.
fn check_policy(policy: &TorchPolicy, obs: &[f32], masks: &[bool], what: &str) {
    let (plain_out, plain_values) = policy.forward(obs);
    let (tch_out, tch_values) = policy.forward_tch(obs);
    assert_close(&format!("{what} outputs"), &plain_out, &tch_out);
    assert_close(&format!("{what} values"), &plain_values, &tch_values);
    assert_close(
        &format!("{what} values()"),
        &policy.values(obs),
        &tch_values,
    );

    let mut rng = jointppo_policy::rng::Rng::new(7);
    let act = policy.act(obs, masks, Some(&mut rng)).unwrap();
    let k = policy.space.n_sub();
    let out_t = tensor_2d(&tch_out, policy.space.n_outputs());
    let logp = match &policy.space {
        ActionSpace::Continuous { .. } => gaussian_log_prob(
            &out_t,
            policy.net.log_std.as_ref().unwrap(),
            &tensor_2d(&act.actions, k),
        ),
        ActionSpace::Discrete(space) => {
            let actions: Vec<i64> = act.actions.iter().map(|&a| a as i64).collect();
            categorical_log_prob(
                space,
                &out_t,
                &bool_2d(&act.head_masks, space.n_logits()),
                &Tensor::from_slice(&actions).view([-1, k as i64]),
                &bool_2d(&act.active, k).to_kind(Kind::Float),
            )
        }
    };
    assert_close(&format!("{what} log-probs"), &act.logp, &to_vec(&logp));
}

#[test]
fn plain_acting_matches_tch_after_training_and_loading() {
    let cases = [
        ("smoke", vec!["num_envs=8", "num_steps=64"]),
        (
            "smoke",
            vec![
                "num_envs=3",
                "num_steps=64",
                "network.kind=\"mlp\"",
                "network.hidden=[32, 17, 9]",
                "network.activation=\"relu\"",
            ],
        ),
        // Wider than the one-row forward's 64-output spans, with outputs left over.
        (
            "smoke",
            vec![
                "num_envs=3",
                "num_steps=64",
                "network.kind=\"mlp\"",
                "network.hidden=[130, 64]",
            ],
        ),
        ("code-lock", vec!["num_envs=8", "num_steps=64"]),
    ];
    for (env, extra) in cases {
        let what = format!("{env} {extra:?}");
        let (agent, obs, masks) = trained(config(env, &extra));
        let normalised = match agent.obs_normalizer() {
            Some(norm) => {
                let mut o = obs.clone();
                norm.apply(&mut o);
                o
            }
            None => obs.clone(),
        };
        check_policy(agent.policy(), &normalised, &masks, &what);

        let path = std::env::temp_dir().join(format!(
            "jointppo-plain-{}-{env}-{}.safetensors",
            std::process::id(),
            extra.len()
        ));
        agent.save(&path).unwrap();
        let loaded = Agent::load(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        check_policy(
            loaded.policy(),
            &normalised,
            &masks,
            &format!("{what} loaded"),
        );
        assert_eq!(
            loaded.act_greedy(&obs, &masks).unwrap(),
            agent.act_greedy(&obs, &masks).unwrap(),
            "{what}: greedy acting after loading"
        );
    }
}

/// The vectorised `tanh` acting and training use, against f64's over a dense grid.
#[test]
fn plain_tanh_is_within_5e_7() {
    let mut x: Vec<f32> = (-240_000..=240_000).map(|i| i as f32 * 5e-5).collect();
    x.extend([
        1e-30,
        -3e-4,
        4e-4,
        20.0,
        -1e4,
        f32::INFINITY,
        f32::NEG_INFINITY,
    ]);
    let mut y = x.clone();
    jointppo_policy::plain_mlp::tanh_in_place(&mut y);
    for (&x, &y) in x.iter().zip(&y) {
        let err = (y as f64 - (x as f64).tanh()).abs();
        assert!(err <= 5e-7, "tanh({x}) = {y}, off by {err}");
    }
    let mut nan = [f32::NAN];
    jointppo_policy::plain_mlp::tanh_in_place(&mut nan);
    assert!(nan[0].is_nan());
}
