//! The environments, one file per task holding both its versions (as Gymnasium's `*_v4.py`
//! and `*_v5.py`), and what they share: the registry, the observation of joint positions and
//! velocities, the control cost and the healthy reward. HalfCheetah and Swimmer are
//! [`Runner`]s, Hopper and Walker2d [`PlanarWalker`]s; Humanoid and HumanoidStandup share
//! [`humanoid::BodyObservation`]; the others have tasks of their own.

mod ant;
mod half_cheetah;
mod hopper;
mod humanoid;
mod humanoid_standup;
mod inverted_double_pendulum;
mod inverted_pendulum;
mod planar_walker;
mod pusher;
mod reacher;
mod runner;
mod swimmer;
mod walker2d;

use mujoco_rs::prelude::{MjModel, MjtObjBase};

use crate::error::{Error, Result};
use crate::mujoco_env::{Data, Task};
use crate::options::Options;

pub(crate) use planar_walker::PlanarWalker;
pub(crate) use runner::Runner;

/// Which of Gymnasium's two versions of a task an id is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Version {
    V4,
    V5,
}

/// How to build one environment id.
pub(crate) struct Registration {
    pub id: &'static str,
    pub version: Version,
    /// The model file in the models directory (the `xml_file` option replaces it).
    pub xml_file: &'static str,
    /// Gymnasium's time limit (`max_episode_steps` of its registry).
    pub max_episode_steps: usize,
    /// The options of the environment's own (Gymnasium's keyword arguments), besides
    /// [`V5_OPTIONS`] for a v5 one.
    pub options: &'static [&'static str],
    pub build: fn(&Options, &MjModel, Version) -> Result<Box<dyn Task>>,
}

/// The options of every v5 environment (`default_camera_config` is accepted and has no
/// effect: nothing here renders).
const V5_OPTIONS: [&str; 3] = ["xml_file", "frame_skip", "default_camera_config"];

impl Registration {
    /// All the options the environment has.
    pub fn all_options(&self) -> Vec<&'static str> {
        let common = match self.version {
            Version::V4 => &[][..],
            Version::V5 => &V5_OPTIONS[..],
        };
        common.iter().chain(self.options).copied().collect()
    }
}

pub(crate) const REGISTRY: [Registration; 21] = [
    half_cheetah::V4,
    hopper::V4,
    walker2d::V4,
    ant::V4,
    swimmer::V4,
    humanoid::V4,
    inverted_pendulum::V4,
    inverted_double_pendulum::V4,
    reacher::V4,
    humanoid_standup::V4,
    half_cheetah::V5,
    hopper::V5,
    walker2d::V5,
    ant::V5,
    swimmer::V5,
    humanoid::V5,
    inverted_pendulum::V5,
    inverted_double_pendulum::V5,
    reacher::V5,
    pusher::V5,
    humanoid_standup::V5,
];

/// Ids Gymnasium registers but refuses to build here, with its reason.
pub(crate) const REFUSED: [(&str, &str); 1] = [pusher::V4_REFUSED];

/// `frame_skip`, or the environment's default.
fn frame_skip(options: &Options, default: usize) -> usize {
    options.frame_skip.unwrap_or(default)
}

/// The id of the body named `name`, or an error blaming `option` (the one that chose the model
/// or the name).
fn body(model: &MjModel, name: &str, option: &str) -> Result<usize> {
    model
        .name_to_id(MjtObjBase::mjOBJ_BODY, name)
        .ok_or_else(|| Error::option(option, format!("the model has no body named `{name}`")))
}

/// How many leading `qpos` entries the observation leaves out (the root's x, or x and y) under
/// `exclude_current_positions_from_observation` (default true).
fn skipped_positions(options: &Options, root_positions: usize) -> usize {
    match options.exclude_current_positions_from_observation {
        Some(false) => 0,
        _ => root_positions,
    }
}

/// Appends `qpos[skip..]` and `qvel`, the velocities clipped to `±velocity_limit` if given.
fn push_joint_state(data: &Data, skip: usize, velocity_limit: Option<f64>, obs: &mut Vec<f64>) {
    obs.extend_from_slice(&data.qpos()[skip..]);
    match velocity_limit {
        Some(limit) => obs.extend(data.qvel().iter().map(|v| v.clamp(-limit, limit))),
        None => obs.extend_from_slice(data.qvel()),
    }
}

/// `weight * sum(action^2)`.
fn control_cost(weight: f64, action: &[f64]) -> f64 {
    weight * action.iter().map(|a| a * a).sum::<f64>()
}

/// Strictly inside `(low, high)`, as Gymnasium's `low < x < high` (false for NaN).
fn inside([low, high]: [f64; 2], x: f64) -> bool {
    low < x && x < high
}

/// Gymnasium's healthy reward: paid while healthy; in v4 also on the step that ends the
/// episode when an unhealthy state terminates it (`terminate_when_unhealthy`, the default),
/// in v5 not.
pub(crate) struct Health {
    reward: f64,
    terminate_when_unhealthy: bool,
    version: Version,
}

impl Health {
    fn new(options: &Options, default_reward: f64, version: Version) -> Self {
        Health {
            reward: options.healthy_reward.unwrap_or(default_reward),
            terminate_when_unhealthy: options.terminate_when_unhealthy.unwrap_or(true),
            version,
        }
    }

    /// The healthy reward and whether the episode terminates.
    fn outcome(&self, healthy: bool) -> (f64, bool) {
        let paid = healthy || (self.version == Version::V4 && self.terminate_when_unhealthy);
        let reward = if paid { self.reward } else { 0.0 };
        (reward, self.terminate_when_unhealthy && !healthy)
    }
}
