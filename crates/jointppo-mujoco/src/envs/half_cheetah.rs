//! `HalfCheetah-v4` and `-v5`: a planar cheetah; 6 actuators, 17 observations (18 with the x
//! position). The two versions behave the same; v5 adds `xml_file` and `frame_skip`.

use mujoco_rs::prelude::MjModel;

use super::{frame_skip, runner, skipped_positions, Registration, Runner, Version};
use crate::error::Result;
use crate::mujoco_env::{Task, VelocityNoise};
use crate::options::Options;

pub(crate) const V4: Registration = Registration {
    id: "HalfCheetah-v4",
    version: Version::V4,
    xml_file: "half_cheetah.xml",
    max_episode_steps: 1000,
    options: runner::OPTIONS,
    build,
};

pub(crate) const V5: Registration = Registration {
    id: "HalfCheetah-v5",
    version: Version::V5,
    ..V4
};

fn build(options: &Options, _model: &MjModel, _version: Version) -> Result<Box<dyn Task>> {
    Ok(Box::new(Runner {
        frame_skip: frame_skip(options, 5),
        reset_noise: (
            options.reset_noise_scale.unwrap_or(0.1),
            VelocityNoise::Normal,
        ),
        skipped_positions: skipped_positions(options, 1),
        forward_reward_weight: options.forward_reward_weight.unwrap_or(1.0),
        ctrl_cost_weight: options.ctrl_cost_weight.unwrap_or(0.1),
    }))
}
