//! The Agent API every front end drives (CLI, C ABI, JNI): `act` on observations, `observe`
//! the outcome, and a PPO update runs inside `observe` once a rollout is full; `save`/`load`
//! checkpoints, at any point between calls, from which a run continues exactly; `stats`.
//!
//! A loop is `act -> env step -> observe`, whoever owns it. `observe` takes the observations
//! after the step too: the update that completes a rollout bootstraps its values from them.

use std::collections::HashMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

mod imitation;
mod state;

use jointppo_policy::container::{self, f32_arrays};
use jointppo_policy::normalize::ObsNormalizer;
use jointppo_policy::rng::Rng;
use jointppo_policy::space::ActionSpace;
use state::AgentState;

use crate::budget::{self, Clock};
use crate::config::Config;
use crate::error::{check_finite, check_len, panic_message, Error, Result};
use crate::experience::buffer::RolloutBuffer;
use crate::experience::columns::Widths;
use crate::experience::proximal;
use crate::experience::segment::Segment;
use crate::experience::Experience;
use crate::learner::{update, Schedule};
use crate::optim::Adam;
use crate::stats::Stats;
use crate::torch::policy::{ActOutput, TorchPolicy};
use crate::torch::tensors::{shape_of, to_vec, CopyInto};

/// A PPO agent over `num_envs` environments.
pub struct Agent {
    cfg: Config,
    obs_dim: usize,
    space: ActionSpace,
    policy: TorchPolicy,
    adam: Adam,
    /// The normalisers, reward scaling, episode counts and the rollout being filled.
    experience: Experience,
    rng: Rng,
    stats: Stats,
    /// Adam's step count as of the last PPO update: what checkpoints hold (behaviour cloning's
    /// steps since are not counted in it).
    adam_step: u64,
    training: bool,
    /// Training wall time, for a time budget (`minutes`).
    clock: Clock,
    /// The clock's reading when the last update ended: the time its metrics line reports and
    /// the budget is judged by, read once, so that the line and the stop never disagree.
    seconds_at_update: f64,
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
        let widths = Widths {
            obs_dim,
            n_sub: space.n_sub(),
            n_logits: space.n_logits(),
        };
        Ok(Agent {
            obs_dim,
            space,
            policy,
            adam,
            experience: Experience::new(&cfg, widths),
            rng: Rng::new(cfg.seed ^ 0x005E_ED0F_A6E7),
            stats: Stats {
                episodic_return_mean: f32::NAN,
                episodic_length_mean: f32::NAN,
                ..Default::default()
            },
            adam_step: 0,
            training: true,
            clock: Clock::resumed(0.0),
            seconds_at_update: 0.0,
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
        &self.stats
    }

    /// Seconds of training wall time: since the agent was built, plus what the run spent before
    /// the checkpoint it was loaded from.
    pub fn train_seconds(&self) -> f64 {
        self.clock.seconds()
    }

    /// Training wall time when the last update ended (or the checkpoint was written, for a
    /// loaded agent before its first update): what metrics lines report.
    pub fn seconds_at_update(&self) -> f64 {
        self.seconds_at_update
    }

    /// Whether the run is over: its total steps observed, or its time budget (`minutes`) spent
    /// by the end of the last update. Time is looked at only between rollouts, so that the last
    /// one is trained on, and only as the last update left it, so that the run stops after the
    /// update whose metrics line first reaches the budget.
    pub fn budget_spent(&self) -> bool {
        self.stats.global_step >= self.cfg.total_timesteps
            || (!self.holds_rollout()
                && budget::time_used(&self.cfg, self.seconds_at_update) >= 1.0)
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
        self.experience.rollout().awaiting_outcome()
    }

    /// Checks observations and masks of any number of rows; returns the row count.
    fn rows_of(&self, obs: &[f32], masks: &[bool]) -> Result<usize> {
        Ok(self.space.rows_of(self.obs_dim, obs, masks, true)?)
    }

    /// Raw observations as the policy sees them (normalised with this agent's statistics).
    pub fn normalised(&self, obs: &[f32]) -> Vec<f32> {
        self.experience.normalised(obs)
    }

    /// Samples actions. `obs` is `[rows, obs_dim]`, `masks` `[rows, mask_len]` (empty for
    /// continuous actions). In training mode `rows` is `num_envs` and the step is recorded:
    /// [`Agent::observe`] must follow. Otherwise any number of rows is acted on, and nothing
    /// recorded.
    pub fn act(&mut self, obs: &[f32], masks: &[bool]) -> Result<ActOutput> {
        let rows = self.rows_of(obs, masks)?;
        if !self.training {
            let obs = self.normalised(obs);
            return self.policy.act(&obs, masks, Some(&mut self.rng));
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
        let (policy, rng) = (&self.policy, &mut self.rng);
        self.experience
            .act_half(obs, |obs| policy.act(obs, masks, Some(rng)))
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
        self.stats.episodes += self
            .experience
            .count_episodes(rewards, terminated, truncated);
        if !self.training {
            return Ok(false);
        }
        let final_values = match final_obs {
            Some(final_obs) if truncated.iter().any(|&t| t) => {
                Some(self.policy.values(&self.normalised(final_obs)))
            }
            _ => None,
        };
        self.experience
            .outcome_half(rewards, terminated, truncated, final_values.as_deref());
        self.stats.global_step += n as u64;
        if self.experience.rollout().complete_steps() < self.cfg.num_steps {
            return Ok(false);
        }
        let last_values = self.policy.values(&self.normalised(next_obs));
        self.train_or_drop(&last_values)?;
        Ok(true)
    }

    /// The update on the full rollout, as a transaction: it either trains, or is refused and
    /// leaves the weights, the optimiser and the random state as they were and drops the
    /// rollout it could not train on, so the agent goes on acting with a new one (the steps
    /// and episodes it held stay counted: they happened). Either way the rollout is emptied.
    /// `last_values` are the critic's of the observations after the last step.
    fn train_or_drop(&mut self, last_values: &[f32]) -> Result<()> {
        let steps = self.experience.rollout().complete_steps() * self.cfg.num_envs;
        self.train_and_empty(last_values).map_err(|e| {
            Error::State(format!(
                "the update was refused and its rollout of {steps} steps dropped; the weights and \
                 optimiser are as before and the agent goes on with a new rollout (call act next). \
                 Why: {}",
                without_state_prefix(e)
            ))
        })
    }

    /// [`Agent::update_on`] the agent's own full rollout, which is emptied whatever the outcome.
    fn train_and_empty(&mut self, last_values: &[f32]) -> Result<()> {
        let mut rollout = std::mem::take(&mut self.experience.rollout);
        let outcome = self.update_on(&rollout, last_values, self.cfg.batch_size());
        rollout.clear();
        self.experience.rollout = rollout;
        outcome
    }

    /// One PPO update on `rollout` (complete, normalised, values from this critic), then the
    /// bookkeeping; the run's updates of `batch_size` steps set the schedules. An update that
    /// fails (or panics) leaves the weights, the optimiser and the random state as they were,
    /// and says why.
    fn update_on(
        &mut self,
        rollout: &RolloutBuffer,
        last_values: &[f32],
        batch_size: usize,
    ) -> Result<()> {
        let schedule = Schedule::at(
            &self.cfg,
            self.stats.updates,
            batch_size,
            budget::time_used(&self.cfg, self.clock.seconds()),
        );
        let (optimiser, rng) = (self.adam.snapshot(), self.rng.clone());
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            update(
                &self.cfg,
                &schedule,
                &self.policy,
                &mut self.adam,
                rollout,
                last_values,
                &mut self.rng,
            )
        }));
        let stats = match outcome {
            Ok(Ok(stats)) => stats,
            failed => {
                self.adam.restore(&optimiser);
                self.rng = rng;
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
        self.adam_step = self.adam.step;
        self.seconds_at_update = self.clock.seconds();
        let s = &mut self.stats;
        s.updates += 1;
        s.last_update = stats;
        if let Some((ret, length)) = self.experience.take_episode_means() {
            // Held within f32's range: returns past it (rewards near f32::MAX) would otherwise
            // give an infinite mean, which no checkpoint may hold.
            s.episodic_return_mean = ret.clamp(f32::MIN as f64, f32::MAX as f64) as f32;
            s.episodic_length_mean = length as f32;
        }
        Ok(())
    }

    /// The policy, e.g. to publish its parameters to samplers.
    pub fn policy(&self) -> &TorchPolicy {
        &self.policy
    }

    /// The observation statistics the policy expects its inputs normalised with.
    pub fn obs_normalizer(&self) -> Option<&ObsNormalizer> {
        self.experience.obs_normalizer()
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
        arrays.extend(self.experience.rollout().to_arrays());
        let mut metadata = extra.clone();
        let json = |e: serde_json::Error| Error::State(format!("cannot serialise the agent: {e}"));
        metadata.insert(
            "config".into(),
            serde_json::to_string(&self.cfg).map_err(json)?,
        );
        let state = AgentState::of(self);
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
            self.obs_normalizer().cloned(),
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
        let mut agent = Agent::new(cfg)
            .map_err(|e| Error::checkpoint(path, format!("its config is not usable: {e}")))?;
        let bad = |reason: String| Error::checkpoint(path, reason);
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
            agent.experience.rollout.load(&ckpt, path, &agent.space)?;
        }
        let rollout = agent.experience.rollout();
        let (steps, complete) = (rollout.steps(), rollout.complete_steps());
        if steps > agent.cfg.num_steps {
            return Err(bad(format!(
                "its rollout holds {steps} steps, more than num_steps {}",
                agent.cfg.num_steps
            )));
        }
        agent.adam.step = state.adam_step;
        agent.clock = Clock::resumed(state.train_seconds);
        agent.seconds_at_update = state.train_seconds;
        state.restore(&mut agent);
        if complete == agent.cfg.num_steps {
            // Only a checkpoint written before updates moved into `observe` holds a full
            // rollout; its `act` trained on it. It is trained on now instead, so that `act`
            // never trains, bootstrapping from the values of its last step's observations
            // (the observations after that step are not in the file), as a truncated step
            // without its final observation does.
            let last_values = agent.experience.rollout().last_values().to_vec();
            agent.train_and_empty(&last_values).map_err(|e| {
                bad(format!(
                    "it holds a full rollout (written before updates moved into observe), whose update at load was refused: {}",
                    without_state_prefix(e)
                ))
            })?;
        }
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

/// Training on experience collected elsewhere (the asynchronous trainer's batches of segments).
impl Agent {
    /// Whether the agent holds a rollout of its own (then it cannot take one from outside).
    pub fn holds_rollout(&self) -> bool {
        self.experience.rollout().steps() > 0
    }

    /// Runs one PPO update on `segments` (equal lengths, already checked against the agent's
    /// shapes by [`Segment::validate`]), laid out by [`Experience::from_segments`] with the
    /// agent's own normalisers, reward scaling, critic and counters, so that the experience
    /// enters the run as the agent's own would; `acted_with` gives the observation statistics
    /// a parameter version acted with, where known. If the update cannot proceed (rewards
    /// whose returns overflow, say) the agent is left as it was, statistics and counters
    /// included.
    pub fn train_on_segments<'a>(
        &mut self,
        segments: &[Segment],
        acted_with: impl Fn(u64) -> Option<&'a ObsNormalizer>,
    ) -> Result<()> {
        if self.holds_rollout() {
            return Err(Error::State(
                "the agent holds its own rollout; cannot train on segments".into(),
            ));
        }
        let before = (self.experience.clone(), self.stats.clone());
        let outcome = self.lay_out_and_train(segments, acted_with);
        if outcome.is_err() {
            (self.experience, self.stats) = before;
        }
        outcome
    }

    /// [`Agent::train_on_segments`]' work, which that call undoes where it fails.
    fn lay_out_and_train<'a>(
        &mut self,
        segments: &[Segment],
        acted_with: impl Fn(u64) -> Option<&'a ObsNormalizer>,
    ) -> Result<()> {
        let mut built = self
            .experience
            .from_segments(segments, acted_with, &self.policy)?;
        self.stats.global_step += built.steps;
        self.stats.episodes += built.episodes;
        built
            .rollout
            .validate()
            .map_err(|e| Error::arg("rollout", e))?;
        let a = &self.cfg.asynchronous;
        let rebased = a
            .proximal
            .then(|| proximal::rebase_on(&self.policy, &mut built.rollout, a.proximal_weight_max));
        self.update_on(
            &built.rollout,
            &built.last_values,
            self.cfg.async_batch_size(),
        )?;
        self.stats.last_update.proximal = rebased;
        Ok(())
    }
}
