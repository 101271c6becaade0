//! The rollout buffer: `T` steps of `N` environments, time-major, as the learner reads them.
//!
//! It owns the rollout's layout: what acting and observing add to it, which arrays of a
//! checkpoint hold it (`rollout.*`), and the checks a loaded one must pass. A step is added in
//! two halves, [`RolloutBuffer::push_action`] then [`RolloutBuffer::push_outcome`], so a buffer
//! may hold one step more of the first half than of the second (an `act` awaiting `observe`).

use std::path::Path;

use crate::error::{Error, Result};
use crate::torch::policy::ActOutput;
use jointppo_policy::container::{Array, Checkpoint};
use jointppo_policy::space::{first_invalid_choice, ActionSpace};

/// One rollout of `T` steps of `N` environments, time-major, as the update reads it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RolloutBuffer {
    /// Number of environments (`N`).
    pub n_envs: usize,
    /// Length of one observation.
    pub obs_dim: usize,
    /// Sub-actions per action.
    pub n_sub: usize,
    /// Entries of `head_masks` per environment (0 for continuous actions).
    pub n_logits: usize,
    /// `[T, N, obs_dim]`, normalised as the policy saw them.
    pub obs: Vec<f32>,
    /// `[T, N, n_sub]`.
    pub actions: Vec<f32>,
    /// `[T, N, n_sub]` behaviour log-probabilities per sub-action.
    pub logp: Vec<f32>,
    /// `[T, N, n_sub]`.
    pub active: Vec<bool>,
    /// `[T, N, n_logits]`.
    pub head_masks: Vec<bool>,
    /// `[T, N]`.
    pub values: Vec<f32>,
    /// `[T, N]`, scaled.
    pub rewards: Vec<f32>,
    /// `[T, N]`: the episode reached a terminal state.
    pub terminated: Vec<bool>,
    /// `[T, N]`: the time limit cut the episode.
    pub truncated: Vec<bool>,
    /// `[T, N]`: the value of the final observation of a truncated step (else the step's own).
    pub truncated_values: Vec<f32>,
}

/// Values per `(step, environment)` row of a column.
#[derive(Clone, Copy)]
enum Width {
    Obs,
    Sub,
    Logits,
    One,
}

/// Which half of a step fills a column.
#[derive(Clone, Copy, PartialEq)]
enum Half {
    Action,
    Outcome,
}

