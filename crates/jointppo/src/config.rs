//! Configuration: one TOML document with every hyperparameter, named as CleanRL and the paper
//! name them. Parsing reports the key path of a bad value; [`Config::validate`] checks ranges.

use jointppo_policy::memory;
use serde::{Deserialize, Serialize};

use crate::envs::{EnvConfig, BUILTIN_IDS};
use crate::error::{Error, Result};
use crate::limits::{self, MemoryEstimate};
use crate::loss::{LossConfig, LossField, LossKind, Reduction};
use jointppo_policy::network::NetworkConfig;
use jointppo_policy::space::ActionSpace;

/// A whole agent (and, for the CLI, the environment it trains on).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Fixes network initialisation, action sampling, minibatch order and the environments.
    #[serde(default = "d_seed")]
    pub seed: u64,
    /// Total environment steps of the run (sets the learning-rate schedule).
    pub total_timesteps: u64,
    /// Minutes of training wall time the run may take (see `budget`): it ends at the first
    /// update after them, or at `total_timesteps` if that comes first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub minutes: Option<f64>,
    /// Environments acting in lockstep (N).
    pub num_envs: usize,
    /// Steps per environment per rollout (T).
    pub num_steps: usize,
    /// Threads libtorch may use (intra-op); 0 leaves libtorch's default. At most four per core.
    #[serde(default = "d_threads")]
    pub torch_threads: usize,
    /// The most memory an agent of this config may need, estimated before anything is
    /// allocated (rollout, networks, minibatches); 0 = half of the machine's physical memory.
    #[serde(default)]
    pub memory_limit_mb: u64,
    /// Observation size; taken from `env` when that is given.
    #[serde(default)]
    pub obs_dim: Option<usize>,
    /// Action space; taken from `env` when that is given.
    #[serde(default)]
    pub action: Option<ActionSpace>,
    /// The built-in environment to train on (CLI only).
    #[serde(default)]
    pub env: Option<EnvConfig>,
    /// PPO's hyperparameters (`[ppo]`).
    #[serde(default)]
    pub ppo: PpoConfig,
    /// The joint-action loss (`[loss]`).
    #[serde(default)]
    pub loss: LossSection,
    /// The network architecture (`[network]`).
    #[serde(default)]
    pub network: NetworkConfig,
    /// Asynchronous PPO: samplers, segments, policy lag.
    #[serde(default, rename = "async")]
    pub asynchronous: AsyncConfig,
}

/// More passes over one rollout than this are a mistake (CleanRL's settings use 4 to 10), and
/// would make an update that never ends.
pub const MAX_UPDATE_EPOCHS: usize = 1000;

fn d_seed() -> u64 {
    1
}
fn d_threads() -> usize {
    1
}

/// PPO's hyperparameters, under CleanRL's names and with the defaults of its
/// `ppo_continuous_action.py` (each field's default follows its description).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Adam's step size at the first update (3e-4).
    pub learning_rate: f64,
    /// Anneal the learning rate linearly to 0 over the run's updates (true).
    pub anneal_lr: bool,
    /// Discount factor, in (0, 1] (0.99).
    pub gamma: f32,
    /// GAE's lambda, in [0, 1] (0.95).
    pub gae_lambda: f32,
    /// Minibatches each epoch splits the rollout into (32).
    pub num_minibatches: usize,
    /// Passes over the rollout per update (10).
    pub update_epochs: usize,
    /// Normalise advantages per minibatch to mean 0, standard deviation 1 (true).
    pub norm_adv: bool,
    /// Clip the value loss around the old values with the policy's clip range (true).
    pub clip_vloss: bool,
    /// Weight of the entropy bonus (0.0).
    pub ent_coef: f64,
    /// Weight of the value loss (0.5).
    pub vf_coef: f64,
    /// Clip the global gradient norm to this; 0 = no clipping (0.5).
    pub max_grad_norm: f64,
    /// Stop an update's epochs early once approx-KL exceeds this; 0 = never (0.0).
    pub target_kl: f64,
    /// Normalise observations by running mean and variance, as Gymnasium's
    /// `NormalizeObservation` (true).
    pub norm_obs: bool,
    /// Clip normalised observations to `±obs_clip` (10.0).
    pub obs_clip: f64,
    /// Scale rewards by the running standard deviation of the discounted return, as
    /// Gymnasium's `NormalizeReward` (true).
    pub norm_reward: bool,
    /// Clip scaled rewards to `±reward_clip` (10.0).
    pub reward_clip: f64,
    /// Adam's epsilon (1e-5, CleanRL's; PyTorch's default is 1e-8).
    pub adam_eps: f64,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            learning_rate: 3e-4,
            anneal_lr: true,
            gamma: 0.99,
            gae_lambda: 0.95,
            num_minibatches: 32,
            update_epochs: 10,
            norm_adv: true,
            clip_vloss: true,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            target_kl: 0.0,
            norm_obs: true,
            obs_clip: 10.0,
            norm_reward: true,
            reward_clip: 10.0,
            adam_eps: 1e-5,
        }
    }
}

