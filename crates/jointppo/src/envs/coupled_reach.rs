//! `coupled-reach`: a continuous compound-action task. Each step shows a target `t` in
//! `[-1, 1]^K`; the action `a` has effect `e_i = a_i + 0.5 * a_{i-1}` (a fixed coupling of
//! neighbouring dimensions, so the best value of one sub-action depends on the others), and the
//! reward is `exp(-mean_i (e_i - t_i)^2)`, in `(0, 1]`. The target drifts within an episode; an
//! effect far off target (`|e_i - t_i| > 3` for some `i`) terminates it (losing the rewards to
//! come), otherwise the time limit truncates it.

use serde::{Deserialize, Serialize};

use super::{from_state, to_state, Env, Step};
use crate::error::Result;
use jointppo_policy::rng::Rng;
use jointppo_policy::space::ActionSpace;

/// The `coupled-reach` environment (see the module's documentation).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CoupledReach {
    dim: usize,
    max_steps: usize,
    target: Vec<f32>,
    t: usize,
    rng: Rng,
}

impl CoupledReach {
    /// `dim` action dimensions, episodes of `max_steps`, seeded by `seed`.
    pub fn new(dim: usize, max_steps: usize, seed: u64) -> Self {
        CoupledReach {
            dim,
            max_steps,
            target: vec![0.0; dim],
            t: 0,
            rng: Rng::new(seed),
        }
    }

    /// The effect of an action: each dimension plus half of its left neighbour.
    pub fn effect(action: &[f32]) -> Vec<f32> {
        (0..action.len())
            .map(|i| action[i] + if i > 0 { 0.5 * action[i - 1] } else { 0.0 })
            .collect()
    }
}

impl Env for CoupledReach {
    fn obs_dim(&self) -> usize {
        self.dim
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous { dim: self.dim }
    }

    fn reset(&mut self) -> Vec<f32> {
        self.t = 0;
        for x in &mut self.target {
            *x = (2.0 * self.rng.uniform() - 1.0) as f32;
        }
        self.target.clone()
    }

    fn step(&mut self, action: &[f32]) -> Step {
        let effect = Self::effect(action);
        let errors: Vec<f32> = effect
            .iter()
            .zip(&self.target)
            .map(|(e, t)| e - t)
            .collect();
        let reward = (-errors.iter().map(|e| e * e).sum::<f32>() / self.dim as f32).exp();
        let terminated = errors.iter().any(|e| e.abs() > 3.0);
        self.t += 1;
        for x in &mut self.target {
            *x = (*x + 0.3 * (2.0 * self.rng.uniform() as f32 - 1.0)).clamp(-1.0, 1.0);
        }
        Step {
            obs: self.target.clone(),
            reward,
            terminated,
            truncated: !terminated && self.t >= self.max_steps,
        }
    }

    fn masks(&self) -> Vec<bool> {
        Vec::new()
    }

    fn state(&self) -> serde_json::Value {
        to_state(self)
    }

    fn restore(&mut self, state: &serde_json::Value) -> Result<()> {
        *self = from_state(state)?;
        Ok(())
    }
}
