//! The rollout buffer: `T` steps of `N` environments, time-major, as the learner reads them.
//!
//! Its columns are the steps' ([`StepColumns`], the ones a segment carries too) and the
//! critic's two; it owns what acting and observing add to them, which arrays of a checkpoint
//! hold them (`rollout.*`), and the checks a loaded one must pass. A step is added in
//! two halves, [`RolloutBuffer::push_action`] then [`RolloutBuffer::push_outcome`], so a buffer
//! may hold one step more of the first half than of the second (an `act` awaiting `observe`).

use std::path::Path;

use jointppo_policy::container::{Array, Checkpoint};
use jointppo_policy::space::{first_invalid_choice, ActionSpace};

use super::columns::{Column, Half, StepColumns, Width, Widths};
use crate::error::{Error, Result};
use crate::torch::policy::ActOutput;

/// One rollout of `T` steps of `N` environments, time-major, as the update reads it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RolloutBuffer {
    /// Number of environments (`N`).
    pub n_envs: usize,
    /// The sizes of a row's columns.
    pub widths: Widths,
    /// What acting and the environments gave: observations normalised as the policy saw them,
    /// rewards scaled.
    pub columns: StepColumns,
    /// `[T, N]` the critic's values at acting time.
    pub values: Vec<f32>,
    /// `[T, N]`: the value of the final observation of a truncated step (else the step's own).
    pub truncated_values: Vec<f32>,
    /// `[T, N]`: each sample's weight in the policy loss ([`super::proximal`]); empty, every
    /// weight 1, but for an asynchronous batch re-based on its proximal policy. Not kept in
    /// checkpoints: only the agent's own rollout is.
    pub sample_weights: Vec<f32>,
}

/// The critic's columns, beside the [`StepColumns`]: a rollout's, not a segment's.
const CRITIC_COLUMNS: [Column; 2] = [
    Column::new("values", Width::One, Half::Action),
    Column::new("truncated_values", Width::One, Half::Outcome),
];

impl RolloutBuffer {
    /// An empty buffer for these sizes.
    pub fn new(n_envs: usize, widths: Widths) -> Self {
        RolloutBuffer {
            n_envs,
            widths,
            ..Default::default()
        }
    }

    /// Every real-valued column with its data: the steps' and the critic's.
    fn f32_columns(&self) -> impl Iterator<Item = (&Column, &Vec<f32>)> {
        let critic = CRITIC_COLUMNS
            .iter()
            .zip([&self.values, &self.truncated_values]);
        StepColumns::F32
            .iter()
            .zip(self.columns.f32s())
            .chain(critic)
    }

    /// Every boolean column with its data.
    fn bool_columns(&self) -> impl Iterator<Item = (&Column, &Vec<bool>)> {
        StepColumns::BOOL.iter().zip(self.columns.bools())
    }

    /// Steps whose actions are recorded (the last may still await its outcome).
    pub fn steps(&self) -> usize {
        self.values.len() / self.n_envs
    }

    /// Steps whose outcomes are in.
    pub fn complete_steps(&self) -> usize {
        self.columns.rewards.len() / self.n_envs
    }

    /// Whether the last step's outcome is still to come.
    pub fn awaiting_outcome(&self) -> bool {
        self.steps() > self.complete_steps()
    }

    /// The first half of a step: the (normalised) observations acted on and what acting gave.
    pub fn push_action(&mut self, obs: &[f32], out: &ActOutput) {
        self.columns.push_action(obs, out);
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
        self.columns.push_outcome(rewards, terminated, truncated);
        self.truncated_values.extend_from_slice(truncated_values);
    }

    /// Empties the buffer, keeping its sizes.
    pub fn clear(&mut self) {
        *self = RolloutBuffer::new(self.n_envs, self.widths);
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
            let rows = match c.half {
                Half::Action => steps,
                Half::Outcome => complete,
            };
            rows * self.n_envs * self.widths.of(c.width)
        };
        let f32_lengths = self.f32_columns().map(|(c, data)| (c, data.len()));
        let bool_lengths = self.bool_columns().map(|(c, data)| (c, data.len()));
        for (c, len) in f32_lengths.chain(bool_lengths) {
            if len != expected(c) {
                return Err(format!(
                    "rollout.{} has {len} entries, expected {} for {steps} steps",
                    c.name,
                    expected(c)
                ));
            }
        }
        for (c, data) in self.f32_columns() {
            if let Some(i) = data.iter().position(|v| !v.is_finite()) {
                return Err(format!("rollout.{} element {i} is {}", c.name, data[i]));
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
        let c = &self.columns;
        if let Some((j, a, size)) = first_invalid_choice(&d.heads, &c.actions) {
            return Err(format!(
                "rollout.actions element {j} is {a}, not a choice of head {} (0..{size})",
                j % self.widths.n_sub
            ));
        }
        if let Some(j) = c.logp.iter().position(|&logp| logp > 0.0) {
            return Err(format!(
                "rollout.logp element {j} is {}, above 0 (not a log-probability)",
                c.logp[j]
            ));
        }
        Ok(())
    }

    /// The buffer as checkpoint arrays (`rollout.NAME`, flat).
    pub fn to_arrays(&self) -> Vec<(String, Array<'_>)> {
        let f32s = self.f32_columns().map(|(c, data)| {
            let array = Array::F32 {
                shape: vec![data.len()],
                data,
            };
            (format!("rollout.{}", c.name), array)
        });
        let bools = self.bool_columns().map(|(c, data)| {
            let array = Array::Bool {
                shape: vec![data.len()],
                data,
            };
            (format!("rollout.{}", c.name), array)
        });
        f32s.chain(bools).collect()
    }

    /// Reads the `rollout.*` arrays of `ckpt` into an empty buffer of this shape and validates
    /// them against `space`.
    pub fn load(&mut self, ckpt: &Checkpoint, path: &Path, space: &ActionSpace) -> Result<()> {
        let mut loaded = RolloutBuffer::new(self.n_envs, self.widths);
        let f32s = loaded.columns.f32s_mut().into_iter().zip(&StepColumns::F32);
        let critic = [&mut loaded.values, &mut loaded.truncated_values];
        for (column, c) in f32s.chain(critic.into_iter().zip(&CRITIC_COLUMNS)) {
            *column = ckpt
                .array(&format!("rollout.{}", c.name))
                .and_then(|a| a.to_f32(path, c.name))?;
        }
        for (column, c) in loaded
            .columns
            .bools_mut()
            .into_iter()
            .zip(&StepColumns::BOOL)
        {
            *column = ckpt
                .array(&format!("rollout.{}", c.name))
                .and_then(|a| a.to_bool(path, c.name))?;
        }
        loaded
            .validate_for(space)
            .map_err(|reason| Error::checkpoint(path, reason))?;
        *self = loaded;
        Ok(())
    }
}