/// A column of the buffer: its checkpoint name (under `rollout.`), width and half.
struct Column(&'static str, Width, Half);

const F32_COLUMNS: [Column; 6] = [
    Column("obs", Width::Obs, Half::Action),
    Column("actions", Width::Sub, Half::Action),
    Column("logp", Width::Sub, Half::Action),
    Column("values", Width::One, Half::Action),
    Column("rewards", Width::One, Half::Outcome),
    Column("truncated_values", Width::One, Half::Outcome),
];

const BOOL_COLUMNS: [Column; 4] = [
    Column("active", Width::Sub, Half::Action),
    Column("head_masks", Width::Logits, Half::Action),
    Column("terminated", Width::One, Half::Outcome),
    Column("truncated", Width::One, Half::Outcome),
];

impl RolloutBuffer {
    /// An empty buffer for these sizes.
    pub fn new(n_envs: usize, obs_dim: usize, n_sub: usize, n_logits: usize) -> Self {
        RolloutBuffer {
            n_envs,
            obs_dim,
            n_sub,
            n_logits,
            ..Default::default()
        }
    }

    /// The f32 columns, in the order of [`F32_COLUMNS`].
    fn f32_columns(&self) -> [&Vec<f32>; 6] {
        [
            &self.obs,
            &self.actions,
            &self.logp,
            &self.values,
            &self.rewards,
            &self.truncated_values,
        ]
    }

    fn f32_columns_mut(&mut self) -> [&mut Vec<f32>; 6] {
        [
            &mut self.obs,
            &mut self.actions,
            &mut self.logp,
            &mut self.values,
            &mut self.rewards,
            &mut self.truncated_values,
        ]
    }

    /// The bool columns, in the order of [`BOOL_COLUMNS`].
    fn bool_columns(&self) -> [&Vec<bool>; 4] {
        [
            &self.active,
            &self.head_masks,
            &self.terminated,
            &self.truncated,
        ]
    }

    fn bool_columns_mut(&mut self) -> [&mut Vec<bool>; 4] {
        [
            &mut self.active,
            &mut self.head_masks,
            &mut self.terminated,
            &mut self.truncated,
        ]
    }

    fn width(&self, w: Width) -> usize {
        match w {
            Width::Obs => self.obs_dim,
            Width::Sub => self.n_sub,
            Width::Logits => self.n_logits,
            Width::One => 1,
        }
    }

    /// Steps whose actions are recorded (the last may still await its outcome).
    pub fn steps(&self) -> usize {
        self.values.len() / self.n_envs
    }

    /// Steps whose outcomes are in.
    pub fn complete_steps(&self) -> usize {
        self.rewards.len() / self.n_envs
    }

    /// Whether the last step's outcome is still to come.
    pub fn awaiting_outcome(&self) -> bool {
        self.steps() > self.complete_steps()
    }

    /// The first half of a step: the (normalised) observations acted on and what acting gave.
    pub fn push_action(&mut self, obs: &[f32], out: &ActOutput) {
        self.obs.extend_from_slice(obs);
        self.actions.extend_from_slice(&out.actions);
        self.logp.extend_from_slice(&out.logp);
        self.active.extend_from_slice(&out.active);
        self.head_masks.extend_from_slice(&out.head_masks);
        self.values.extend_from_slice(&out.values);
    }

    /// The critic values of the step awaiting its outcome (the last step's, if none waits).
    pub fn last_values(&self) -> &[f32] {
        &self.values[self.values.len().saturating_sub(self.n_envs)..]
    }

    /// The second half of a step: scaled rewards, episode ends and bootstrap values.
    pub fn push_outcome(
        &mut self,
        rewards: &[f32],
        terminated: &[bool],
        truncated: &[bool],
        truncated_values: &[f32],
    ) {
        self.rewards.extend_from_slice(rewards);
        self.terminated.extend_from_slice(terminated);
        self.truncated.extend_from_slice(truncated);
        self.truncated_values.extend_from_slice(truncated_values);
    }

    /// Empties the buffer, keeping its sizes.
    pub fn clear(&mut self) {
        let (n, o, k, l) = (self.n_envs, self.obs_dim, self.n_sub, self.n_logits);
        *self = RolloutBuffer::new(n, o, k, l);
    }

    /// Checks that every column has the length its width and half imply, and that the real
    /// values are finite; the reason names the column.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if self.n_envs == 0 || !self.values.len().is_multiple_of(self.n_envs) {
            return Err(format!(
                "rollout.values has {} entries, not a whole number of steps of {} environments",
                self.values.len(),
                self.n_envs
            ));
        }
        let (steps, complete) = (self.steps(), self.complete_steps());
        if !(complete == steps || complete + 1 == steps) {
            return Err(format!(
                "the rollout has actions for {steps} steps but outcomes for {complete}"
            ));
        }
        let expected = |c: &Column| {
            let rows = match c.2 {
                Half::Action => steps,
                Half::Outcome => complete,
            };
            rows * self.n_envs * self.width(c.1)
        };
        let f32_lengths = F32_COLUMNS.iter().zip(self.f32_columns().map(Vec::len));
        let bool_lengths = BOOL_COLUMNS.iter().zip(self.bool_columns().map(Vec::len));
        for (c, len) in f32_lengths.chain(bool_lengths) {
            if len != expected(c) {
                return Err(format!(
                    "rollout.{} has {len} entries, expected {} for {steps} steps",
                    c.0,
                    expected(c)
                ));
            }
        }
        for (c, data) in F32_COLUMNS.iter().zip(self.f32_columns()) {
            if let Some(i) = data.iter().position(|v| !v.is_finite()) {
                return Err(format!("rollout.{} element {i} is {}", c.0, data[i]));
            }
        }
        Ok(())
    }

    /// [`RolloutBuffer::validate`], and that every recorded action is one `space` can take: a
    /// whole number below its head's size for discrete heads, a log-probability of at most 0
    /// for them (the continuous ones are finite already).
    pub fn validate_for(&self, space: &ActionSpace) -> std::result::Result<(), String> {
        self.validate()?;
        let ActionSpace::Discrete(d) = space else {
            return Ok(());
        };
        if let Some((j, a, size)) = first_invalid_choice(&d.heads, &self.actions) {
            return Err(format!(
                "rollout.actions element {j} is {a}, not a choice of head {} (0..{size})",
                j % self.n_sub
            ));
        }
        if let Some(j) = self.logp.iter().position(|&logp| logp > 0.0) {
            return Err(format!(
                "rollout.logp element {j} is {}, above 0 (not a log-probability)",
                self.logp[j]
            ));
        }
        Ok(())
    }

    /// The buffer as checkpoint arrays (`rollout.NAME`, flat).
    pub fn to_arrays(&self) -> Vec<(String, Array<'_>)> {
        let f32s = F32_COLUMNS.iter().zip(self.f32_columns()).map(|(c, data)| {
            let array = Array::F32 {
                shape: vec![data.len()],
                data,
            };
            (format!("rollout.{}", c.0), array)
        });
        let bools = BOOL_COLUMNS
            .iter()
            .zip(self.bool_columns())
            .map(|(c, data)| {
                let array = Array::Bool {
                    shape: vec![data.len()],
                    data,
                };
                (format!("rollout.{}", c.0), array)
            });
        f32s.chain(bools).collect()
    }

    /// Reads the `rollout.*` arrays of `ckpt` into an empty buffer of this shape and validates
    /// them against `space`.
    pub fn load(&mut self, ckpt: &Checkpoint, path: &Path, space: &ActionSpace) -> Result<()> {
        let mut loaded = self.clone();
        loaded.clear();
        for (c, column) in F32_COLUMNS.iter().zip(loaded.f32_columns_mut()) {
            *column = ckpt
                .array(&format!("rollout.{}", c.0))
                .and_then(|a| a.to_f32(path, c.0))?;
        }
        for (c, column) in BOOL_COLUMNS.iter().zip(loaded.bool_columns_mut()) {
            *column = ckpt
                .array(&format!("rollout.{}", c.0))
                .and_then(|a| a.to_bool(path, c.0))?;
        }
        loaded
            .validate_for(space)
            .map_err(|reason| Error::Checkpoint {
                path: path.to_path_buf(),
                reason,
            })?;
        *self = loaded;
        Ok(())
    }
}
