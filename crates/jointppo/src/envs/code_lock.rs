//! `code-lock`: a discrete compound-action task with autoregressive masks and a conditional
//! head. Each step shows `E` entity slots (present or not, of kind 0, 1 or 2, worth 1 or 2) and
//! a code `c`. The action is (entity, operation, argument):
//! - the entity must be present (head 0 mask) and its worth scales the reward;
//! - operation `(k + 2) % 3` is illegal for an entity of kind `k` (per-entity mask), and only
//!   operation `k` pays;
//! - the argument head is active only for operation 1, and then must equal `(c + entity) % A`,
//!   or the step costs instead of paying.
//!
//! So the best operation depends on the chosen entity and the argument on both: the sub-actions
//! are correlated. An episode ends by its time limit (truncated).

use serde::{Deserialize, Serialize};

use super::{from_state, to_state, Env, Step};
use crate::error::Result;
use jointppo_policy::rng::Rng;
use jointppo_policy::space::{ActionSpace, DiscreteSpace, HeadCondition};

const KINDS: usize = 3;

/// The `code-lock` environment (see the module's documentation).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CodeLock {
    entities: usize,
    args: usize,
    max_steps: usize,
    present: Vec<bool>,
    kind: Vec<usize>,
    worth: Vec<f32>,
    code: usize,
    t: usize,
    rng: Rng,
}

impl CodeLock {
    /// `entities` slots, `args` argument choices, episodes of `max_steps`, seeded by `seed`.
    pub fn new(entities: usize, args: usize, max_steps: usize, seed: u64) -> Self {
        CodeLock {
            entities,
            args,
            max_steps,
            present: vec![false; entities],
            kind: vec![0; entities],
            worth: vec![1.0; entities],
            code: 0,
            t: 0,
            rng: Rng::new(seed),
        }
    }

    fn draw(&mut self) {
        for e in 0..self.entities {
            self.present[e] = self.rng.uniform() < 0.7;
            self.kind[e] = self.rng.below(KINDS);
            self.worth[e] = if self.rng.uniform() < 0.5 { 1.0 } else { 2.0 };
        }
        if !self.present.iter().any(|&p| p) {
            let e = self.rng.below(self.entities);
            self.present[e] = true;
        }
        self.code = self.rng.below(self.args);
    }

    fn observe(&self) -> Vec<f32> {
        let mut obs = Vec::with_capacity(self.obs_dim());
        for e in 0..self.entities {
            obs.push(self.present[e] as u8 as f32);
            obs.extend((0..KINDS).map(|k| (self.present[e] && self.kind[e] == k) as u8 as f32));
            obs.push(if self.present[e] {
                self.worth[e] - 1.0
            } else {
                0.0
            });
        }
        obs.extend((0..self.args).map(|a| (a == self.code) as u8 as f32));
        obs
    }

    /// Reward of (entity, operation, argument) in the current state.
    pub fn reward(&self, entity: usize, op: usize, arg: usize) -> f32 {
        if entity >= self.entities || !self.present[entity] || op != self.kind[entity] {
            return 0.0;
        }
        if op == 1 && arg != (self.code + entity) % self.args {
            return -self.worth[entity];
        }
        self.worth[entity]
    }
}

impl Env for CodeLock {
    fn obs_dim(&self) -> usize {
        self.entities * (2 + KINDS) + self.args
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Discrete(DiscreteSpace {
            heads: vec![self.entities, KINDS, self.args],
            autoregressive: true,
            per_entity_logits: false,
            active_when: vec![HeadCondition {
                head: 2,
                if_head: 1,
                values: vec![1],
            }],
        })
    }

    fn reset(&mut self) -> Vec<f32> {
        self.t = 0;
        self.draw();
        self.observe()
    }

    fn step(&mut self, action: &[f32]) -> Step {
        let pick = |i: usize| action.get(i).map_or(0, |&a| a.max(0.0) as usize);
        let reward = self.reward(pick(0), pick(1), pick(2));
        self.t += 1;
        self.draw();
        Step {
            obs: self.observe(),
            reward,
            terminated: false,
            truncated: self.t >= self.max_steps,
        }
    }

    fn masks(&self) -> Vec<bool> {
        let mut masks = self.present.clone();
        for e in 0..self.entities {
            masks.extend((0..KINDS).map(|op| self.present[e] && op != (self.kind[e] + 2) % KINDS));
            masks.extend((0..self.args).map(|_| self.present[e]));
        }
        masks
    }

    fn state(&self) -> serde_json::Value {
        to_state(self)
    }

    fn restore(&mut self, state: &serde_json::Value) -> Result<()> {
        *self = from_state(state)?;
        Ok(())
    }
}
