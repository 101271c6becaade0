//! The Agent API every front end drives (CLI, C ABI, JNI): `act` on observations, `observe`
//! the outcome, and a PPO update runs inside `observe` once a rollout is full; `save`/`load`
//! checkpoints, at any point between calls, from which a run continues exactly; `stats`.
//!
//! A loop is `act -> env step -> observe`, whoever owns it. `observe` takes the observations
//! after the step too: the update that completes a rollout bootstraps its values from them.

use std::collections::{BTreeMap, HashMap};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

mod imitation;
mod state;

use state::AgentState;

use crate::budget::{self, Clock};
use crate::buffer::RolloutBuffer;
use crate::config::Config;
use crate::episodes::EpisodeTracker;
use crate::error::{check_finite, check_len, panic_message, Error, Result};
use crate::learner::{update, Schedule};
use crate::optim::Adam;
use crate::stats::Stats;
use crate::torch::policy::{ActOutput, TorchPolicy};
use crate::torch::tensors::CopyInto;
use crate::torch::tensors::{shape_of, to_vec};
use jointppo_policy::container::{self, f32_arrays};
use jointppo_policy::normalize::{normalised, ObsNormalizer, RewardScaler};
use jointppo_policy::rng::Rng;
use jointppo_policy::space::ActionSpace;

/// A PPO agent over `num_envs` environments.
pub struct Agent {
    cfg: Config,
    obs_dim: usize,
    space: ActionSpace,
    policy: TorchPolicy,
    adam: Adam,
    buffer: RolloutBuffer,
    state: AgentState,
    training: bool,
    /// Training wall time, for a time budget (`minutes`).
    clock: Clock,
}

impl Agent {
    /// A new agent; `cfg` is validated first.
    pub fn new(cfg: Config) -> Result<Self> {
        cfg.validate()?;
        if cfg.torch_threads > 0 {
            tch::set_num_threads(cfg.torch_threads as i32);
        }
        let (obs_dim, space) = cfg.spaces()?;
        let policy = TorchPolicy::new(obs_dim, space.clone(), &cfg.network, cfg.seed);
        let params = policy
            .named_parameters()
            .into_iter()
            .map(|(_, t)| t)
            .collect();
        let adam = Adam::new(params, cfg.ppo.adam_eps);
        let buffer = RolloutBuffer::new(cfg.num_envs, obs_dim, space.n_sub(), space.n_logits());
        let state = AgentState {
            rng: Rng::new(cfg.seed ^ 0x005E_ED0F_A6E7),
            obs_norm: cfg
                .ppo
                .norm_obs
                .then(|| ObsNormalizer::new(obs_dim, cfg.ppo.obs_clip)),
            reward_scaler: cfg.ppo.norm_reward.then(|| {
                RewardScaler::new(cfg.num_envs, cfg.ppo.gamma as f64, cfg.ppo.reward_clip)
            }),
            stats: Stats {
                episodic_return_mean: f32::NAN,
                episodic_length_mean: f32::NAN,
                ..Default::default()
            },
            adam_step: 0,
            episodes: EpisodeTracker::new(cfg.num_envs),
            finished: Vec::new(),
            stream_returns: BTreeMap::new(),
            train_seconds: 0.0,
        };
        Ok(Agent {
            obs_dim,
            space,
            policy,
            adam,
            buffer,
            state,
            training: true,
            clock: Clock::resumed(0.0),
            cfg,
        })
    }

    /// The configuration the agent was built from.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// Length of one observation.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// The action space the agent acts in.
    pub fn action_space(&self) -> &ActionSpace {
        &self.space
    }

    /// Monitoring counters and the latest update's statistics.
    pub fn stats(&self) -> &Stats {
        &self.state.stats
    }

    /// Seconds of training wall time: since the agent was built, plus what the run spent before
    /// the checkpoint it was loaded from.
    pub fn train_seconds(&self) -> f64 {
        self.clock.seconds()
    }

    /// Whether the run is over: its total steps observed, or its time budget (`minutes`) spent.
    /// Time is looked at only between rollouts, so that the last one is trained on.
    pub fn budget_spent(&self) -> bool {
        self.state.stats.global_step >= self.cfg.total_timesteps
            || (!self.holds_rollout() && budget::time_used(&self.cfg, &self.clock) >= 1.0)
    }

    /// In training mode (the default) `act` records experience, updates the normalisers and
    /// `observe` trains; otherwise the agent only acts, on any number of rows.
    pub fn set_training(&mut self, training: bool) {
        self.training = training;
    }

