//! `Humanoid-v4` and `-v5`: a 3D humanoid; 17 actuators. Its body and observation are also
//! HumanoidStandup's. The observation is the joint state, then the bodies' com-based inertia
//! and velocity, the actuator forces and the external contact forces: 376 values in v4 (378
//! with the x and y position); v5 leaves out the world body's rows and the free joint's
//! actuator forces (348), and each part can be left out (`include_*_in_observation`). v5 also
//! charges the contact forces (`contact_cost_weight`, the cost clipped to
//! `contact_cost_range`) and pays no healthy reward on the step that ends the episode.
//!
//! The forward speed is that of the mass centre, from the body centres of mass computed inside
//! the last physics substep, lagging the final state (as Gymnasium reads `data.xipos`). Healthy
//! while the torso height is in `(1, 2)`.

use mujoco_rs::prelude::MjModel;

use super::{
    control_cost, frame_skip, inside, push_joint_state, skipped_positions, Health, Registration,
    Version,
};
use crate::error::Result;
use crate::mujoco_env::{Data, Progress, Task, VelocityNoise};
use crate::options::Options;

pub(crate) const V4: Registration = Registration {
    id: "Humanoid-v4",
    version: Version::V4,
    xml_file: "humanoid.xml",
    max_episode_steps: 1000,
    options: &[
        "forward_reward_weight",
        "ctrl_cost_weight",
        "healthy_reward",
        "terminate_when_unhealthy",
        "healthy_z_range",
        "reset_noise_scale",
        "exclude_current_positions_from_observation",
    ],
    build,
};

pub(crate) const V5: Registration = Registration {
    id: "Humanoid-v5",
    version: Version::V5,
    options: &[
        "forward_reward_weight",
        "ctrl_cost_weight",
        "contact_cost_weight",
        "contact_cost_range",
        "healthy_reward",
        "terminate_when_unhealthy",
        "healthy_z_range",
        "reset_noise_scale",
        "exclude_current_positions_from_observation",
        "include_cinert_in_observation",
        "include_cvel_in_observation",
        "include_qfrc_actuator_in_observation",
        "include_cfrc_ext_in_observation",
    ],
    ..V4
};

/// The observation of Humanoid and HumanoidStandup: joint state and the body quantities.
pub(crate) struct BodyObservation {
    skipped_positions: usize,
    /// v5: leave out the world body's rows and the free joint's six actuator forces.
    skip_root: bool,
    cinert: bool,
    cvel: bool,
    qfrc_actuator: bool,
    cfrc_ext: bool,
}

impl BodyObservation {
    pub(crate) fn new(options: &Options, version: Version) -> Self {
        let include = |option: Option<bool>| option.unwrap_or(true);
        BodyObservation {
            skipped_positions: skipped_positions(options, 2),
            skip_root: version == Version::V5,
            cinert: include(options.include_cinert_in_observation),
            cvel: include(options.include_cvel_in_observation),
            qfrc_actuator: include(options.include_qfrc_actuator_in_observation),
            cfrc_ext: include(options.include_cfrc_ext_in_observation),
        }
    }

    pub(crate) fn push(&self, data: &Data, obs: &mut Vec<f64>) {
        let (body, dof) = if self.skip_root { (1, 6) } else { (0, 0) };
        push_joint_state(data, self.skipped_positions, None, obs);
        if self.cinert {
            obs.extend(data.cinert()[body..].iter().flatten());
        }
        if self.cvel {
            obs.extend(data.cvel()[body..].iter().flatten());
        }
        if self.qfrc_actuator {
            obs.extend_from_slice(&data.qfrc_actuator()[dof..]);
        }
        if self.cfrc_ext {
            obs.extend(data.cfrc_ext()[body..].iter().flatten());
        }
    }
}

/// `weight * sum(cfrc_ext^2)` over every body, clipped to `[low, high]` (Humanoid-v5's contact
/// cost, HumanoidStandup's impact cost).
fn contact_cost(data: &Data, weight: f64, [low, high]: [f64; 2]) -> f64 {
    let squares: f64 = data.cfrc_ext().iter().flatten().map(|f| f * f).sum();
    (weight * squares).clamp(low, high)
}

