//! `Ant-v4` and `-v5`: a four-legged robot in 3D; 8 actuators.
//!
//! v4: 27 observations (29 with the x and y position), 111 with `use_contact_forces` (the
//! paper's Ant: the external contact force of every body, clipped to `contact_force_range`,
//! appended and also charged as a cost). v5 always charges the contact cost, observes the
//! clipped contact forces of every body but the world (105 observations; 27 without
//! `include_cfrc_ext_in_observation`), weighs the forward reward, tracks `main_body`, and pays
//! no healthy reward on the step that ends the episode.
//!
//! The forward speed is that of the torso's (`main_body`'s) body frame as MuJoCo computed it
//! inside the last physics substep, lagging the final state (Gymnasium reads its `xpos`).
//! Healthy while the state is finite and the torso height in `[0.2, 1]` (closed, unlike the
//! other environments).

use mujoco_rs::prelude::MjModel;

use super::{
    body, control_cost, frame_skip, push_joint_state, skipped_positions, Health, Registration,
    Version,
};
use crate::error::{Error, Result};
use crate::mujoco_env::{Data, Progress, Task, VelocityNoise};
use crate::options::{BodyRef, Options};

pub(crate) const V4: Registration = Registration {
    id: "Ant-v4",
    version: Version::V4,
    xml_file: "ant.xml",
    max_episode_steps: 1000,
    options: &[
        "xml_file",
        "ctrl_cost_weight",
        "use_contact_forces",
        "contact_cost_weight",
        "healthy_reward",
        "terminate_when_unhealthy",
        "healthy_z_range",
        "contact_force_range",
        "reset_noise_scale",
        "exclude_current_positions_from_observation",
    ],
    build,
};

pub(crate) const V5: Registration = Registration {
    id: "Ant-v5",
    version: Version::V5,
    options: &[
        "forward_reward_weight",
        "ctrl_cost_weight",
        "contact_cost_weight",
        "healthy_reward",
        "main_body",
        "terminate_when_unhealthy",
        "healthy_z_range",
        "contact_force_range",
        "reset_noise_scale",
        "exclude_current_positions_from_observation",
        "include_cfrc_ext_in_observation",
    ],
    ..V4
};

struct ContactForces {
    cost_weight: f64,
    range: [f64; 2],
    /// The first body whose forces the observation holds (v5 leaves out the world), or `None`
    /// when they are charged but not observed.
    observed_from: Option<usize>,
}

struct Ant {
    frame_skip: usize,
    main_body: usize,
    reset_noise_scale: f64,
    skipped_positions: usize,
    forward_reward_weight: f64,
    ctrl_cost_weight: f64,
    health: Health,
    healthy_z_range: [f64; 2],
    contact_forces: Option<ContactForces>,
}

fn build(options: &Options, model: &MjModel, version: Version) -> Result<Box<dyn Task>> {
    // v4 tracks the body named `torso`; v5 `main_body`, by default body 1 (the torso of
    // Gymnasium's model, whatever another `xml_file` calls it).
    let nbody = model.ffi().nbody as usize;
    let main_body = match (options.main_body.as_ref(), version) {
        (None, Version::V4) => body(model, "torso", "xml_file")?,
        (None, Version::V5) if nbody > 1 => 1,
        (Some(BodyRef::Name(name)), _) => body(model, name, "main_body")?,
        (Some(&BodyRef::Index(i)), _) if i < nbody => i,
        (main_body, _) => {
            let i = match main_body {
                Some(&BodyRef::Index(i)) => i,
                _ => 1,
            };
            return Err(Error::option(
                "main_body",
                format!("body {i} does not exist (the model has {nbody})"),
            ));
        }
    };
    let contact_forces = |observed_from| ContactForces {
        cost_weight: options.contact_cost_weight.unwrap_or(5e-4),
        range: options.contact_force_range.unwrap_or([-1.0, 1.0]),
        observed_from,
    };
    let contact_forces = match version {
        Version::V4 => options
            .use_contact_forces
            .unwrap_or(false)
            .then(|| contact_forces(Some(0))),
        Version::V5 => Some(contact_forces(
            options
                .include_cfrc_ext_in_observation
                .unwrap_or(true)
                .then_some(1),
        )),
    };
    Ok(Box::new(Ant {
        frame_skip: frame_skip(options, 5),
        main_body,
        reset_noise_scale: options.reset_noise_scale.unwrap_or(0.1),
        skipped_positions: skipped_positions(options, 2),
        forward_reward_weight: options.forward_reward_weight.unwrap_or(1.0),
        ctrl_cost_weight: options.ctrl_cost_weight.unwrap_or(0.5),
        health: Health::new(options, 1.0, version),
        healthy_z_range: options.healthy_z_range.unwrap_or([0.2, 1.0]),
        contact_forces,
    }))
}

/// `cfrc_ext` of the bodies from `first` on, row-major, each value clipped to `[low, high]`.
fn clipped_contact_forces(
    data: &Data,
    first: usize,
    [low, high]: [f64; 2],
) -> impl Iterator<Item = f64> + '_ {
    data.cfrc_ext()[first..]
        .iter()
        .flatten()
        .map(move |f| f.clamp(low, high))
}

impl Task for Ant {
    fn frame_skip(&self) -> usize {
        self.frame_skip
    }

    fn reset_noise(&self) -> (f64, VelocityNoise) {
        (self.reset_noise_scale, VelocityNoise::Normal)
    }

    fn reads_constraint_forces(&self) -> bool {
        self.contact_forces.is_some()
    }

    fn progress(&self, data: &Data) -> f64 {
        data.xpos()[self.main_body][0]
    }

    fn observe(&self, data: &Data, obs: &mut Vec<f64>) {
        push_joint_state(data, self.skipped_positions, None, obs);
        if let Some(contact) = &self.contact_forces {
            if let Some(first) = contact.observed_from {
                obs.extend(clipped_contact_forces(data, first, contact.range));
            }
        }
    }

    fn reward(&self, data: &Data, progress: Progress, action: &[f64]) -> (f64, bool) {
        let qpos = data.qpos();
        let [min_z, max_z] = self.healthy_z_range;
        let healthy = qpos.iter().chain(data.qvel()).all(|x| x.is_finite())
            && min_z <= qpos[2]
            && qpos[2] <= max_z;
        let (healthy_reward, terminated) = self.health.outcome(healthy);
        let mut costs = control_cost(self.ctrl_cost_weight, action);
        if let Some(contact) = &self.contact_forces {
            let squares: f64 = clipped_contact_forces(data, 0, contact.range)
                .map(|f| f * f)
                .sum();
            costs += contact.cost_weight * squares;
        }
        let forward = progress.velocity() * self.forward_reward_weight;
        ((forward + healthy_reward) - costs, terminated)
    }
}
