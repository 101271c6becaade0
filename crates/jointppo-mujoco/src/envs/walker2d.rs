//! `Walker2d-v4` and `-v5`: a two-legged planar walker; 6 actuators, 17 observations (18 with
//! the x position). Healthy while the height is in `(0.8, 2)` and the pitch in `(-1, 1)`. v5
//! simulates `walker2d_v5.xml` (both feet with the same friction), adds `xml_file` and
//! `frame_skip`, and pays no healthy reward on the step that ends the episode.

use mujoco_rs::prelude::MjModel;

use super::{frame_skip, skipped_positions, Health, PlanarWalker, Registration, Version};
use crate::error::Result;
use crate::mujoco_env::Task;
use crate::options::Options;

pub(crate) const V4: Registration = Registration {
    id: "Walker2d-v4",
    version: Version::V4,
    xml_file: "walker2d.xml",
    max_episode_steps: 1000,
    options: &[
        "forward_reward_weight",
        "ctrl_cost_weight",
        "healthy_reward",
        "terminate_when_unhealthy",
        "healthy_z_range",
        "healthy_angle_range",
        "reset_noise_scale",
        "exclude_current_positions_from_observation",
    ],
    build,
};

pub(crate) const V5: Registration = Registration {
    id: "Walker2d-v5",
    version: Version::V5,
    xml_file: "walker2d_v5.xml",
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
        healthy_z_range: options.healthy_z_range.unwrap_or([0.8, 2.0]),
        healthy_angle_range: options.healthy_angle_range.unwrap_or([-1.0, 1.0]),
        healthy_state_range: None,
    }))
}
