//! A planar robot rewarded for forward speed and for staying healthy (upright, at a healthy
//! height), minus the control cost; an unhealthy state ends the episode (Hopper, Walker2d).
//! Its observation clips the velocities to `±10`.

use super::{control_cost, inside, push_joint_state, Health};
use crate::mujoco_env::{Data, Progress, Task, VelocityNoise};

pub(crate) struct PlanarWalker {
    pub frame_skip: usize,
    pub reset_noise_scale: f64,
    pub skipped_positions: usize,
    pub forward_reward_weight: f64,
    pub ctrl_cost_weight: f64,
    pub health: Health,
    /// Height of the torso (`qpos[1]`).
    pub healthy_z_range: [f64; 2],
    /// Pitch of the torso (`qpos[2]`).
    pub healthy_angle_range: [f64; 2],
    /// Hopper only: the range of every `qpos[2..]` and `qvel` entry.
    pub healthy_state_range: Option<[f64; 2]>,
}

impl PlanarWalker {
    fn is_healthy(&self, data: &Data) -> bool {
        let qpos = data.qpos();
        let state_ok = self.healthy_state_range.is_none_or(|range| {
            qpos[2..]
                .iter()
                .chain(data.qvel())
                .all(|&x| inside(range, x))
        });
        state_ok
            && inside(self.healthy_z_range, qpos[1])
            && inside(self.healthy_angle_range, qpos[2])
    }
}

impl Task for PlanarWalker {
    fn frame_skip(&self) -> usize {
        self.frame_skip
    }

    fn reset_noise(&self) -> (f64, VelocityNoise) {
        (self.reset_noise_scale, VelocityNoise::Uniform)
    }

    fn progress(&self, data: &Data) -> f64 {
        data.qpos()[0]
    }

    fn observe(&self, data: &Data, obs: &mut Vec<f64>) {
        push_joint_state(data, self.skipped_positions, Some(10.0), obs);
    }

    fn reward(&self, data: &Data, progress: Progress, action: &[f64]) -> (f64, bool) {
        let (healthy_reward, terminated) = self.health.outcome(self.is_healthy(data));
        let rewards = self.forward_reward_weight * progress.velocity() + healthy_reward;
        (
            rewards - control_cost(self.ctrl_cost_weight, action),
            terminated,
        )
    }
}
