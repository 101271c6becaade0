//! `Reacher-v4` and `-v5`: a two-link arm in the plane reaching for a target; 2 actuators.
//! The observation is the cosines and sines of the two joint angles, the target's position
//! (`qpos[2..]`), the joint velocities and the fingertip's offset from the target: 3D in v4
//! (11 observations), x and y in v5 (10). The reward is minus the fingertip's distance minus
//! the control cost; v4 measures the distance before the step (as Gymnasium's `Reacher-v4`
//! does), v5 after it, weighted (`reward_dist_weight`, `reward_control_weight`). Never
//! terminates; the time limit is 50 steps.
//!
//! At reset the joints get uniform noise in `±0.1`, the target a position drawn uniformly in
//! the disk of radius 0.2 (by rejection from the square), the joint velocities uniform noise in
//! `±0.005`. Gymnasium has no option for this; `reset_noise_scale = 0` (ours) starts from the
//! model's initial state instead, the target at its initial position.

use mujoco_rs::prelude::MjModel;

use super::{body, control_cost, frame_skip, Registration, Version};
use crate::error::Result;
use crate::mujoco_env::{
    add_uniform, jitter_velocities, uniform_point, Data, Progress, Task, VelocityNoise,
};
use crate::options::Options;
use jointppo_policy::rng::Rng;

pub(crate) const V4: Registration = Registration {
    id: "Reacher-v4",
    version: Version::V4,
    xml_file: "reacher.xml",
    max_episode_steps: 50,
    options: &[],
    build,
};

pub(crate) const V5: Registration = Registration {
    id: "Reacher-v5",
    version: Version::V5,
    options: &["reward_dist_weight", "reward_control_weight"],
    ..V4
};

struct Reacher {
    frame_skip: usize,
    fingertip: usize,
    target: usize,
    reward_dist_weight: f64,
    reward_control_weight: f64,
    version: Version,
}

fn build(options: &Options, model: &MjModel, version: Version) -> Result<Box<dyn Task>> {
    Ok(Box::new(Reacher {
        frame_skip: frame_skip(options, 2),
        fingertip: body(model, "fingertip", "xml_file")?,
        target: body(model, "target", "xml_file")?,
        reward_dist_weight: options.reward_dist_weight.unwrap_or(1.0),
        reward_control_weight: options.reward_control_weight.unwrap_or(1.0),
        version,
    }))
}

impl Reacher {
    /// The fingertip's position minus the target's.
    fn offset(&self, data: &Data) -> [f64; 3] {
        let (tip, target) = (data.xpos()[self.fingertip], data.xpos()[self.target]);
        [tip[0] - target[0], tip[1] - target[1], tip[2] - target[2]]
    }
}

/// The Euclidean norm.
pub(crate) fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

impl Task for Reacher {
    fn frame_skip(&self) -> usize {
        self.frame_skip
    }

    fn reset_noise(&self) -> (f64, VelocityNoise) {
        (0.0, VelocityNoise::Uniform)
    }

    fn randomise(&self, rng: &mut Rng, qpos: &mut [f64], qvel: &mut [f64]) {
        add_uniform(rng, 0.1, qpos);
        let goal = uniform_point(rng, [[-0.2, 0.2]; 2], |goal| norm(goal) < 0.2);
        let n = qpos.len();
        qpos[n - 2..].copy_from_slice(&goal);
        jitter_velocities(rng, qvel, 2);
    }

    /// v4 rewards the distance before the step: the reward's distance term, kept from the end
    /// of the previous step (or the reset).
    fn progress(&self, data: &Data) -> f64 {
        match self.version {
            Version::V4 => -norm(&self.offset(data)),
            Version::V5 => 0.0,
        }
    }

    fn observe(&self, data: &Data, obs: &mut Vec<f64>) {
        let qpos = data.qpos();
        obs.extend(qpos[..2].iter().map(|q| q.cos()));
        obs.extend(qpos[..2].iter().map(|q| q.sin()));
        obs.extend_from_slice(&qpos[2..]);
        obs.extend_from_slice(&data.qvel()[..2]);
        let offset = self.offset(data);
        obs.extend_from_slice(match self.version {
            Version::V4 => &offset,
            Version::V5 => &offset[..2],
        });
    }

    fn reward(&self, data: &Data, progress: Progress, action: &[f64]) -> (f64, bool) {
        let reward = match self.version {
            Version::V4 => progress.before + -control_cost(1.0, action),
            Version::V5 => {
                -norm(&self.offset(data)) * self.reward_dist_weight
                    + -control_cost(1.0, action) * self.reward_control_weight
            }
        };
        (reward, false)
    }
}
