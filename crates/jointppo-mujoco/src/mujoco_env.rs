//! The base of the environments, as Gymnasium's `mujoco_env.py` and `TimeLimit` are: load a
//! model, reset to its initial pose plus noise, step it `frame_skip` times per action, and
//! truncate at the time limit. What differs between environments is a [`Task`].

use std::sync::Arc;

use jointppo::envs::{Env, Step};
use jointppo::ActionSpace;
use jointppo_policy::rng::Rng;
use mujoco_rs::prelude::{MjData, MjModel, MjtState};
use serde::{Deserialize, Serialize};

use crate::error::{check_action, Error, Result};

/// The simulation of one environment; the model is shared by the environments of a vector.
pub(crate) type Data = MjData<Arc<MjModel>>;

/// The distribution of the velocity noise at reset (the position noise is always uniform).
#[derive(Clone, Copy, Debug)]
pub(crate) enum VelocityNoise {
    /// Uniform in `[-scale, scale]`.
    Uniform,
    /// `scale` times a standard normal.
    Normal,
}

/// The value of [`Task::progress`] before and after one step, `dt` seconds apart.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Progress {
    pub before: f64,
    pub after: f64,
    pub dt: f64,
}

impl Progress {
    /// `(after - before) / dt`: the forward velocity, as Gymnasium computes it.
    pub fn velocity(&self) -> f64 {
        (self.after - self.before) / self.dt
    }
}

/// What one environment adds to the base: its observation, reward and termination.
pub(crate) trait Task: Send {
    /// Physics steps per environment step.
    fn frame_skip(&self) -> usize;
    /// Scale and kind of the reset noise.
    fn reset_noise(&self) -> (f64, VelocityNoise);
    /// Perturbs the initial state (`qpos` holds `qpos0`, `qvel` zeros) as Gymnasium's
    /// `reset_model` does (not called under `reset_noise_scale = 0`). By default, positions
    /// uniform and then velocities as [`Task::reset_noise`] says; tasks that also place targets
    /// replace this.
    fn randomise(&self, rng: &mut Rng, qpos: &mut [f64], qvel: &mut [f64]) {
        let (scale, velocity_noise) = self.reset_noise();
        add_uniform(rng, scale, qpos);
        match velocity_noise {
            VelocityNoise::Uniform => add_uniform(rng, scale, qvel),
            VelocityNoise::Normal => qvel.iter_mut().for_each(|v| *v += scale * rng.normal()),
        }
    }
    /// Whether the task reads `cacc`, `cfrc_int` or `cfrc_ext`. Gymnasium calls
    /// `mj_rnePostConstraint` after every step to fill them; nothing else reads them, so the
    /// tasks that do not pay for it skip it, with the same observations and rewards.
    fn reads_constraint_forces(&self) -> bool {
        false
    }
    /// The quantity whose values before and after a step the reward compares (0 if none): the
    /// position whose change per `dt` is the forward velocity, or (`Reacher-v4`, rewarded for
    /// the state before the step) the reward's distance term. Where it comes from body
    /// positions (Ant, Humanoid, Reacher), it is, as Gymnasium reads it, from the kinematics
    /// MuJoCo computed inside the last `mj_step`, which lag the state that step ends in.
    fn progress(&self, _data: &Data) -> f64 {
        0.0
    }
    /// Appends the observation of the current state.
    fn observe(&self, data: &Data, obs: &mut Vec<f64>);
    /// The reward and whether the episode terminated, after a step.
    fn reward(&self, data: &Data, progress: Progress, action: &[f64]) -> (f64, bool);
}

/// Adds uniform noise in `[-scale, scale]` to each value, as numpy's `uniform(-scale, scale)`.
pub(crate) fn add_uniform(rng: &mut Rng, scale: f64, values: &mut [f64]) {
    for v in values {
        *v += uniform(rng, -scale, scale);
    }
}

/// Adds uniform noise in `±0.005` to the velocities but the last `still` ones (Reacher's and
/// Pusher's targets stand still at reset).
pub(crate) fn jitter_velocities(rng: &mut Rng, qvel: &mut [f64], still: usize) {
    add_uniform(rng, 0.005, qvel);
    let n = qvel.len();
    qvel[n - still..].fill(0.0);
}

/// Uniform in `[low, high)`.
pub(crate) fn uniform(rng: &mut Rng, low: f64, high: f64) -> f64 {
    low + (high - low) * rng.uniform()
}