    /// Whether the agent is in training mode (see [`Agent::set_training`]).
    pub fn is_training(&self) -> bool {
        self.training
    }

    /// Whether an `act` is waiting for its `observe`.
    pub fn awaiting_observe(&self) -> bool {
        self.buffer.awaiting_outcome()
    }

    /// Checks observations and masks of any number of rows; returns the row count.
    fn rows_of(&self, obs: &[f32], masks: &[bool]) -> Result<usize> {
        Ok(self.space.rows_of(self.obs_dim, obs, masks, true)?)
    }

    /// Raw observations as the policy sees them (normalised with this agent's statistics).
    pub fn normalised(&self, obs: &[f32]) -> Vec<f32> {
        normalised(self.state.obs_norm.as_ref(), obs)
    }

    /// Samples actions. `obs` is `[rows, obs_dim]`, `masks` `[rows, mask_len]` (empty for
    /// continuous actions). In training mode `rows` is `num_envs` and the step is recorded:
    /// [`Agent::observe`] must follow. Otherwise any number of rows is acted on, and nothing
    /// recorded.
    pub fn act(&mut self, obs: &[f32], masks: &[bool]) -> Result<ActOutput> {
        let rows = self.rows_of(obs, masks)?;
        if !self.training {
            let obs = self.normalised(obs);
            return self.policy.act(&obs, masks, Some(&mut self.state.rng));
        }
        let n = self.cfg.num_envs;
        if rows != n {
            return Err(Error::arg(
                "obs",
                format!("has {rows} observations; in training mode an agent acts on its num_envs = {n} environments at once"),
            ));
        }
        if self.awaiting_observe() {
            return Err(Error::State(
                "act called twice without observe in between".into(),
            ));
        }
        // Only a checkpoint written before updates moved into `observe` holds a full rollout:
        // it is trained on here, bootstrapping from these observations, as then. Only then is
        // there anything to put back if that fails.
        let legacy_update = self.buffer.complete_steps() >= self.cfg.num_steps;
        if let Some(norm) = &mut self.state.obs_norm {
            norm.stats.update(obs);
        }
        let obs = self.normalised(obs);
        if legacy_update {
            self.train_or_drop(&obs)?;
        }
        let out = self.policy.act(&obs, masks, Some(&mut self.state.rng))?;
        self.buffer.push_action(&obs, &out);
        Ok(out)
    }

    /// Greedy actions (Gaussian means, most likely legal choices) for any number of rows;
    /// records nothing, in either mode.
    pub fn act_greedy(&self, obs: &[f32], masks: &[bool]) -> Result<ActOutput> {
        self.rows_of(obs, masks)?;
        self.policy.act(&self.normalised(obs), masks, None)
    }

    /// Reports the outcome of the last `act`: per environment the reward, whether the episode
    /// terminated, whether it was truncated (time limit); `next_obs` (`[num_envs, obs_dim]`,
    /// raw) are the observations the next `act` will see, and `final_obs` (same shape, read
    /// only for truncated rows) the ones truncated episodes ended in, to bootstrap them from
    /// (without it a truncated step bootstraps from the value of the state it acted in).
    ///
    /// In training mode, once `num_steps` steps are observed this runs a PPO update,
    /// bootstrapping from `next_obs`, and returns true.
    pub fn observe(
        &mut self,
        rewards: &[f32],
        terminated: &[bool],
        truncated: &[bool],
        next_obs: &[f32],
        final_obs: Option<&[f32]>,
    ) -> Result<bool> {
        let n = self.cfg.num_envs;
        check_len("rewards", rewards, n)?;
        check_finite("rewards", rewards)?;
        check_len("terminated", terminated, n)?;
        check_len("truncated", truncated, n)?;
        check_len("next_obs", next_obs, n * self.obs_dim)?;
        check_finite("next_obs", next_obs)?;
        if let Some(f) = final_obs {
            check_len("final_obs", f, n * self.obs_dim)?;
            check_finite("final_obs", f)?;
        }
        if self.training && !self.awaiting_observe() {
            return Err(Error::State(
                "observe called without a preceding act".into(),
            ));
        }
        let s = &mut self.state;
        for episode in s.episodes.step(rewards, terminated, truncated) {
            s.finished.push((episode.ret, episode.length));
            s.stats.episodes += 1;
        }
        if !self.training {
            return Ok(false);
        }
        let done: Vec<bool> = terminated
            .iter()
            .zip(truncated)
            .map(|(a, b)| *a || *b)
            .collect();
        let scaled = match &mut s.reward_scaler {
            Some(scaler) => scaler.scale(rewards, &done),
            None => rewards.to_vec(),
        };
        let mut truncated_values = self.buffer.last_values().to_vec();
        if let (Some(final_obs), true) = (final_obs, truncated.iter().any(|&t| t)) {
            let values = self.policy.values(&self.normalised(final_obs));
            for e in (0..n).filter(|&e| truncated[e]) {
                truncated_values[e] = values[e];
            }
        }
        self.buffer
            .push_outcome(&scaled, terminated, truncated, &truncated_values);
        self.state.stats.global_step += n as u64;
        if self.buffer.complete_steps() < self.cfg.num_steps {
            return Ok(false);
        }
        let next_obs = self.normalised(next_obs);
        self.train_or_drop(&next_obs)?;
        Ok(true)
    }