/// The joint-action loss, as configured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LossSection {
    /// Which joint-action loss the update minimises.
    pub kind: LossKind,
    /// Weight of the compound term (mix-ratio, mix-loss).
    pub w: f32,
    /// PPO's clipping range eps (> 0; 1e6 is no clipping, of the policy and the values).
    pub clip_coef: f32,
    /// Dual-clip constant c > 1; 0 = off.
    pub dual_clip: f32,
    /// Reduction over sub-actions.
    pub reduction: Reduction,
    /// A schedule for `w`: when set, `w` moves linearly from `w` at the first update to
    /// `w_final` at the last (the progress the learning-rate anneal uses).
    pub w_final: Option<f32>,
}

impl Default for LossSection {
    fn default() -> Self {
        LossSection {
            kind: LossKind::Compound,
            w: 0.5,
            clip_coef: 0.2,
            dual_clip: 0.0,
            reduction: Reduction::Mean,
            w_final: None,
        }
    }
}

impl LossSection {
    /// The loss of an update at `progress` (0 at the first update, 1 at the last).
    pub fn loss_config_at(&self, progress: f64) -> LossConfig {
        let w = match self.w_final {
            Some(end) => {
                (self.w as f64 + (end as f64 - self.w as f64) * progress.clamp(0.0, 1.0)) as f32
            }
            None => self.w,
        };
        LossConfig {
            w,
            ..self.to_loss_config()
        }
    }

    /// The loss's configuration, with `w` as configured (no annealing).
    pub fn to_loss_config(&self) -> LossConfig {
        LossConfig {
            kind: self.kind,
            w: self.w,
            clip_eps: self.clip_coef,
            dual_clip: (self.dual_clip != 0.0).then_some(self.dual_clip),
            reduction: self.reduction,
        }
    }
}

fn check(ok: bool, path: &str, reason: impl FnOnce() -> String) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::config(path, reason()))
    }
}

fn in_open_unit(path: &str, v: f64) -> Result<()> {
    check(v.is_finite() && v > 0.0 && v <= 1.0, path, || {
        format!("{v} is not in (0, 1]")
    })
}

fn non_negative(path: &str, v: f64) -> Result<()> {
    check(v.is_finite() && v >= 0.0, path, || {
        format!("{v} must be finite and >= 0")
    })
}

