//! What the core's test files share: presets with overrides and the act/step/observe loop.
#![allow(dead_code)] // each test file uses its own part

use jointppo::envs::VecEnv;
use jointppo::{Agent, Config};

/// `configs/{name}.toml` with `key=value` overrides.
pub fn config(name: &str, extra: &[&str]) -> Config {
    let path = format!("{}/../../configs/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(path).unwrap();
    let overrides: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    Config::from_toml_with_overrides(&text, &overrides).unwrap()
}

/// One step of the act/step/observe loop; returns whether it ran a PPO update.
pub fn step(agent: &mut Agent, envs: &mut VecEnv, obs: &mut Vec<f32>) -> bool {
    let out = agent.act(obs, &envs.masks()).unwrap();
    let step = envs.step(&out.actions);
    let updated = agent
        .observe(
            &step.rewards,
            &step.terminated,
            &step.truncated,
            &step.obs,
            Some(&step.final_obs),
        )
        .unwrap();
    *obs = step.obs;
    updated
}

/// Runs `steps` steps of the act/step/observe loop.
pub fn run(agent: &mut Agent, envs: &mut VecEnv, obs: &mut Vec<f32>, steps: usize) {
    for _ in 0..steps {
        step(agent, envs, obs);
    }
}
