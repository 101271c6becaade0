//! The running episode of each environment: its return and length so far, and the episodes
//! that a step ends. The agent, the asynchronous sampler and evaluation all keep this count.

use serde::{Deserialize, Serialize};

/// An episode that ended: its environment, undiscounted return and length in steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Episode {
    /// Index of the environment it ran in.
    pub env: usize,
    /// Undiscounted return (sum of raw rewards).
    pub ret: f64,
    /// Length, in steps.
    pub length: u64,
}

/// Per environment: the return and length of the running episode.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeTracker {
    running_return: Vec<f64>,
    running_length: Vec<u64>,
}

impl EpisodeTracker {
    /// A tracker of `n_envs` environments, no episode running yet.
    pub fn new(n_envs: usize) -> Self {
        EpisodeTracker {
            running_return: vec![0.0; n_envs],
            running_length: vec![0; n_envs],
        }
    }

    /// Environments tracked.
    pub fn len(&self) -> usize {
        self.running_return.len()
    }

    /// True when no environment is tracked.
    pub fn is_empty(&self) -> bool {
        self.running_return.is_empty()
    }

    /// Adds one step of every environment; returns the episodes it ended (terminated or
    /// truncated), in environment order, and starts new ones there.
    pub fn step(
        &mut self,
        rewards: &[f32],
        terminated: &[bool],
        truncated: &[bool],
    ) -> Vec<Episode> {
        let mut ended = Vec::new();
        for env in 0..self.len() {
            self.running_return[env] += rewards[env] as f64;
            self.running_length[env] += 1;
            if terminated[env] || truncated[env] {
                ended.push(Episode {
                    env,
                    ret: self.running_return[env],
                    length: self.running_length[env],
                });
                self.running_return[env] = 0.0;
                self.running_length[env] = 0;
            }
        }
        ended
    }

    /// Whether it tracks `n_envs` environments with finite returns (a loaded one is checked).
    pub fn fits(&self, n_envs: usize) -> bool {
        self.running_return.len() == n_envs
            && self.running_length.len() == n_envs
            && self.running_return.iter().all(|r| r.is_finite())
    }
}
