//! Environments: the [`Env`] interface of one environment, a lockstep [`VecEnv`] with
//! auto-reset, the [`EnvBatch`] interface that every loop drives (the CLI's, the asynchronous
//! samplers', evaluation's), and two pure-Rust compound-action tasks whose sub-actions are correlated, so
//! that the joint-action losses behave differently on them (used by the tests and the smoke run).

mod code_lock;
mod coupled_reach;

pub use code_lock::CodeLock;
pub use coupled_reach::CoupledReach;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use jointppo_policy::rng::Rng;
use jointppo_policy::space::ActionSpace;

/// What one environment step returns.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// The observation after the step.
    pub obs: Vec<f32>,
    /// The step's reward.
    pub reward: f32,
    /// The episode reached a terminal state (no future reward).
    pub terminated: bool,
    /// The episode was cut by its time limit (the future still has value).
    pub truncated: bool,
}

/// A single environment with its own random stream.
pub trait Env: Send {
    /// Length of one observation.
    fn obs_dim(&self) -> usize;
    /// The action space the environment takes.
    fn action_space(&self) -> ActionSpace;
    /// Starts an episode and returns its first observation.
    fn reset(&mut self) -> Vec<f32>;
    /// Applies one compound action (`n_sub` values; discrete choices as whole numbers).
    fn step(&mut self, action: &[f32]) -> Step;
    /// The masks of the current state (empty for continuous actions).
    fn masks(&self) -> Vec<bool>;
    /// The whole state, for checkpoints.
    fn state(&self) -> serde_json::Value;
    /// Restores a state saved by [`Env::state`].
    fn restore(&mut self, state: &serde_json::Value) -> Result<()>;
}

/// The `[env]` table of a config: an environment id and its options (the table's other keys).
/// The core builds its built-in environments from it ([`EnvConfig::builtin`]); a front end
/// builds its own (the CLI: MuJoCo) and gives the agent their spaces as `obs_dim` and `action`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnvConfig {
    /// The environment id (a built-in one, or a front end's such as `Hopper-v4`).
    pub id: String,
    /// The table's other keys: the environment's options.
    #[serde(flatten)]
    pub options: serde_json::Map<String, serde_json::Value>,
}

/// Ids of the built-in environments.
pub const BUILTIN_IDS: [&str; 2] = ["coupled-reach", "code-lock"];

/// The largest size of a built-in environment's dimensions.
pub const MAX_SIZE: usize = 1 << 16;

impl EnvConfig {
    /// The built-in environment this names (None for another id); bad options are reported
    /// with their key path (`env.dim`).
    pub fn builtin(&self) -> Result<Option<Builtin>> {
        if !BUILTIN_IDS.contains(&self.id.as_str()) {
            return Ok(None);
        }
        let mut table = self.options.clone();
        table.insert("id".into(), self.id.clone().into());
        serde_path_to_error::deserialize(serde_json::Value::Object(table))
            .map(Some)
            .map_err(|e| {
                let path = match e.path().to_string() {
                    p if p == "." => "env".to_string(),
                    p => format!("env.{p}"),
                };
                Error::config(path, e.into_inner().to_string())
            })
    }
}

/// The built-in environments and their options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "id", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Builtin {
    /// Continuous: reach a target through a fixed coupling of the action dimensions.
    CoupledReach {
        /// Action dimensions (`K`).
        #[serde(default = "d_dim")]
        dim: usize,
        /// Steps after which an episode is truncated.
        #[serde(default = "d_len")]
        max_episode_steps: usize,
    },
    /// Discrete, masked, autoregressive: pick an entity, an operation legal for it, and an
    /// argument that only matters for one operation.
    CodeLock {
        /// Entity slots per observation (`E`).
        #[serde(default = "d_entities")]
        entities: usize,
        /// Choices of the argument head (`A`).
        #[serde(default = "d_args")]
        args: usize,
        /// Steps after which an episode is truncated.
        #[serde(default = "d_len")]
        max_episode_steps: usize,
    },
}

fn d_dim() -> usize {
    4
}
fn d_len() -> usize {
    16
}
fn d_entities() -> usize {
    4
}
fn d_args() -> usize {
    4
}

impl Builtin {
    /// Builds one environment whose random stream is fixed by `seed`.
    pub fn make(&self, seed: u64) -> Box<dyn Env> {
        match *self {
            Builtin::CoupledReach {
                dim,
                max_episode_steps,
            } => Box::new(CoupledReach::new(dim, max_episode_steps, seed)),
            Builtin::CodeLock {
                entities,
                args,
                max_episode_steps,
            } => Box::new(CodeLock::new(entities, args, max_episode_steps, seed)),
        }
    }

    /// Observation size and action space.
    pub fn spaces(&self) -> (usize, ActionSpace) {
        let env = self.make(0);
        (env.obs_dim(), env.action_space())
    }

    /// Checks the sizes before anything is built from them: at least 1, and `dim`, `entities`
    /// and `args` at most [`MAX_SIZE`] (the spaces are products of them).
    pub fn validate(&self, path: &str) -> Result<()> {
        let in_range = |key: &str, v: usize, max: usize| {
            if (1..=max).contains(&v) {
                Ok(())
            } else {
                Err(Error::config(
                    format!("{path}.{key}"),
                    format!("{v} is not in [1, {max}]"),
                ))
            }
        };
        match *self {
            Builtin::CoupledReach {
                dim,
                max_episode_steps,
            } => {
                in_range("dim", dim, MAX_SIZE)?;
                in_range("max_episode_steps", max_episode_steps, usize::MAX)
            }
            Builtin::CodeLock {
                entities,
                args,
                max_episode_steps,
            } => {
                in_range("entities", entities, MAX_SIZE)?;
                in_range("args", args, MAX_SIZE)?;
                in_range("max_episode_steps", max_episode_steps, usize::MAX)
            }
        }
    }
}