/// A point uniform in the rectangle `x` by `y` (each `[low, high]`), drawn again until
/// `accept` takes it (Reacher's target, Pusher's cylinder).
pub(crate) fn uniform_point(
    rng: &mut Rng,
    [x, y]: [[f64; 2]; 2],
    accept: impl Fn(&[f64; 2]) -> bool,
) -> [f64; 2] {
    loop {
        let point = [uniform(rng, x[0], x[1]), uniform(rng, y[0], y[1])];
        if accept(&point) {
            return point;
        }
    }
}

/// One environment step at full precision.
#[derive(Clone, Debug, PartialEq)]
pub struct StepF64 {
    /// The observation after the step, `[obs_dim]`.
    pub obs: Vec<f64>,
    /// The step's reward.
    pub reward: f64,
    /// The episode reached a terminal state (the robot fell).
    pub terminated: bool,
    /// The time limit cut the episode.
    pub truncated: bool,
}

/// A Gymnasium-exact MuJoCo environment, with its own random stream for the reset noise.
pub struct MujocoEnv {
    id: &'static str,
    data: Data,
    task: Box<dyn Task>,
    /// Whether resets randomise the initial state (all but `reset_noise_scale = 0`).
    random_start: bool,
    rng: Rng,
    dt: f64,
    obs_dim: usize,
    max_episode_steps: usize,
    elapsed_steps: usize,
    /// The task's progress after the last reset or step. Kept, not re-read before the next
    /// step, so that a restored environment continues exactly: the value can lag the state
    /// (see [`Task::progress`]) and cannot be recomputed from it.
    progress: f64,
}

/// What [`MujocoEnv::state`] saves: MuJoCo's integration state and the wrapper's counters.
#[derive(Serialize, Deserialize)]
struct SavedState {
    id: String,
    physics: Vec<f64>,
    elapsed_steps: usize,
    /// [`MujocoEnv::progress`], under the name it had when it was always an x position.
    x_position: f64,
    rng: Rng,
}

/// Everything `mj_step` reads: time, positions, velocities, activations, warm start, controls.
const PHYSICS_STATE: u32 = MjtState::mjSTATE_INTEGRATION as u32;

impl MujocoEnv {
    pub(crate) fn new(
        id: &'static str,
        model: Arc<MjModel>,
        task: Box<dyn Task>,
        random_start: bool,
        max_episode_steps: usize,
        seed: u64,
    ) -> Self {
        let dt = model.ffi().opt.timestep * task.frame_skip() as f64;
        let data = MjData::new(model);
        let mut obs = Vec::new();
        task.observe(&data, &mut obs);
        let progress = task.progress(&data);
        MujocoEnv {
            id,
            data,
            task,
            random_start,
            rng: Rng::new(seed),
            dt,
            obs_dim: obs.len(),
            max_episode_steps,
            elapsed_steps: 0,
            progress,
        }
    }

