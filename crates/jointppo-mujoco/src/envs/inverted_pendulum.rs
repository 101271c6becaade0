//! `InvertedPendulum-v4` and `-v5`: a pole on a cart; 1 actuator, 4 observations (`qpos`,
//! `qvel`). The episode terminates when the observation is not finite or the pole leans more
//! than 0.2 rad. v4 pays 1 every step; v5 pays 1 only while not terminated and has options.
//! The reset noise is uniform in `±0.01` (v5's `reset_noise_scale`).

use mujoco_rs::prelude::MjModel;

use super::{frame_skip, Registration, Version};
use crate::error::{Error, Result};
use crate::mujoco_env::{Data, Progress, Task, VelocityNoise};
use crate::options::Options;

pub(crate) const V4: Registration = Registration {
    id: "InvertedPendulum-v4",
    version: Version::V4,
    xml_file: "inverted_pendulum.xml",
    max_episode_steps: 1000,
    options: &[],
    build,
};

pub(crate) const V5: Registration = Registration {
    id: "InvertedPendulum-v5",
    version: Version::V5,
    options: &["reset_noise_scale"],
    ..V4
};

struct InvertedPendulum {
    frame_skip: usize,
    reset_noise_scale: f64,
    version: Version,
}

fn build(options: &Options, model: &MjModel, version: Version) -> Result<Box<dyn Task>> {
    if model.ffi().nq < 2 {
        return Err(Error::option(
            "xml_file",
            "the model needs a cart and a hinge",
        ));
    }
    Ok(Box::new(InvertedPendulum {
        frame_skip: frame_skip(options, 2),
        reset_noise_scale: options.reset_noise_scale.unwrap_or(0.01),
        version,
    }))
}

impl Task for InvertedPendulum {
    fn frame_skip(&self) -> usize {
        self.frame_skip
    }

    fn reset_noise(&self) -> (f64, VelocityNoise) {
        (self.reset_noise_scale, VelocityNoise::Uniform)
    }

    fn observe(&self, data: &Data, obs: &mut Vec<f64>) {
        obs.extend_from_slice(data.qpos());
        obs.extend_from_slice(data.qvel());
    }

    fn reward(&self, data: &Data, _progress: Progress, _action: &[f64]) -> (f64, bool) {
        let (qpos, qvel) = (data.qpos(), data.qvel());
        let finite = qpos.iter().chain(qvel).all(|x| x.is_finite());
        let terminated = !finite || qpos[1].abs() > 0.2;
        let reward = match self.version {
            Version::V4 => 1.0,
            Version::V5 => f64::from(u8::from(!terminated)),
        };
        (reward, terminated)
    }
}
