//! `HumanoidStandup-v4` and `-v5`: Humanoid's body lying on the ground, rewarded for raising
//! its torso; 17 actuators, never terminates. The observation is Humanoid's (376 values in v4,
//! 348 in v5). The reward is `qpos[2]` over the physics timestep (not `dt`), minus
//! `0.1 * sum(ctrl^2)`, minus the impact cost `5e-7 * sum(cfrc_ext^2)` capped at 10, plus 1.
//!
//! v4 has no options; v5 has Gymnasium's weights and observation switches. As in Gymnasium
//! 1.2.2, v5's `uph_cost_weight` is accepted and has no effect: the height term is unweighted.

use mujoco_rs::prelude::MjModel;

use super::humanoid::{BodyObservation, Goal, Humanoid};
use super::{frame_skip, Registration, Version};
use crate::error::Result;
use crate::mujoco_env::Task;
use crate::options::Options;

pub(crate) const V4: Registration = Registration {
    id: "HumanoidStandup-v4",
    version: Version::V4,
    xml_file: "humanoidstandup.xml",
    max_episode_steps: 1000,
    options: &[],
    build,
};

pub(crate) const V5: Registration = Registration {
    id: "HumanoidStandup-v5",
    version: Version::V5,
    options: &[
        "uph_cost_weight",
        "ctrl_cost_weight",
        "impact_cost_weight",
        "impact_cost_range",
        "reset_noise_scale",
        "exclude_current_positions_from_observation",
        "include_cinert_in_observation",
        "include_cvel_in_observation",
        "include_qfrc_actuator_in_observation",
        "include_cfrc_ext_in_observation",
    ],
    ..V4
};

fn build(options: &Options, _model: &MjModel, version: Version) -> Result<Box<dyn Task>> {
    Ok(Box::new(Humanoid {
        frame_skip: frame_skip(options, 5),
        reset_noise_scale: options.reset_noise_scale.unwrap_or(1e-2),
        observation: BodyObservation::new(options, version),
        ctrl_cost_weight: options.ctrl_cost_weight.unwrap_or(0.1),
        goal: Goal::StandUp {
            impact_cost: (
                options.impact_cost_weight.unwrap_or(5e-7),
                options
                    .impact_cost_range
                    .unwrap_or([f64::NEG_INFINITY, 10.0]),
            ),
        },
    }))
}
