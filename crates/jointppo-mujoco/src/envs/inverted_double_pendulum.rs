//! `InvertedDoublePendulum-v4` and `-v5`: two poles stacked on a cart; 1 actuator. The
//! observation is the cart position, the sines and cosines of the hinge angles, the
//! velocities (clipped to `±10`) and the constraint forces (clipped to `±10`): all three in v4
//! (11 observations), the cart's only in v5 (9). The reward is the alive bonus (10) minus a
//! distance penalty of the pole tip's site from `(0, 2)` and a velocity penalty of the hinges;
//! the episode terminates when the tip is at height 1 or below, and v5 pays no alive bonus on
//! that step (its `healthy_reward`). The tip position is the site's as MuJoCo computed it
//! inside the last physics substep, as Gymnasium reads `data.site_xpos`. Reset noise: uniform
//! positions and normal velocities, scale 0.1 (v5's `reset_noise_scale`).

use mujoco_rs::prelude::MjModel;

use super::{frame_skip, Registration, Version};
use crate::error::{Error, Result};
use crate::mujoco_env::{Data, Progress, Task, VelocityNoise};
use crate::options::Options;

pub(crate) const V4: Registration = Registration {
    id: "InvertedDoublePendulum-v4",
    version: Version::V4,
    xml_file: "inverted_double_pendulum.xml",
    max_episode_steps: 1000,
    options: &[],
    build,
};

pub(crate) const V5: Registration = Registration {
    id: "InvertedDoublePendulum-v5",
    version: Version::V5,
    options: &["healthy_reward", "reset_noise_scale"],
    ..V4
};

struct InvertedDoublePendulum {
    frame_skip: usize,
    reset_noise_scale: f64,
    healthy_reward: f64,
    version: Version,
}

fn build(options: &Options, model: &MjModel, version: Version) -> Result<Box<dyn Task>> {
    if model.ffi().nv < 3 || model.ffi().nsite < 1 {
        return Err(Error::option(
            "xml_file",
            "the model needs three degrees of freedom and a site at the tip",
        ));
    }
    Ok(Box::new(InvertedDoublePendulum {
        frame_skip: frame_skip(options, 5),
        reset_noise_scale: options.reset_noise_scale.unwrap_or(0.1),
        healthy_reward: options.healthy_reward.unwrap_or(10.0),
        version,
    }))
}

impl Task for InvertedDoublePendulum {
    fn frame_skip(&self) -> usize {
        self.frame_skip
    }

    fn reset_noise(&self) -> (f64, VelocityNoise) {
        (self.reset_noise_scale, VelocityNoise::Normal)
    }

    fn observe(&self, data: &Data, obs: &mut Vec<f64>) {
        let (qpos, clip) = (data.qpos(), |x: &f64| x.clamp(-10.0, 10.0));
        obs.push(qpos[0]);
        obs.extend(qpos[1..].iter().map(|q| q.sin()));
        obs.extend(qpos[1..].iter().map(|q| q.cos()));
        obs.extend(data.qvel().iter().map(clip));
        let constraint = data.qfrc_constraint();
        let constraint = match self.version {
            Version::V4 => constraint,
            Version::V5 => &constraint[..1],
        };
        obs.extend(constraint.iter().map(clip));
    }

    fn reward(&self, data: &Data, _progress: Progress, _action: &[f64]) -> (f64, bool) {
        let [x, _, y] = data.site_xpos()[0];
        let distance_penalty = 0.01 * x * x + (y - 2.0) * (y - 2.0);
        let (v1, v2) = (data.qvel()[1], data.qvel()[2]);
        let velocity_penalty = 1e-3 * v1 * v1 + 5e-3 * v2 * v2;
        let terminated = y <= 1.0;
        let alive_bonus = match self.version {
            Version::V4 => self.healthy_reward,
            Version::V5 if terminated => 0.0,
            Version::V5 => self.healthy_reward,
        };
        (
            alive_bonus - distance_penalty - velocity_penalty,
            terminated,
        )
    }
}