    /// The Gymnasium id, e.g. `"Hopper-v4"`.
    pub fn id(&self) -> &'static str {
        self.id
    }

    /// Length of one observation.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Number of actuators (the action's length).
    pub fn action_dim(&self) -> usize {
        self.data.ctrl().len()
    }

    /// Each action element's `[low, high]`: the actuator's control range, in `f32` as
    /// Gymnasium's action space holds it.
    pub fn action_bounds(&self) -> Vec<[f32; 2]> {
        action_bounds(self.data.model())
    }

    /// Physics steps (`mj_step`) per environment step.
    pub fn frame_skip(&self) -> usize {
        self.task.frame_skip()
    }

    /// The joint positions of the current state.
    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    /// The joint velocities of the current state.
    pub fn qvel(&self) -> &[f64] {
        self.data.qvel()
    }

    /// Seconds of simulated time per step (`timestep * frame_skip`).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Starts an episode: MuJoCo's initial state plus the reset noise, as Gymnasium's
    /// `reset_model` draws it (positions first, then velocities; targets where there are), or
    /// under `reset_noise_scale = 0` the initial state itself.
    pub fn reset_f64(&mut self) -> Vec<f64> {
        self.data.reset();
        let mut qpos = self.data.model().qpos0().to_vec();
        let mut qvel = vec![0.0; self.data.qvel().len()];
        if self.random_start {
            self.task.randomise(&mut self.rng, &mut qpos, &mut qvel);
        }
        self.elapsed_steps = 0;
        self.place(&qpos, &qvel)
    }

    /// Sets the positions and velocities and recomputes what depends on them, as Gymnasium's
    /// `set_state` (after `reset`, e.g. to start from a recorded state); returns the
    /// observation. The step counter is left as it is.
    pub fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<f64>> {
        let sizes = [
            ("qpos", qpos, self.data.qpos().len()),
            ("qvel", qvel, self.data.qvel().len()),
        ];
        for (name, values, expected) in sizes {
            if values.len() != expected {
                return Err(Error::arg(
                    name,
                    format!("has {} elements, expected {expected}", values.len()),
                ));
            }
        }
        Ok(self.place(qpos, qvel))
    }

    fn place(&mut self, qpos: &[f64], qvel: &[f64]) -> Vec<f64> {
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        self.data.forward();
        self.progress = self.task.progress(&self.data);
        self.observe()
    }

    /// Applies one action (as Gymnasium does, without clipping it: MuJoCo clamps controls to
    /// their range in the dynamics, while the control cost sees the action as given).
    pub fn try_step(&mut self, action: &[f64]) -> Result<StepF64> {
        check_action("action", action, self.action_dim())?;
        self.data.ctrl_mut().copy_from_slice(action);
        for _ in 0..self.task.frame_skip() {
            self.data.step();
        }
        if self.task.reads_constraint_forces() {
            self.data.rne_post_constraint();
        }
        let progress = Progress {
            before: self.progress,
            after: self.task.progress(&self.data),
            dt: self.dt,
        };
        self.progress = progress.after;
        let (reward, terminated) = self.task.reward(&self.data, progress, action);
        self.elapsed_steps += 1;
        Ok(StepF64 {
            obs: self.observe(),
            reward,
            terminated,
            truncated: self.elapsed_steps >= self.max_episode_steps,
        })
    }

    fn observe(&self) -> Vec<f64> {
        let mut obs = Vec::with_capacity(self.obs_dim);
        self.task.observe(&self.data, &mut obs);
        obs
    }

    /// The whole state (physics, step counter, random stream), as JSON.
    pub fn state(&self) -> serde_json::Value {
        let saved = SavedState {
            id: self.id.to_string(),
            physics: self.data.state(PHYSICS_STATE).into_vec(),
            elapsed_steps: self.elapsed_steps,
            x_position: self.progress,
            rng: self.rng.clone(),
        };
        serde_json::to_value(saved).unwrap_or(serde_json::Value::Null)
    }

    /// Restores a state saved by [`MujocoEnv::state`]; the next step continues bit for bit.
    pub fn restore(&mut self, state: &serde_json::Value) -> Result<()> {
        let saved = SavedState::deserialize(state).map_err(|e| Error::State(e.to_string()))?;
        if saved.id != self.id {
            return Err(Error::State(format!(
                "saved from {}, restoring into {}",
                saved.id, self.id
            )));
        }
        let expected = self.data.model().state_size(PHYSICS_STATE);
        if saved.physics.len() != expected {
            return Err(Error::State(format!(
                "physics state has {} values, expected {expected}",
                saved.physics.len()
            )));
        }
        self.data
            .set_state(&saved.physics, PHYSICS_STATE)
            .map_err(|e| Error::State(e.to_string()))?;
        self.elapsed_steps = saved.elapsed_steps;
        self.progress = saved.x_position;
        self.rng = saved.rng;
        Ok(())
    }
}

/// Each actuator's control range in `f32`, as Gymnasium's action space holds it.
pub(crate) fn action_bounds(model: &MjModel) -> Vec<[f32; 2]> {
    model
        .actuator_ctrlrange()
        .iter()
        .map(|&[low, high]| [low as f32, high as f32])
        .collect()
}

pub(crate) fn to_f32(values: &[f64]) -> Vec<f32> {
    values.iter().map(|&v| v as f32).collect()
}

/// The learner's view: `f32` observations and actions.
impl Env for MujocoEnv {
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous {
            dim: self.action_dim(),
        }
    }

    fn reset(&mut self) -> Vec<f32> {
        to_f32(&self.reset_f64())
    }

    /// # Panics
    /// If the action has the wrong length or a non-finite element (the interface has no error
    /// channel; [`MujocoEnv::try_step`] and [`crate::VecEnv::step`] report these as errors).
    fn step(&mut self, action: &[f32]) -> Step {
        let action: Vec<f64> = action.iter().map(|&a| a as f64).collect();
        let step = self
            .try_step(&action)
            .unwrap_or_else(|e| panic!("{}: {e}", self.id));
        Step {
            obs: to_f32(&step.obs),
            reward: step.reward as f32,
            terminated: step.terminated,
            truncated: step.truncated,
        }
    }

    fn masks(&self) -> Vec<bool> {
        Vec::new()
    }

    fn state(&self) -> serde_json::Value {
        MujocoEnv::state(self)
    }

    fn restore(&mut self, state: &serde_json::Value) -> jointppo::Result<()> {
        Ok(MujocoEnv::restore(self, state)?)
    }
}
