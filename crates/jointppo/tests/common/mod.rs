//! What the core's test files share: presets with overrides and the act/step/observe loop.
#![allow(dead_code)] // each test file uses its own part

use std::collections::HashMap;
use std::path::Path;

use jointppo::envs::VecEnv;
use jointppo::{Agent, Config};
use jointppo_policy::container::{self, Array, Checkpoint};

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

/// A checkpoint taken apart to be edited: its metadata (less what the writer sets: format,
/// version, checksum) and its arrays, f32 and byte ones, in name order.
pub struct Parts {
    pub metadata: HashMap<String, String>,
    pub f32s: Vec<(String, Vec<usize>, Vec<f32>)>,
    pub bools: Vec<(String, Vec<usize>, Vec<bool>)>,
}

impl Parts {
    pub fn of(ckpt: &Checkpoint) -> Self {
        let mut metadata = ckpt.metadata.clone();
        for key in [
            container::FORMAT_KEY,
            container::VERSION_KEY,
            container::CHECKSUM_KEY,
        ] {
            metadata.remove(key);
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
                    a.to_bool(&ckpt.path, name).unwrap(),
                ));
            } else {
                f32s.push((
                    name.clone(),
                    a.shape.clone(),
                    a.to_f32(&ckpt.path, name).unwrap(),
                ));
            }
        }
        Parts {
            metadata,
            f32s,
            bools,
        }
    }

    /// Writes them as a checkpoint at `out`, with a checksum that matches (so that what meets
    /// an edit is the loader's validation, not the integrity check).
    pub fn write(&self, out: &Path) {
        self.write_as(out, container::FORMAT);
    }

    /// [`Parts::write`] as a file of `format` (a policy file's, say).
    pub fn write_as(&self, out: &Path, format: &str) {
        let mut arrays = container::f32_arrays(&self.f32s);
        for (name, shape, data) in &self.bools {
            let array = Array::Bool {
                shape: shape.clone(),
                data,
            };
            arrays.push((name.clone(), array));
        }
        let bytes = container::to_bytes(out, format, arrays, self.metadata.clone()).unwrap();
        std::fs::write(out, bytes).unwrap();
    }
}
