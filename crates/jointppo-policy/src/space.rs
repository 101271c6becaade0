//! Action spaces: what a compound action is made of, and the layout of its masks.

use serde::{Deserialize, Serialize};

use crate::error::{check_finite, Error, Result};

/// A compound action: `n_sub()` sub-actions, each with its own log-probability.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ActionSpace {
    /// `dim` real numbers, one sub-action each (a diagonal Gaussian policy).
    Continuous {
        /// Number of real numbers in one action.
        dim: usize,
    },
    /// Several categorical heads (a masked multi-categorical policy).
    Discrete(DiscreteSpace),
}

/// Categorical heads, their masks, and when a head takes part in the action at all.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiscreteSpace {
    /// Number of choices of each head.
    pub heads: Vec<usize>,
    /// When true, head 0 picks an entity (e.g. a map cell) and the masks of the later heads are
    /// given per entity: the mask of a sample is `heads[0]` entries for head 0, then, for each
    /// entity, the entries of heads `1..` for that entity. When false, one mask entry per choice.
    #[serde(default)]
    pub autoregressive: bool,
    /// With `autoregressive`: the network gives the later heads' logits per entity too (as a
    /// per-cell network like Gym-μRTS's gridnet does), `heads[0]` entity logits followed by,
    /// for each entity, the logits of heads `1..`; the later heads read the chosen entity's.
    /// When false, one set of logits serves every entity.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub per_entity_logits: bool,
    /// Heads that only take part when an earlier head took one of some values (e.g. a move
    /// direction only matters when the action type is "move"); otherwise always active.
    #[serde(default)]
    pub active_when: Vec<HeadCondition>,
}

/// Head `head` is active only when head `if_head` took one of `values`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadCondition {
    /// The conditioned head.
    pub head: usize,
    /// The earlier head it depends on.
    pub if_head: usize,
    /// Choices of `if_head` under which `head` is active.
    pub values: Vec<usize>,
}

/// The first entry of row-major `[rows, heads]` actions that is not a choice of its head (a
/// whole number below the head's size): its index, value and head size.
pub fn first_invalid_choice(heads: &[usize], actions: &[f32]) -> Option<(usize, f32, usize)> {
    actions
        .iter()
        .zip(heads.iter().cycle())
        .enumerate()
        .find(|(_, (&a, &h))| !(a.fract() == 0.0 && (0.0..h as f32).contains(&a)))
        .map(|(i, (&a, &h))| (i, a, h))
}

impl DiscreteSpace {
    /// Number of logits the heads sample from (sum of the head sizes).
    pub fn n_logits(&self) -> usize {
        self.heads.iter().sum()
    }

    /// Number of network outputs: [`DiscreteSpace::n_logits`], or with `per_entity_logits`
    /// the entity head's logits and every entity's logits of the later heads.
    pub fn n_outputs(&self) -> usize {
        if self.per_entity_logits {
            self.mask_len()
        } else {
            self.n_logits()
        }
    }

    /// Where `entity`'s entries of heads `1..` start in a row laid out per entity (a mask row
    /// of an autoregressive space; a row of outputs with `per_entity_logits`): after the
    /// entity head's `heads[0]`, `n_logits() - heads[0]` per entity.
    pub fn entity_start(&self, entity: usize) -> usize {
        self.heads[0] + entity * (self.n_logits() - self.heads[0])
    }

    /// Where in one row of network outputs the logits of heads `1..` for `entity` start (they
    /// are contiguous, `n_logits() - heads[0]` of them).
    pub fn later_logits_start(&self, entity: usize) -> usize {
        if self.per_entity_logits {
            self.entity_start(entity)
        } else {
            self.heads[0]
        }
    }

    /// Number of mask entries per sample.
    pub fn mask_len(&self) -> usize {
        if self.autoregressive {
            self.heads[0] * (1 + self.n_logits() - self.heads[0])
        } else {
            self.n_logits()
        }
    }

    /// Offsets of each head's logits in the concatenated logits.
    pub fn offsets(&self) -> Vec<usize> {
        self.heads
            .iter()
            .scan(0, |acc, &n| {
                let start = *acc;
                *acc += n;
                Some(start)
            })
            .collect()
    }

