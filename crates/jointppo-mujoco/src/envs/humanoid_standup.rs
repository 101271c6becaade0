//! `HumanoidStandup-v4` and `-v5`: Humanoid's body lying on the ground, rewarded for raising
//! its torso; 17 actuators, never terminates. The observation is Humanoid's (376 values in v4,
//! 348 in v5). The reward is `qpos[2]` over the physics timestep (not `dt`), minus
//! `0.1 * sum(ctrl^2)`, minus the impact cost `5e-7 * sum(cfrc_ext^2)` capped at 10, plus 1.
//!
//! v4 has no options; v5 has Gymnasium's weights and observation switches. As in Gymnasium
//! 1.2.2, v5's `uph_cost_weight` is accepted and has no effect: the height term is unweighted.

use mujoco_rs::prelude::MjModel;

use super::humanoid::{contact_cost, BodyObservation};
use super::{frame_skip, Registration, Version};
use crate::error::Result;
use crate::mujoco_env::{Data, Progress, Task, VelocityNoise};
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
        "xml_file",
        "frame_skip",
        "default_camera_config",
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

struct HumanoidStandup {
    frame_skip: usize,
    reset_noise_scale: f64,
    observation: BodyObservation,
    ctrl_cost_weight: f64,
    impact_cost_weight: f64,
    impact_cost_range: [f64; 2],
}

fn build(options: &Options, _model: &MjModel, version: Version) -> Result<Box<dyn Task>> {
    Ok(Box::new(HumanoidStandup {
        frame_skip: frame_skip(options, 5),
        reset_noise_scale: options.reset_noise_scale.unwrap_or(1e-2),
        observation: BodyObservation::new(options, version),
        ctrl_cost_weight: options.ctrl_cost_weight.unwrap_or(0.1),
        impact_cost_weight: options.impact_cost_weight.unwrap_or(5e-7),
        impact_cost_range: options
            .impact_cost_range
            .unwrap_or([f64::NEG_INFINITY, 10.0]),
    }))
}

impl Task for HumanoidStandup {
    fn frame_skip(&self) -> usize {
        self.frame_skip
    }

    fn reset_noise(&self) -> (f64, VelocityNoise) {
        (self.reset_noise_scale, VelocityNoise::Uniform)
    }

    fn reads_constraint_forces(&self) -> bool {
        true
    }

    fn observe(&self, data: &Data, obs: &mut Vec<f64>) {
        self.observation.push(data, obs);
    }

    fn reward(&self, data: &Data, _progress: Progress, _action: &[f64]) -> (f64, bool) {
        let uph = data.qpos()[2] / data.model().opt().timestep;
        let ctrl: f64 = data.ctrl().iter().map(|c| c * c).sum();
        let impact = contact_cost(data, self.impact_cost_weight, self.impact_cost_range);
        (uph - self.ctrl_cost_weight * ctrl - impact + 1.0, false)
    }
}
