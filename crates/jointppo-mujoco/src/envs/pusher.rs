//! `Pusher-v5`: a seven-joint arm pushing a cylinder to a goal on a table; 7 actuators, 23
//! observations (the arm's joint positions and velocities, then the positions of the arm's
//! tip, the cylinder and the goal). The reward is minus the cylinder's distance from the goal,
//! minus half the tip's distance from the cylinder, minus a tenth of the control cost (the
//! weights `reward_dist_weight`, `reward_near_weight`, `reward_control_weight`). Never
//! terminates; the time limit is 100 steps. `Pusher-v4` is refused, as Gymnasium 1.2.2 refuses
//! it on MuJoCo 3.
//!
//! At reset the arm starts from the model's initial pose, the goal at the origin of its slide
//! joints, the cylinder uniformly in `[-0.3, 0] x [-0.2, 0.2]` but more than 0.17 from the goal
//! (by rejection), and the arm's joint velocities get uniform noise in `±0.005`. Gymnasium has no
//! option for this; `reset_noise_scale = 0` (ours) starts from the model's initial state
//! instead, the cylinder at its initial position.

use jointppo_policy::rng::Rng;
use mujoco_rs::prelude::MjModel;

use super::reacher::norm;
use super::{body, control_cost, frame_skip, Registration, Version};
use crate::error::Result;
use crate::mujoco_env::{jitter_velocities, uniform_point, Data, Progress, Task, VelocityNoise};
use crate::options::Options;

/// Gymnasium's reason for refusing `Pusher-v4`.
pub(crate) const V4_REFUSED: (&str, &str) = (
    "Pusher-v4",
    "Gymnasium 1.2.2 supports `Pusher-v4` only on mujoco<3 (this is MuJoCo 3.17.0; see \
     https://github.com/Farama-Foundation/Gymnasium/issues/950); use Pusher-v5",
);

pub(crate) const V5: Registration = Registration {
    id: "Pusher-v5",
    version: Version::V5,
    xml_file: "pusher_v5.xml",
    max_episode_steps: 100,
    options: &[
        "reward_near_weight",
        "reward_dist_weight",
        "reward_control_weight",
    ],
    build,
};

struct Pusher {
    frame_skip: usize,
    tips_arm: usize,
    object: usize,
    goal: usize,
    reward_near_weight: f64,
    reward_dist_weight: f64,
    reward_control_weight: f64,
}

fn build(options: &Options, model: &MjModel, _version: Version) -> Result<Box<dyn Task>> {
    Ok(Box::new(Pusher {
        frame_skip: frame_skip(options, 5),
        tips_arm: body(model, "tips_arm", "xml_file")?,
        object: body(model, "object", "xml_file")?,
        goal: body(model, "goal", "xml_file")?,
        reward_near_weight: options.reward_near_weight.unwrap_or(0.5),
        reward_dist_weight: options.reward_dist_weight.unwrap_or(1.0),
        reward_control_weight: options.reward_control_weight.unwrap_or(0.1),
    }))
}

impl Pusher {
    /// The distance between the positions of bodies `a` and `b`.
    fn distance(data: &Data, a: usize, b: usize) -> f64 {
        let (a, b) = (data.xpos()[a], data.xpos()[b]);
        norm(&[a[0] - b[0], a[1] - b[1], a[2] - b[2]])
    }
}

impl Task for Pusher {
    fn frame_skip(&self) -> usize {
        self.frame_skip
    }

    fn reset_noise(&self) -> (f64, VelocityNoise) {
        (0.0, VelocityNoise::Uniform)
    }

    fn randomise(&self, rng: &mut Rng, qpos: &mut [f64], qvel: &mut [f64]) {
        let cylinder = uniform_point(rng, [[-0.3, 0.0], [-0.2, 0.2]], |c| norm(c) > 0.17);
        let n = qpos.len();
        qpos[n - 4..n - 2].copy_from_slice(&cylinder);
        qpos[n - 2..].fill(0.0);
        jitter_velocities(rng, qvel, 4);
    }

    fn observe(&self, data: &Data, obs: &mut Vec<f64>) {
        obs.extend_from_slice(&data.qpos()[..7]);
        obs.extend_from_slice(&data.qvel()[..7]);
        for body in [self.tips_arm, self.object, self.goal] {
            obs.extend_from_slice(&data.xpos()[body]);
        }
    }

    fn reward(&self, data: &Data, _progress: Progress, action: &[f64]) -> (f64, bool) {
        let near = -Self::distance(data, self.object, self.tips_arm) * self.reward_near_weight;
        let dist = -Self::distance(data, self.object, self.goal) * self.reward_dist_weight;
        let ctrl = -control_cost(1.0, action) * self.reward_control_weight;
        (dist + ctrl + near, false)
    }
}
