//! The columns a step of experience records, defined once: what acting gives and what the
//! environment returns, per `(step, environment)` row. The rollout buffer holds them (with the
//! critic's two columns beside) and writes them to checkpoints as `rollout.NAME`; a segment
//! carries them on the wire under the same names. Both iterate the lists here.

use crate::torch::policy::ActOutput;

/// Values per `(step, environment)` row of a column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Width {
    /// One observation.
    Obs,
    /// One per sub-action.
    Sub,
    /// One per entry of the heads' masks (none for continuous actions).
    Logits,
    /// One.
    One,
}

/// Which half of a step fills a column: acting, or the environment's outcome.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Half {
    /// Filled by `act`.
    Action,
    /// Filled by `observe`.
    Outcome,
}

/// A column: its name, its width and the half of a step that fills it.
#[derive(Clone, Copy, Debug)]
pub struct Column {
    /// Its name in checkpoints (under `rollout.`) and on the wire.
    pub name: &'static str,
    /// Values per row.
    pub width: Width,
    /// The half of a step that fills it.
    pub half: Half,
}

impl Column {
    /// The column `name`, `width` values a row, filled by `half`.
    pub const fn new(name: &'static str, width: Width, half: Half) -> Column {
        Column { name, width, half }
    }
}

/// The sizes that turn a [`Width`] into a number of values.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Widths {
    /// Length of one observation.
    pub obs_dim: usize,
    /// Sub-actions per action.
    pub n_sub: usize,
    /// Entries of the heads' masks (0 for continuous actions).
    pub n_logits: usize,
}

impl Widths {
    /// Values per row of a column of width `w`.
    pub fn of(&self, w: Width) -> usize {
        match w {
            Width::Obs => self.obs_dim,
            Width::Sub => self.n_sub,
            Width::Logits => self.n_logits,
            Width::One => 1,
        }
    }
}

/// What steps record of every environment, column by column, time-major: `[T, N, width]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepColumns {
    /// `[T, N, obs_dim]`: raw in a segment, normalised as the policy saw them in a rollout.
    pub obs: Vec<f32>,
    /// `[T, N, n_sub]`; discrete choices as whole numbers.
    pub actions: Vec<f32>,
    /// `[T, N, n_sub]`: the behaviour policy's log-probability of each sub-action.
    pub logp: Vec<f32>,
    /// `[T, N]`: raw in a segment, scaled in a rollout.
    pub rewards: Vec<f32>,
    /// `[T, N, n_sub]`: whether each sub-action took part.
    pub active: Vec<bool>,
    /// `[T, N, n_logits]`: the mask each head chose under (empty for continuous actions).
    pub head_masks: Vec<bool>,
    /// `[T, N]`: the episode reached a terminal state.
    pub terminated: Vec<bool>,
    /// `[T, N]`: the time limit cut the episode.
    pub truncated: Vec<bool>,
}

impl StepColumns {
    /// The real-valued columns, in the order of [`StepColumns::f32s`].
    pub const F32: [Column; 4] = [
        Column::new("obs", Width::Obs, Half::Action),
        Column::new("actions", Width::Sub, Half::Action),
        Column::new("logp", Width::Sub, Half::Action),
        Column::new("rewards", Width::One, Half::Outcome),
    ];

    /// The boolean columns, in the order of [`StepColumns::bools`].
    pub const BOOL: [Column; 4] = [
        Column::new("active", Width::Sub, Half::Action),
        Column::new("head_masks", Width::Logits, Half::Action),
        Column::new("terminated", Width::One, Half::Outcome),
        Column::new("truncated", Width::One, Half::Outcome),
    ];

    /// The real-valued columns' data.
    pub fn f32s(&self) -> [&Vec<f32>; 4] {
        [&self.obs, &self.actions, &self.logp, &self.rewards]
    }

    /// The real-valued columns' data, to fill.
    pub fn f32s_mut(&mut self) -> [&mut Vec<f32>; 4] {
        [
            &mut self.obs,
            &mut self.actions,
            &mut self.logp,
            &mut self.rewards,
        ]
    }

    /// The boolean columns' data.
    pub fn bools(&self) -> [&Vec<bool>; 4] {
        [
            &self.active,
            &self.head_masks,
            &self.terminated,
            &self.truncated,
        ]
    }

    /// The boolean columns' data, to fill.
    pub fn bools_mut(&mut self) -> [&mut Vec<bool>; 4] {
        [
            &mut self.active,
            &mut self.head_masks,
            &mut self.terminated,
            &mut self.truncated,
        ]
    }

    /// The first half of a step: the observations acted on and what acting gave.
    pub fn push_action(&mut self, obs: &[f32], out: &ActOutput) {
        self.obs.extend_from_slice(obs);
        self.actions.extend_from_slice(&out.actions);
        self.logp.extend_from_slice(&out.logp);
        self.active.extend_from_slice(&out.active);
        self.head_masks.extend_from_slice(&out.head_masks);
    }

    /// The second half of a step: rewards and episode ends.
    pub fn push_outcome(&mut self, rewards: &[f32], terminated: &[bool], truncated: &[bool]) {
        self.rewards.extend_from_slice(rewards);
        self.terminated.extend_from_slice(terminated);
        self.truncated.extend_from_slice(truncated);
    }

    /// Appends step `t` of `from`, whose steps are `n` environments of these `widths`.
    pub fn push_step_of(&mut self, from: &StepColumns, t: usize, n: usize, widths: Widths) {
        let rows = |w: Width| {
            let per_step = n * widths.of(w);
            t * per_step..(t + 1) * per_step
        };
        for ((c, to), data) in Self::F32.iter().zip(self.f32s_mut()).zip(from.f32s()) {
            to.extend_from_slice(&data[rows(c.width)]);
        }
        for ((c, to), data) in Self::BOOL.iter().zip(self.bools_mut()).zip(from.bools()) {
            to.extend_from_slice(&data[rows(c.width)]);
        }
    }
}