/// Environments stepped in lockstep with auto-reset: the built-in [`VecEnv`], or a front
/// end's (MuJoCo, Java). Samplers, evaluation and the CLI's loop drive them through this.
pub trait EnvBatch: Send {
    /// Number of environments.
    fn len(&self) -> usize;
    /// True when there are no environments.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Starts an episode in every environment; `[len, obs_dim]`.
    fn reset(&mut self) -> Vec<f32>;
    /// The masks of every environment's current state, row-major (empty for continuous actions).
    fn masks(&self) -> Vec<bool>;
    /// One step of every environment; fails on actions the environments cannot take.
    fn step(&mut self, actions: &[f32]) -> Result<VecStep>;
}

impl EnvBatch for VecEnv {
    fn len(&self) -> usize {
        VecEnv::len(self)
    }
    fn reset(&mut self) -> Vec<f32> {
        VecEnv::reset(self)
    }
    fn masks(&self) -> Vec<bool> {
        VecEnv::masks(self)
    }
    fn step(&mut self, actions: &[f32]) -> Result<VecStep> {
        Ok(VecEnv::step(self, actions))
    }
}

/// `N` environments stepped in lockstep; an ended episode is reset at once.
pub struct VecEnv {
    envs: Vec<Box<dyn Env>>,
    obs_dim: usize,
    n_sub: usize,
}

/// What a [`VecEnv`] step returns, row-major over the environments.
#[derive(Clone, Debug, Default)]
pub struct VecStep {
    /// Next observations (of the new episode where one ended).
    pub obs: Vec<f32>,
    /// `[N]` rewards.
    pub rewards: Vec<f32>,
    /// `[N]`: the episode reached a terminal state.
    pub terminated: Vec<bool>,
    /// `[N]`: the time limit cut the episode.
    pub truncated: Vec<bool>,
    /// The last observation of each ended episode (the row is zeros where none ended).
    pub final_obs: Vec<f32>,
}

impl VecEnv {
    /// `n` built-in environments of `cfg`, seeded from `seed` with one stream each.
    pub fn from_config(cfg: &EnvConfig, n: usize, seed: u64) -> Result<Self> {
        let builtin = cfg.builtin()?.ok_or_else(|| {
            Error::config(
                "env.id",
                format!(
                    "`{}` is not a built-in environment ({})",
                    cfg.id,
                    BUILTIN_IDS.join(", ")
                ),
            )
        })?;
        Ok(Self::new(&builtin, n, seed))
    }

    /// `n` environments of `builtin`, seeded from `seed` with one stream each.
    pub fn new(cfg: &Builtin, n: usize, seed: u64) -> Self {
        let mut rng = Rng::new(seed);
        let envs: Vec<Box<dyn Env>> = (0..n)
            .map(|i| cfg.make(rng.fork(i as u64).next_u64()))
            .collect();
        let obs_dim = envs[0].obs_dim();
        let n_sub = envs[0].action_space().n_sub();
        VecEnv {
            envs,
            obs_dim,
            n_sub,
        }
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// True when there are no environments.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Starts an episode in every environment; `[n, obs_dim]`.
    pub fn reset(&mut self) -> Vec<f32> {
        self.envs.iter_mut().flat_map(|e| e.reset()).collect()
    }

    /// The masks of every environment's current state, row-major (empty for continuous actions).
    pub fn masks(&self) -> Vec<bool> {
        self.envs.iter().flat_map(|e| e.masks()).collect()
    }

    /// Steps every environment with its row of `actions` (`[n, n_sub]`), resetting ended ones.
    pub fn step(&mut self, actions: &[f32]) -> VecStep {
        let mut out = VecStep {
            final_obs: vec![0.0; self.envs.len() * self.obs_dim],
            ..Default::default()
        };
        for (i, env) in self.envs.iter_mut().enumerate() {
            let step = env.step(&actions[i * self.n_sub..(i + 1) * self.n_sub]);
            if step.terminated || step.truncated {
                out.final_obs[i * self.obs_dim..(i + 1) * self.obs_dim].copy_from_slice(&step.obs);
                out.obs.extend(env.reset());
            } else {
                out.obs.extend(step.obs);
            }
            out.rewards.push(step.reward);
            out.terminated.push(step.terminated);
            out.truncated.push(step.truncated);
        }
        out
    }

    /// The states of all environments, for checkpoints.
    pub fn state(&self) -> serde_json::Value {
        serde_json::Value::Array(self.envs.iter().map(|e| e.state()).collect())
    }

    /// Restores the states saved by [`VecEnv::state`].
    pub fn restore(&mut self, state: &serde_json::Value) -> Result<()> {
        let states = state
            .as_array()
            .filter(|s| s.len() == self.envs.len())
            .ok_or_else(|| {
                Error::arg(
                    "env state",
                    format!("expected an array of {} states", self.envs.len()),
                )
            })?;
        for (env, s) in self.envs.iter_mut().zip(states) {
            env.restore(s)?;
        }
        Ok(())
    }
}

/// Shared by the built-in environments: (de)serialise a state struct.
fn to_state<T: Serialize>(state: &T) -> serde_json::Value {
    serde_json::to_value(state).unwrap_or(serde_json::Value::Null)
}

fn from_state<T: for<'de> Deserialize<'de>>(value: &serde_json::Value) -> Result<T> {
    T::deserialize(value).map_err(|e| Error::arg("env state", e.to_string()))
}