    /// The update on the full rollout, as a transaction: it either trains, or is refused and
    /// leaves the weights, the optimiser and the random state as they were and drops the
    /// rollout it could not train on, so the agent goes on acting with a new one (the steps
    /// and episodes it held stay counted: they happened). `next_obs` are normalised.
    fn train_or_drop(&mut self, next_obs: &[f32]) -> Result<()> {
        let last_values = self.policy.values(next_obs);
        let outcome = self.update_on_buffer(&last_values, self.cfg.num_updates());
        if let Err(e) = outcome {
            let steps = self.buffer.complete_steps() * self.cfg.num_envs;
            self.buffer.clear();
            return Err(Error::State(format!(
                "the update was refused and its rollout of {steps} steps dropped; the weights and \
                 optimiser are as before and the agent goes on with a new rollout (call act next). \
                 Why: {}",
                without_state_prefix(e)
            )));
        }
        Ok(())
    }

    /// One PPO update on the full buffer, then the bookkeeping; `num_updates` of the whole run
    /// sets the learning-rate schedule. An update that fails (or panics) leaves the weights,
    /// the optimiser, the random state and the rollout as they were, and says why.
    fn update_on_buffer(&mut self, last_values: &[f32], num_updates: u64) -> Result<()> {
        let (anneal, progress) = budget::progress(
            self.state.stats.updates,
            num_updates,
            budget::time_used(&self.cfg, &self.clock),
        );
        let frac = if self.cfg.ppo.anneal_lr {
            (1.0 - anneal).max(0.0)
        } else {
            1.0
        };
        let lr = self.cfg.ppo.learning_rate * frac;
        let schedule = Schedule {
            lr,
            loss: self.cfg.loss.loss_config_at(progress),
        };
        let (optimiser, rng) = (self.adam.snapshot(), self.state.rng.clone());
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            update(
                &self.cfg,
                &schedule,
                &self.policy,
                &mut self.adam,
                &self.buffer,
                last_values,
                &mut self.state.rng,
            )
        }));
        let stats = match outcome {
            Ok(Ok(stats)) => stats,
            failed => {
                self.adam.restore(&optimiser);
                self.state.rng = rng;
                self.policy.weights_changed();
                return Err(match failed {
                    Ok(Err(e)) => e,
                    Err(panic) => Error::State(format!(
                        "the update failed inside (panic: {})",
                        panic_message(panic.as_ref())
                    )),
                    Ok(Ok(_)) => unreachable!("handled above"),
                });
            }
        };
        self.policy.weights_changed();
        self.buffer.clear();
        let s = &mut self.state;
        s.adam_step = self.adam.step;
        s.stats.updates += 1;
        s.stats.last_update = stats;
        if !s.finished.is_empty() {
            let n = s.finished.len() as f64;
            // Held within f32's range: returns past it (rewards near f32::MAX) would otherwise
            // give an infinite mean, which no checkpoint may hold.
            let mean = s.finished.iter().map(|f| f.0).sum::<f64>() / n;
            s.stats.episodic_return_mean = mean.clamp(f32::MIN as f64, f32::MAX as f64) as f32;
            s.stats.episodic_length_mean =
                (s.finished.iter().map(|f| f.1 as f64).sum::<f64>() / n) as f32;
            s.finished.clear();
        }
        Ok(())
    }

    /// The policy, e.g. to publish its parameters to samplers.
    pub fn policy(&self) -> &TorchPolicy {
        &self.policy
    }

    /// The observation statistics the policy expects its inputs normalised with.
    pub fn obs_normalizer(&self) -> Option<&ObsNormalizer> {
        self.state.obs_norm.as_ref()
    }

    /// Saves the agent to `path` (`.safetensors`), also between `act` and `observe`; `extra`
    /// metadata entries are stored beside the agent's own (the CLI keeps its environments'
    /// state there).
    pub fn save_with(&self, path: &Path, extra: &HashMap<String, String>) -> Result<()> {
        let mut owned = self.policy.parameter_arrays();
        for (i, (name, t)) in self.policy.named_parameters().iter().enumerate() {
            owned.push((
                format!("optim.m.{name}"),
                shape_of(t),
                to_vec(&self.adam.m[i]),
            ));
            owned.push((
                format!("optim.v.{name}"),
                shape_of(t),
                to_vec(&self.adam.v[i]),
            ));
        }
        let mut arrays = f32_arrays(&owned);
        arrays.extend(self.buffer.to_arrays());
        let mut metadata = extra.clone();
        let json = |e: serde_json::Error| Error::State(format!("cannot serialise the agent: {e}"));
        metadata.insert(
            "config".into(),
            serde_json::to_string(&self.cfg).map_err(json)?,
        );
        let state = AgentState {
            train_seconds: self.clock.seconds(),
            ..self.state.clone()
        };
        metadata.insert("state".into(), serde_json::to_string(&state).map_err(json)?);
        Ok(container::write(path, arrays, metadata)?)
    }

    /// Writes a checkpoint to `path` that [`Agent::load`] resumes from.
    pub fn save(&self, path: &Path) -> Result<()> {
        self.save_with(path, &HashMap::new())
    }

    /// The play-only policy of this agent: its actor's weights, spaces, network and
    /// observation statistics (what [`Agent::export_policy`] writes).
    pub fn play_policy(&self) -> Result<jointppo_policy::Policy> {
        let meta = jointppo_policy::PolicyMeta::new(
            self.obs_dim,
            self.space.clone(),
            self.cfg.network.clone(),
            self.state.obs_norm.clone(),
        );
        let arrays = self.policy.parameter_arrays();
        let origin = Path::new("<agent>");
        Ok(jointppo_policy::Policy::from_tensors(
            meta,
            origin,
            |name, shape| match arrays.iter().find(|(n, ..)| n == name) {
                Some((_, s, data)) if s == shape => Ok(data.clone()),
                _ => Err(jointppo_policy::Error::PolicyFile {
                    path: origin.to_path_buf(),
                    reason: format!("the agent has no parameter `{name}` of shape {shape:?}"),
                }),
            },
        )?)
    }

    /// Writes a policy file (`jointppo_policy::Policy::load` reads it; no optimiser, rollout
    /// or critic) to `path`, whole or not at all.
    pub fn export_policy(&self, path: &Path) -> Result<()> {
        Ok(self.play_policy()?.save(path)?)
    }

    /// Loads an agent saved by [`Agent::save`], with its config; returns the metadata too.
    pub fn load_with(path: &Path) -> Result<(Agent, HashMap<String, String>)> {
        Self::load_overriding(path, &[])
    }

    /// [`Agent::load_with`], the saved config changed by `key.path=value` overrides first
    /// ([`Config::with_overrides`]: hyperparameters, not the agent's shapes).
    pub fn load_overriding(
        path: &Path,
        overrides: &[String],
    ) -> Result<(Agent, HashMap<String, String>)> {
        let ckpt = container::read(path)?;
        let saved: Config = ckpt.meta_json("config")?;
        let saved_obs_dim = saved.spaces().map(|(d, _)| d).unwrap_or_default();
        let cfg = if overrides.is_empty() {
            saved
        } else {
            saved.with_overrides(overrides)?
        };
        let state: AgentState = ckpt.meta_json("state")?;
        let mut agent = Agent::new(cfg).map_err(|e| Error::Checkpoint {
            path: path.to_path_buf(),
            reason: format!("its config is not usable: {e}"),
        })?;
        let bad = |reason: String| Error::Checkpoint {
            path: path.to_path_buf(),
            reason,
        };
        state.validate(&agent.cfg, agent.obs_dim).map_err(bad)?;
        agent.policy.load_parameters(&ckpt)?;
        // (`copy_into` checks shapes and finiteness.)
        for (i, (name, _)) in agent.policy.named_parameters().iter().enumerate() {
            let (m, v) = (&agent.adam.m[i], &agent.adam.v[i]);
            ckpt.copy_into(&format!("optim.m.{name}"), m)?;
            ckpt.copy_into(&format!("optim.v.{name}"), v)?;
            if let Some(j) = to_vec(v).iter().position(|&x| x < 0.0) {
                return Err(bad(format!(
                    "tensor `optim.v.{name}` element {j} is negative"
                )));
            }
        }
        if agent.obs_dim != saved_obs_dim {
            // A gridnet moved to another map: its rollout, if any, is of the old one.
            let held = ckpt
                .array("rollout.values")?
                .shape
                .iter()
                .product::<usize>();
            if held > 0 {
                return Err(bad(format!(
                    "it holds {held} steps of a rollout on its own map size; resume it there until an update, or from a checkpoint written after one, to move it to another map"
                )));
            }
        } else {
            agent.buffer.load(&ckpt, path, &agent.space)?;
        }
        if agent.buffer.complete_steps() > agent.cfg.num_steps {
            return Err(bad(format!(
                "its rollout holds {} steps, more than num_steps {}",
                agent.buffer.complete_steps(),
                agent.cfg.num_steps
            )));
        }
        agent.adam.step = state.adam_step;
        agent.clock = Clock::resumed(state.train_seconds);
        agent.state = state;
        Ok((agent, ckpt.metadata))
    }

    /// Reads a checkpoint written by [`Agent::save`] and resumes the agent it holds.
    pub fn load(path: &Path) -> Result<Agent> {
        Ok(Self::load_with(path)?.0)
    }
}

