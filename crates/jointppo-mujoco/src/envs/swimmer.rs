//! `Swimmer-v4` and `-v5`: a three-link swimmer in a viscous fluid; 2 actuators, 8
//! observations (10 with the x and y position). The two versions behave the same; v5 adds
//! `xml_file` and `frame_skip`.

use mujoco_rs::prelude::MjModel;

use super::{frame_skip, runner, skipped_positions, Registration, Runner, Version};
use crate::error::Result;
use crate::mujoco_env::{Task, VelocityNoise};
use crate::options::Options;

pub(crate) const V4: Registration = Registration {
    id: "Swimmer-v4",
    version: Version::V4,
    xml_file: "swimmer.xml",
    max_episode_steps: 1000,
    options: runner::OPTIONS,
    build,
};

pub(crate) const V5: Registration = Registration {
    id: "Swimmer-v5",
    version: Version::V5,
    ..V4
};

fn build(options: &Options, _model: &MjModel, _version: Version) -> Result<Box<dyn Task>> {
    Ok(Box::new(Runner {
        frame_skip: frame_skip(options, 4),
        reset_noise: (
            options.reset_noise_scale.unwrap_or(0.1),
            VelocityNoise::Uniform,
        ),
        skipped_positions: skipped_positions(options, 2),
        forward_reward_weight: options.forward_reward_weight.unwrap_or(1.0),
        ctrl_cost_weight: options.ctrl_cost_weight.unwrap_or(1e-4),
    }))
}
