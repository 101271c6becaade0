//! A whole PPO update through the plain-Rust backward against the same update through libtorch
//! (`JOINTPPO_BACKWARD=libtorch`): from the same rollout, the same parameters after it.

mod common;

use common::{config, run};
use jointppo::envs::VecEnv;
use jointppo::torch::policy::BACKWARD_VAR;
use jointppo::torch::tensors::to_vec;
use jointppo::Agent;

/// Whether the policy backpropagated in plain Rust, and its parameters after the first update.
fn after_first_update(libtorch: bool, extra: &[&str]) -> (bool, Vec<f32>) {
    // This file's only test sets the variable, so no other test sees it.
    if libtorch {
        std::env::set_var(BACKWARD_VAR, "libtorch");
    } else {
        std::env::remove_var(BACKWARD_VAR);
    }
    let cfg = config("smoke", extra);
    let mut envs = VecEnv::from_config(cfg.env.as_ref().unwrap(), cfg.num_envs, cfg.seed).unwrap();
    let mut agent = Agent::new(cfg).unwrap();
    let mut obs = envs.reset();
    let steps = agent.config().num_steps;
    run(&mut agent, &mut envs, &mut obs, steps);
    assert_eq!(agent.stats().updates, 1);
    let policy = agent.policy();
    let params = policy
        .named_parameters()
        .iter()
        .flat_map(|(_, t)| to_vec(t))
        .collect();
    (policy.plain_backward().is_some(), params)
}

#[test]
fn an_update_gives_the_same_parameters_on_both_paths() {
    let relu = [
        "network.kind=\"mlp\"",
        "network.hidden=[32, 17, 9]",
        "network.activation=\"relu\"",
    ];
    for extra in [&[][..], &relu[..]] {
        let (plain, ours) = after_first_update(false, extra);
        let (libtorch, reference) = after_first_update(true, extra);
        assert!(plain && !libtorch, "{extra:?}: the variable picks the path");
        let largest = ours
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        assert!(
            largest <= 1e-5,
            "{extra:?}: parameters differ by up to {largest}"
        );
    }
}