impl Config {
    /// Parses a TOML document, applies `key.path=value` overrides, and validates the result.
    pub fn from_toml_with_overrides(text: &str, overrides: &[String]) -> Result<Config> {
        let cfg = Self::parse_with_overrides(text, overrides)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// As [`Config::from_toml_with_overrides`] without the validation, for a front end that
    /// fills in `obs_dim` and `action` from its environment first.
    pub fn parse_with_overrides(text: &str, overrides: &[String]) -> Result<Config> {
        let mut value: toml::Value = toml::from_str(text)
            .map_err(|e| Error::config("<document>", e.message().to_string()))?;
        for o in overrides {
            apply_override(&mut value, o)?;
        }
        Self::from_value(value)
    }

    fn from_value(value: toml::Value) -> Result<Config> {
        serde_path_to_error::deserialize(value).map_err(|e| {
            let path = e.path().to_string();
            Error::config(path, e.into_inner().message().to_string())
        })
    }

    /// This config with `key.path=value` overrides applied and validated, for resuming a saved
    /// agent with other hyperparameters (learning rate and its anneal, `total_timesteps`, the
    /// loss, entropy, ...). What shapes the saved agent's tensors cannot change: `num_envs`,
    /// `num_steps`, the network and the spaces; but a gridnet, whose weights do not depend on
    /// the map, may move to another map size (`obs_dim`, `network.obs_shape` and the entity
    /// head `action.heads[0]` together).
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Config> {
        let mut value = toml::Value::try_from(self)
            .map_err(|e| Error::config("<config>", format!("cannot be written as TOML: {e}")))?;
        for o in overrides {
            apply_override(&mut value, o)?;
        }
        let cfg = Self::from_value(value)?;
        cfg.validate()?;
        let fixed = |key: &str, same: bool| {
            check(same, key, || {
                "cannot change when resuming: it shapes the saved agent's tensors".to_string()
            })
        };
        fixed("num_envs", cfg.num_envs == self.num_envs)?;
        fixed("num_steps", cfg.num_steps == self.num_steps)?;
        let (was, now) = (self.without_map()?, cfg.without_map()?);
        fixed("network", now.2 == was.2)?;
        fixed("action", now.1 == was.1)?;
        fixed("obs_dim", now.0 == was.0)?;
        Ok(cfg)
    }

    /// The observation size, action space and network with a gridnet's map size taken out
    /// (its height and width, the observation size that follows from them, the number of
    /// cells the entity head chooses from, whether its maps are padded): what stays when a
    /// gridnet moves to other maps. Other networks' as they are.
    fn without_map(&self) -> Result<(usize, ActionSpace, NetworkConfig)> {
        let (obs_dim, mut action) = self.spaces()?;
        let mut network = self.network.clone();
        if let NetworkConfig::Gridnet {
            obs_shape, padded, ..
        } = &mut network
        {
            *obs_shape = [obs_shape[0], 0, 0];
            *padded = false;
            if let ActionSpace::Discrete(d) = &mut action {
                d.heads[0] = 0;
            }
            return Ok((obs_shape[0], action, network));
        }
        Ok((obs_dim, action, network))
    }

    /// The observation size and action space: from a built-in `env`, or the explicit keys
    /// (which a front end fills for its own environments).
    pub fn spaces(&self) -> Result<(usize, ActionSpace)> {
        let explicit = |why: &str| match (self.obs_dim, &self.action) {
            (Some(d), Some(a)) => Ok((d, a.clone())),
            (None, _) => Err(Error::config("obs_dim", format!("missing ({why})"))),
            (_, None) => Err(Error::config("action", format!("missing ({why})"))),
        };
        let Some(env) = &self.env else {
            return explicit("and no built-in `env` to take it from");
        };
        let Some(builtin) = env.builtin()? else {
            return explicit(&format!(
                "env `{}` is not built in ({}); its front end gives the spaces",
                env.id,
                BUILTIN_IDS.join(", ")
            ));
        };
        builtin.validate("env")?;
        let (obs_dim, action) = builtin.spaces();
        if self.obs_dim.is_some_and(|d| d != obs_dim) {
            return Err(Error::config(
                "obs_dim",
                format!(
                    "contradicts env `{}`, whose observations have {obs_dim} values",
                    env.id
                ),
            ));
        }
        if self.action.as_ref().is_some_and(|a| *a != action) {
            return Err(Error::config(
                "action",
                format!("contradicts the action space of env `{}`", env.id),
            ));
        }
        Ok((obs_dim, action))
    }

    /// Rollout batch size `num_envs * num_steps`.
    pub fn batch_size(&self) -> usize {
        self.num_envs.saturating_mul(self.num_steps)
    }

    /// Refuses a config whose agent would need more memory than the limit, naming what makes
    /// it too large: the network, or the rollout's size.
    fn check_memory(&self, obs_dim: usize, action: &ActionSpace) -> Result<()> {
        let estimate = |network: &NetworkConfig| {
            MemoryEstimate::of(
                network,
                obs_dim,
                action,
                self.num_envs,
                self.num_steps,
                self.ppo.num_minibatches,
            )
        };
        let est = estimate(&self.network);
        let physical = memory::physical_memory();
        if let Some(total) = physical {
            let asked = self.memory_limit_mb as f64 * 1024.0 * 1024.0;
            check(asked <= total, "memory_limit_mb", || {
                format!(
                    "{} MiB is more than this machine's memory ({})",
                    self.memory_limit_mb,
                    memory::human(total)
                )
            })?;
        }
        let (limit, why) = memory::memory_limit(self.memory_limit_mb, physical);
        if est.total() <= limit {
            return Ok(());
        }
        // Blamed on the network when the default one would fit, else on the rollout's size.
        let default_net = estimate(&NetworkConfig::default());
        let (key, largest) = if default_net.total() <= limit {
            ("network", "the network: its parameters and activations")
        } else {
            (
                "num_envs",
                "the rollout and its minibatches, which grow with num_envs x num_steps x obs_dim",
            )
        };
        Err(Error::config(
            key,
            format!(
                "an agent of this config would need about {} (rollout {}, networks {}, minibatch {}), more than the memory limit of {} ({why}); most of it is {largest}",
                memory::human(est.total()),
                memory::human(est.rollout),
                memory::human(est.networks),
                memory::human(est.minibatch),
                memory::human(limit),
            ),
        ))
    }

    /// Environment steps per asynchronous update.
    pub fn async_batch_size(&self) -> usize {
        match self.asynchronous.batch_size {
            0 => self.batch_size(),
            n => n,
        }
    }

    /// Checks every range and cross-field constraint, naming the key.
    pub fn validate(&self) -> Result<()> {
        check(self.num_envs > 0, "num_envs", || {
            "must be at least 1".into()
        })?;
        check(self.num_steps > 0, "num_steps", || {
            "must be at least 1".into()
        })?;
        check(self.total_timesteps > 0, "total_timesteps", || {
            "must be at least 1".into()
        })?;
        if let Some(m) = self.minutes {
            check(m.is_finite() && m > 0.0, "minutes", || {
                format!("{m} is not a time budget: it must be a positive number of minutes")
            })?;
        }
        let batch = self.num_envs.checked_mul(self.num_steps);
        check(batch.is_some(), "num_steps", || {
            format!(
                "num_envs {} x num_steps {} overflows",
                self.num_envs, self.num_steps
            )
        })?;
        let rollout = (self.batch_size() as u64).min(self.async_batch_size() as u64);
        check(self.total_timesteps >= rollout, "total_timesteps", || {
            format!(
                "{} is less than one rollout (num_envs x num_steps = {rollout}): the run would end before its first update",
                self.total_timesteps
            )
        })?;
        let max_threads = limits::max_torch_threads();
        check(self.torch_threads <= max_threads, "torch_threads", || {
            format!(
                "{} is more than four per core of this machine ({max_threads})",
                self.torch_threads
            )
        })?;
        let p = &self.ppo;
        check(
            p.learning_rate.is_finite() && p.learning_rate > 0.0,
            "ppo.learning_rate",
            || format!("{} must be > 0", p.learning_rate),
        )?;
        in_open_unit("ppo.gamma", p.gamma as f64)?;
        check(
            (0.0..=1.0).contains(&p.gae_lambda),
            "ppo.gae_lambda",
            || format!("{} is not in [0, 1]", p.gae_lambda),
        )?;
        check(
            (1..=MAX_UPDATE_EPOCHS).contains(&p.update_epochs),
            "ppo.update_epochs",
            || {
                format!(
                    "{} is not in [1, {MAX_UPDATE_EPOCHS}] (PPO makes a few passes over a rollout)",
                    p.update_epochs
                )
            },
        )?;
        check(
            p.num_minibatches > 0 && p.num_minibatches <= self.batch_size(),
            "ppo.num_minibatches",
            || {
                format!(
                    "{} must be in [1, num_envs * num_steps = {}]",
                    p.num_minibatches,
                    self.batch_size()
                )
            },
        )?;
        non_negative("ppo.ent_coef", p.ent_coef)?;
        non_negative("ppo.vf_coef", p.vf_coef)?;
        non_negative("ppo.max_grad_norm", p.max_grad_norm)?;
        non_negative("ppo.target_kl", p.target_kl)?;
        check(
            p.obs_clip.is_finite() && p.obs_clip > 0.0,
            "ppo.obs_clip",
            || "must be > 0".into(),
        )?;
        check(
            p.reward_clip.is_finite() && p.reward_clip > 0.0,
            "ppo.reward_clip",
            || "must be > 0".into(),
        )?;
        check(
            p.adam_eps.is_finite() && p.adam_eps > 0.0,
            "ppo.adam_eps",
            || "must be > 0".into(),
        )?;
        let l = &self.loss;
        if let Some(end) = l.w_final {
            check((0.0..=1.0).contains(&end), "loss.w_final", || {
                format!("{end} is not in [0, 1]")
            })?;
        }
        l.to_loss_config().check_ranges().map_err(|e| {
            let key = match e.field {
                LossField::W => "loss.w",
                LossField::ClipEps => "loss.clip_coef",
                LossField::DualClip => "loss.dual_clip",
            };
            Error::config(key, e.reason)
        })?;
        if let Some(builtin) = self
            .env
            .as_ref()
            .map(|e| e.builtin())
            .transpose()?
            .flatten()
        {
            builtin.validate("env")?;
        }
        self.asynchronous.validate("async")?;
        let (obs_dim, action) = self.spaces()?;
        check(obs_dim > 0, "obs_dim", || "must be at least 1".into())?;
        action.validate("action")?;
        self.network.validate("network", obs_dim)?;
        self.network.validate_action("network", &action)?;
        self.check_memory(obs_dim, &action)?;
        Ok(())
    }
}

/// Sets `a.b.c=value` in a TOML table; `value` is read as TOML, or else as a string.
fn apply_override(doc: &mut toml::Value, assignment: &str) -> Result<()> {
    let (key, raw) = assignment
        .split_once('=')
        .ok_or_else(|| Error::config(assignment, "an override must look like key.path=value"))?;
    let key = key.trim();
    let parsed: toml::Value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.trim().to_string()));
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(Error::config(key, "empty component in key path"));
    }
    let mut node = doc;
    for (i, part) in parts.iter().enumerate() {
        let table = node.as_table_mut().ok_or_else(|| {
            Error::config(
                parts[..i].join("."),
                "is not a table, cannot set a key under it",
            )
        })?;
        if i + 1 == parts.len() {
            table.insert(part.to_string(), parsed);
            return Ok(());
        }
        node = table
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    }
    Ok(())
}

