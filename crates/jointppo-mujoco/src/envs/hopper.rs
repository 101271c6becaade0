//! `Hopper-v4` and `-v5`: a one-legged planar hopper; 3 actuators, 11 observations (12 with the
//! x position). Healthy while every `qpos[2..]`/`qvel` entry is in `(-100, 100)`, the height is
//! above 0.7 and the pitch in `(-0.2, 0.2)`. v5 adds `xml_file` and `frame_skip`, and pays no
//! healthy reward on the step that ends the episode.

use mujoco_rs::prelude::MjModel;

use super::{frame_skip, skipped_positions, Health, PlanarWalker, Registration, Version};
use crate::error::Result;
use crate::mujoco_env::Task;
use crate::options::Options;

pub(crate) const V4: Registration = Registration {
    id: "Hopper-v4",
    version: Version::V4,
    xml_file: "hopper.xml",
    max_episode_steps: 1000,
    options: &[
        "forward_reward_weight",
        "ctrl_cost_weight",
        "healthy_reward",
        "terminate_when_unhealthy",
        "healthy_state_range",
        "healthy_z_range",
        "healthy_angle_range",
        "reset_noise_scale",
        "exclude_current_positions_from_observation",
    ],
    build,
};

pub(crate) const V5: Registration = Registration {
    id: "Hopper-v5",
    version: Version::V5,
    ..V4
};

fn build(options: &Options, _model: &MjModel, version: Version) -> Result<Box<dyn Task>> {
    Ok(Box::new(PlanarWalker {
        frame_skip: frame_skip(options, 4),
        reset_noise_scale: options.reset_noise_scale.unwrap_or(5e-3),
        skipped_positions: skipped_positions(options, 1),
        forward_reward_weight: options.forward_reward_weight.unwrap_or(1.0),
        ctrl_cost_weight: options.ctrl_cost_weight.unwrap_or(1e-3),
        health: Health::new(options, 1.0, version),
        healthy_z_range: options.healthy_z_range.unwrap_or([0.7, f64::INFINITY]),
        healthy_angle_range: options.healthy_angle_range.unwrap_or([-0.2, 0.2]),
        healthy_state_range: Some(options.healthy_state_range.unwrap_or([-100.0, 100.0])),
    }))
}