    fn validate(&self, path: &str) -> Result<()> {
        if self.heads.is_empty() {
            return Err(Error::config(
                format!("{path}.heads"),
                "needs at least one head",
            ));
        }
        if let Some(i) = self.heads.iter().position(|&n| n == 0) {
            return Err(Error::config(
                format!("{path}.heads[{i}]"),
                "a head needs at least one choice",
            ));
        }
        if self.autoregressive && self.heads.len() < 2 {
            return Err(Error::config(
                format!("{path}.autoregressive"),
                "needs an entity head and at least one more head",
            ));
        }
        if self.per_entity_logits && !self.autoregressive {
            return Err(Error::config(
                format!("{path}.per_entity_logits"),
                "needs autoregressive = true (logits per entity of head 0)",
            ));
        }
        for (c, cond) in self.active_when.iter().enumerate() {
            let at = format!("{path}.active_when[{c}]");
            if cond.head >= self.heads.len() || cond.if_head >= cond.head {
                return Err(Error::config(
                    at,
                    format!(
                        "head {} may only depend on an earlier head (got if_head {}, {} heads)",
                        cond.head,
                        cond.if_head,
                        self.heads.len()
                    ),
                ));
            }
            if let Some(v) = cond.values.iter().find(|&&v| v >= self.heads[cond.if_head]) {
                return Err(Error::config(
                    format!("{at}.values"),
                    format!("{v} is not a choice of head {}", cond.if_head),
                ));
            }
        }
        Ok(())
    }
}

impl ActionSpace {
    /// Entries of the per-head masks a step records (0 for continuous actions).
    pub fn n_logits(&self) -> usize {
        match self {
            ActionSpace::Discrete(d) => d.n_logits(),
            ActionSpace::Continuous { .. } => 0,
        }
    }

    /// Number of sub-actions (action dimensions or heads).
    pub fn n_sub(&self) -> usize {
        match self {
            ActionSpace::Continuous { dim } => *dim,
            ActionSpace::Discrete(d) => d.heads.len(),
        }
    }

    /// Mask entries expected per sample (0 for continuous actions).
    pub fn mask_len(&self) -> usize {
        match self {
            ActionSpace::Continuous { .. } => 0,
            ActionSpace::Discrete(d) => d.mask_len(),
        }
    }

    /// Number of network outputs for the policy (means, or logits).
    pub fn n_outputs(&self) -> usize {
        match self {
            ActionSpace::Continuous { dim } => *dim,
            ActionSpace::Discrete(d) => d.n_outputs(),
        }
    }

    /// Checks row-major observations `[rows, obs_dim]` (any number of rows, at least one; finite
    /// values) and, with `check_masks`, masks `[rows, mask_len]`; returns the row count.
    pub fn rows_of(
        &self,
        obs_dim: usize,
        obs: &[f32],
        masks: &[bool],
        check_masks: bool,
    ) -> Result<usize> {
        let d = obs_dim;
        if obs.is_empty() || obs.len() % d != 0 {
            return Err(Error::arg(
                "obs",
                format!(
                    "has {} values, not a whole number of observations of obs_dim {d}",
                    obs.len()
                ),
            ));
        }
        let rows = obs.len() / d;
        let mask_len = self.mask_len();
        if check_masks && masks.len() != rows * mask_len {
            return Err(Error::arg(
                "masks",
                format!(
                    "has {} entries, expected {rows} observations x mask_len {mask_len}",
                    masks.len()
                ),
            ));
        }
        check_finite("obs", obs)?;
        Ok(rows)
    }

    /// Checks the space, reporting problems at key path `path`.
    pub fn validate(&self, path: &str) -> Result<()> {
        match self {
            ActionSpace::Continuous { dim: 0 } => {
                Err(Error::config(format!("{path}.dim"), "must be at least 1"))
            }
            ActionSpace::Continuous { .. } => Ok(()),
            ActionSpace::Discrete(d) => d.validate(path),
        }
    }
}