/// An error's message without the "invalid state: " that [`Error::State`] displays first.
fn without_state_prefix(e: Error) -> String {
    match e {
        Error::State(reason) => reason,
        e => e.to_string(),
    }
}

/// Training on experience collected elsewhere (the asynchronous trainer, which builds the
/// rollout from segments: `asynchronous::rollout`). These calls use the agent's own
/// normalisers, critic and counters, so that experience enters the run as its own would.
impl Agent {
    /// Runs `f` on the agent; if it fails, puts the counters, normalisers, reward scaling and
    /// random state back as they were (a failed update restores weights and optimiser itself),
    /// so experience that could not be trained on leaves no trace.
    pub fn or_restore<T>(&mut self, f: impl FnOnce(&mut Agent) -> Result<T>) -> Result<T> {
        let state = self.state.clone();
        let outcome = f(self);
        if outcome.is_err() {
            self.state = state;
        }
        outcome
    }

    /// Whether the agent holds a rollout of its own (then it cannot take one from outside).
    pub fn holds_rollout(&self) -> bool {
        self.buffer.steps() > 0
    }

    /// An empty rollout of `n_envs` environments in this agent's shapes.
    pub fn empty_rollout(&self, n_envs: usize) -> RolloutBuffer {
        RolloutBuffer::new(
            n_envs,
            self.obs_dim,
            self.space.n_sub(),
            self.space.n_logits(),
        )
    }

