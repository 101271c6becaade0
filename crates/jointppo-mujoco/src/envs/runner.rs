//! A task that never terminates, rewarded for forward speed minus the control cost
//! (HalfCheetah, Swimmer).

use super::{control_cost, push_joint_state};
use crate::mujoco_env::{Data, Progress, Task, VelocityNoise};

/// The options of a runner: Gymnasium's HalfCheetah and Swimmer keyword arguments.
pub(crate) const OPTIONS: &[&str] = &[
    "forward_reward_weight",
    "ctrl_cost_weight",
    "reset_noise_scale",
    "exclude_current_positions_from_observation",
];

pub(crate) struct Runner {
    pub frame_skip: usize,
    pub reset_noise: (f64, VelocityNoise),
    pub skipped_positions: usize,
    pub forward_reward_weight: f64,
    pub ctrl_cost_weight: f64,
}

impl Task for Runner {
    fn frame_skip(&self) -> usize {
        self.frame_skip
    }

    fn reset_noise(&self) -> (f64, VelocityNoise) {
        self.reset_noise
    }

    fn progress(&self, data: &Data) -> f64 {
        data.qpos()[0]
    }

    fn observe(&self, data: &Data, obs: &mut Vec<f64>) {
        push_joint_state(data, self.skipped_positions, None, obs);
    }

    fn reward(&self, _data: &Data, progress: Progress, action: &[f64]) -> (f64, bool) {
        let forward = self.forward_reward_weight * progress.velocity();
        (forward - control_cost(self.ctrl_cost_weight, action), false)
    }
}