/// The humanoid body, walking or standing up.
pub(crate) struct Humanoid {
    pub frame_skip: usize,
    pub reset_noise_scale: f64,
    pub observation: BodyObservation,
    /// The control cost's weight; the cost is of `data.ctrl`, as Gymnasium computes it.
    pub ctrl_cost_weight: f64,
    pub goal: Goal,
}

/// What the humanoid is rewarded for.
pub(crate) enum Goal {
    /// Humanoid: forward speed of the mass centre, while healthy.
    Walk {
        forward_reward_weight: f64,
        /// v5's weight and range of the contact cost.
        contact_cost: Option<(f64, [f64; 2])>,
        health: Health,
        healthy_z_range: [f64; 2],
    },
    /// HumanoidStandup: the torso's height over the physics timestep, minus the impact cost
    /// (weight and range), plus 1; never terminates.
    StandUp { impact_cost: (f64, [f64; 2]) },
}

fn build(options: &Options, _model: &MjModel, version: Version) -> Result<Box<dyn Task>> {
    let contact_cost = (version == Version::V5).then(|| {
        (
            options.contact_cost_weight.unwrap_or(5e-7),
            options
                .contact_cost_range
                .unwrap_or([f64::NEG_INFINITY, 10.0]),
        )
    });
    Ok(Box::new(Humanoid {
        frame_skip: frame_skip(options, 5),
        reset_noise_scale: options.reset_noise_scale.unwrap_or(1e-2),
        observation: BodyObservation::new(options, version),
        ctrl_cost_weight: options.ctrl_cost_weight.unwrap_or(0.1),
        goal: Goal::Walk {
            forward_reward_weight: options.forward_reward_weight.unwrap_or(1.25),
            contact_cost,
            health: Health::new(options, 5.0, version),
            healthy_z_range: options.healthy_z_range.unwrap_or([1.0, 2.0]),
        },
    }))
}

impl Task for Humanoid {
    fn frame_skip(&self) -> usize {
        self.frame_skip
    }

    fn reset_noise(&self) -> (f64, VelocityNoise) {
        (self.reset_noise_scale, VelocityNoise::Uniform)
    }

    fn reads_constraint_forces(&self) -> bool {
        true
    }

    /// Walking: the x coordinate of the mass centre.
    fn progress(&self, data: &Data) -> f64 {
        if let Goal::StandUp { .. } = self.goal {
            return 0.0;
        }
        let mass = data.model().body_mass();
        let moment: f64 = mass.iter().zip(data.xipos()).map(|(m, p)| m * p[0]).sum();
        moment / mass.iter().sum::<f64>()
    }

    fn observe(&self, data: &Data, obs: &mut Vec<f64>) {
        self.observation.push(data, obs);
    }

    fn reward(&self, data: &Data, progress: Progress, _action: &[f64]) -> (f64, bool) {
        let ctrl_cost = control_cost(self.ctrl_cost_weight, data.ctrl());
        match &self.goal {
            Goal::Walk {
                forward_reward_weight,
                contact_cost: contact,
                health,
                healthy_z_range,
            } => {
                let healthy = inside(*healthy_z_range, data.qpos()[2]);
                let (healthy_reward, terminated) = health.outcome(healthy);
                let rewards = forward_reward_weight * progress.velocity() + healthy_reward;
                let mut costs = ctrl_cost;
                if let Some((weight, range)) = *contact {
                    costs += contact_cost(data, weight, range);
                }
                (rewards - costs, terminated)
            }
            Goal::StandUp {
                impact_cost: (weight, range),
            } => {
                let uph = data.qpos()[2] / data.model().opt().timestep;
                let impact = contact_cost(data, *weight, *range);
                (uph - ctrl_cost - impact + 1.0, false)
            }
        }
    }
}
