//! The environments the CLI trains on: the core's built-in ones, or the MuJoCo ones of
//! `jointppo-mujoco`, chosen by the config's `env.id`.

use anyhow::{bail, Context, Result};
use jointppo::envs::{EnvBatch, EnvConfig, VecEnv, VecStep, BUILTIN_IDS};
use jointppo::Config;
use jointppo_mujoco::{EnvSpec, Options};

pub enum Envs {
    Builtin(VecEnv),
    Mujoco(jointppo_mujoco::VecEnv),
}

/// The config's `[env]` table, or an error saying the CLI needs one.
pub fn env_config(cfg: &Config) -> Result<&EnvConfig> {
    cfg.env.as_ref().with_context(|| {
        format!(
            "the config has no [env] table: the CLI trains on a built-in environment ({}) or a MuJoCo one ({})",
            BUILTIN_IDS.join(", "),
            jointppo_mujoco::ENV_IDS.join(", ")
        )
    })
}

/// The MuJoCo environment `env` names, if it names one; its options come from the table's
/// other keys, with Gymnasium's names.
fn mujoco_spec(env: &EnvConfig) -> Result<Option<EnvSpec>> {
    if !jointppo_mujoco::ENV_IDS.contains(&env.id.as_str()) {
        return Ok(None);
    }
    let options: Options = serde_json::from_value(serde_json::Value::Object(env.options.clone()))
        .with_context(|| {
        format!("options of env `{}` (the keys of [env] besides id)", env.id)
    })?;
    Ok(Some(EnvSpec::new(&env.id, &options)?))
}

/// Fills in `obs_dim` and `action` for a MuJoCo environment (the core knows only the built-in
/// ones), then validates the whole config.
pub fn resolve(mut cfg: Config) -> Result<Config> {
    if let Some(env) = &cfg.env {
        known(env)?;
    }
    if let Some(spec) = cfg.env.as_ref().map(mujoco_spec).transpose()?.flatten() {
        let (obs_dim, action) = (spec.obs_dim(), spec.action_space());
        if cfg.obs_dim.is_some_and(|d| d != obs_dim)
            || cfg.action.as_ref().is_some_and(|a| *a != action)
        {
            bail!(
                "obs_dim/action contradict env `{}` ({obs_dim} observations, {} actions)",
                spec.id(),
                action.n_sub()
            );
        }
        cfg.obs_dim = Some(obs_dim);
        cfg.action = Some(action);
    }
    cfg.validate()?;
    Ok(cfg)
}

/// The environment variable that sets how many threads step a MuJoCo vectorised environment.
pub const THREADS_VAR: &str = "JOINTPPO_ENV_THREADS";

/// Threads per MuJoCo vectorised environment: `JOINTPPO_ENV_THREADS`, else 1, since samplers
/// each make their own and already run one thread each.
fn env_threads() -> Result<usize> {
    match std::env::var(THREADS_VAR) {
        Ok(v) => {
            v.parse().ok().filter(|&n| n >= 1).with_context(|| {
                format!("{THREADS_VAR}={v}: expected a whole number of at least 1")
            })
        }
        Err(_) => Ok(1),
    }
}

/// `n` environments of the config's `env`, seeded from `seed`.
pub fn make(cfg: &Config, n: usize, seed: u64) -> Result<Envs> {
    let env = env_config(cfg)?;
    if let Some(spec) = mujoco_spec(env)? {
        return Ok(Envs::Mujoco(jointppo_mujoco::VecEnv::from_spec(
            &spec,
            n,
            seed,
            env_threads()?,
        )?));
    }
    known(env)?;
    Ok(Envs::Builtin(VecEnv::from_config(env, n, seed)?))
}

fn known(env: &EnvConfig) -> Result<()> {
    if !BUILTIN_IDS.contains(&env.id.as_str())
        && !jointppo_mujoco::ENV_IDS.contains(&env.id.as_str())
    {
        // An id Gymnasium registers but refuses here (Pusher-v4) says why.
        if let Err(refused @ jointppo_mujoco::Error::Refused { .. }) =
            EnvSpec::new(&env.id, &Options::default())
        {
            return Err(refused.into());
        }
        bail!(
            "unknown env `{}`: built in are {}; MuJoCo ones are {}",
            env.id,
            BUILTIN_IDS.join(", "),
            jointppo_mujoco::ENV_IDS.join(", ")
        );
    }
    Ok(())
}

impl Envs {
    pub fn state(&self) -> serde_json::Value {
        match self {
            Envs::Builtin(e) => e.state(),
            Envs::Mujoco(e) => e.state(),
        }
    }

    pub fn restore(&mut self, state: &serde_json::Value) -> Result<()> {
        match self {
            Envs::Builtin(e) => e.restore(state)?,
            Envs::Mujoco(e) => e.restore(state)?,
        }
        Ok(())
    }
}

impl EnvBatch for Envs {
    fn len(&self) -> usize {
        match self {
            Envs::Builtin(e) => e.len(),
            Envs::Mujoco(e) => e.len(),
        }
    }

    fn reset(&mut self) -> Vec<f32> {
        match self {
            Envs::Builtin(e) => e.reset(),
            Envs::Mujoco(e) => e.reset(),
        }
    }

    fn masks(&self) -> Vec<bool> {
        match self {
            Envs::Builtin(e) => e.masks(),
            Envs::Mujoco(e) => e.masks(),
        }
    }

    fn step(&mut self, actions: &[f32]) -> jointppo::Result<VecStep> {
        match self {
            Envs::Builtin(e) => Ok(e.step(actions)),
            Envs::Mujoco(e) => e
                .step(actions)
                .map_err(|e| jointppo::Error::arg("actions", e.to_string())),
        }
    }
}