/// The `[async]` table of a config.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AsyncConfig {
    /// Sampler threads of `jointppo train --async` (each runs `num_envs` environments).
    pub samplers: usize,
    /// Steps per environment in one segment.
    pub segment_len: usize,
    /// Environment steps per update; 0 = `num_envs * num_steps`.
    pub batch_size: usize,
    /// Segments acted by parameters more than this many versions old are dropped.
    pub max_policy_lag: u64,
    /// Segments the store may hold unacknowledged before samplers wait; 0 = twice `samplers`.
    pub queue_capacity: usize,
    /// The trainer gives up when no experience arrives for this long (seconds).
    pub idle_timeout_s: f64,
    /// Take each update's ratios to the policy at the update's start (the proximal policy)
    /// rather than to the parameters that acted, each sample weighted by the ratio of the two
    /// (decoupled PPO: the trust region around the current policy, however old the segment;
    /// true). False takes them to the behaviour policy, as PPO's own ratio does.
    pub proximal: bool,
    /// The cap on a sample's proximal-over-behaviour weight (`proximal`), at least 1 (2).
    pub proximal_weight_max: f64,
}

impl Default for AsyncConfig {
    fn default() -> Self {
        AsyncConfig {
            samplers: 2,
            segment_len: 64,
            batch_size: 0,
            max_policy_lag: 4,
            queue_capacity: 0,
            idle_timeout_s: 60.0,
            proximal: true,
            proximal_weight_max: 2.0,
        }
    }
}

impl AsyncConfig {
    /// Checks the values; errors name their key under `path`.
    pub fn validate(&self, path: &str) -> Result<()> {
        if self.samplers == 0 {
            return Err(Error::config(
                format!("{path}.samplers"),
                "must be at least 1",
            ));
        }
        if self.segment_len == 0 {
            return Err(Error::config(
                format!("{path}.segment_len"),
                "must be at least 1",
            ));
        }
        if !(self.idle_timeout_s.is_finite() && self.idle_timeout_s > 0.0) {
            return Err(Error::config(
                format!("{path}.idle_timeout_s"),
                "must be > 0",
            ));
        }
        if !(self.proximal_weight_max.is_finite() && self.proximal_weight_max >= 1.0) {
            return Err(Error::config(
                format!("{path}.proximal_weight_max"),
                "must be a number >= 1 (a cap below 1 would down-weight the current policy's own samples)",
            ));
        }
        Ok(())
    }

    /// The store's backlog at which samplers wait for the trainer.
    pub fn capacity(&self) -> usize {
        match self.queue_capacity {
            0 => 2 * self.samplers,
            n => n,
        }
    }
}