    /// Adds raw observations to the observation statistics.
    pub fn update_obs_stats(&mut self, obs: &[f32]) {
        if let Some(norm) = &mut self.state.obs_norm {
            norm.stats.update(obs);
        }
    }

    /// One step's rewards of the environments of sampler `stream`, scaled as `observe` scales
    /// its own (each sampler's running returns kept apart).
    pub fn scale_stream_rewards(
        &mut self,
        stream: &str,
        rewards: &[f32],
        done: &[bool],
    ) -> Vec<f32> {
        let state = &mut self.state;
        let Some(scaler) = &mut state.reward_scaler else {
            return rewards.to_vec();
        };
        let returns = state.stream_returns.entry(stream.to_string()).or_default();
        returns.resize(rewards.len(), 0.0);
        scaler.scale_stream(returns, rewards, done)
    }

    /// Counts `steps` environment steps and the episodes that ended in them (return, length).
    pub fn count_experience(&mut self, steps: u64, episodes: impl IntoIterator<Item = (f64, u64)>) {
        for episode in episodes {
            self.state.finished.push(episode);
            self.state.stats.episodes += 1;
        }
        self.state.stats.global_step += steps;
    }

    /// Runs one PPO update on `rollout` (complete, normalised, values from this critic),
    /// bootstrapping from `last_values`; `num_updates` of the run sets the schedules.
    pub fn train_on_rollout(
        &mut self,
        rollout: RolloutBuffer,
        last_values: &[f32],
        num_updates: u64,
    ) -> Result<()> {
        if self.holds_rollout() {
            return Err(Error::State(
                "the agent holds its own rollout; cannot train on one from outside".into(),
            ));
        }
        rollout.validate().map_err(|e| Error::arg("rollout", e))?;
        if rollout.awaiting_outcome() {
            return Err(Error::arg("rollout", "its last step has no outcome"));
        }
        check_len("last_values", last_values, rollout.n_envs)?;
        self.buffer = rollout;
        let outcome = self.update_on_buffer(last_values, num_updates);
        self.buffer = self.empty_rollout(self.cfg.num_envs);
        outcome
    }
}
