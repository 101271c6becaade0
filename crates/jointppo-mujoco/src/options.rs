//! The constructor options of the environments: Gymnasium's keyword arguments of the v4 and v5
//! envs, plus the time limit and where the model files are. Unset options take each
//! environment's Gymnasium default; setting one that an environment does not have is an error
//! naming the option and the id. One extension: every id takes `reset_noise_scale = 0`, which
//! starts each episode from the model's initial state (`qpos0`, zero velocities), also where
//! Gymnasium's constructor has no `reset_noise_scale` (there, other values are refused).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Options of [`crate::make`], named as Gymnasium names its keyword arguments. Which ids take
/// which is listed in the error for an option an id does not take.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Options {
    /// Weight of the forward-velocity reward.
    pub forward_reward_weight: Option<f64>,
    /// Weight of the control cost (squared actions).
    pub ctrl_cost_weight: Option<f64>,
    /// Reward per step while the robot is healthy.
    pub healthy_reward: Option<f64>,
    /// End the episode when the robot stops being healthy.
    pub terminate_when_unhealthy: Option<bool>,
    /// Hopper: every `qpos[2..]` and `qvel` entry must lie strictly inside.
    pub healthy_state_range: Option<[f64; 2]>,
    /// Range the torso height must stay in to be healthy.
    pub healthy_z_range: Option<[f64; 2]>,
    /// Range the torso angle must stay in to be healthy.
    pub healthy_angle_range: Option<[f64; 2]>,
    /// Every id takes 0 (start from the model's initial state); other values only the ids
    /// whose Gymnasium constructor has the option.
    pub reset_noise_scale: Option<f64>,
    /// Leave the root's x (and y) position out of the observation.
    pub exclude_current_positions_from_observation: Option<bool>,
    /// Ant-v4: append the clipped external contact forces (84 values; the paper's 111-dim Ant).
    pub use_contact_forces: Option<bool>,
    /// Ant (v4 with `use_contact_forces`, v5 always) and Humanoid-v5.
    pub contact_cost_weight: Option<f64>,
    /// Range the contact forces are clipped to.
    pub contact_force_range: Option<[f64; 2]>,
    /// Ant-v4 and every v5: the model file, in the models directory unless it starts with `.`
    /// or `/` (then as it is) or `~` (the home directory), as Gymnasium resolves it.
    pub xml_file: Option<String>,
    /// v5: physics steps per environment step.
    pub frame_skip: Option<usize>,
    /// v5: accepted for Gymnasium's sake and without effect (nothing here renders).
    pub default_camera_config: Option<serde_json::Value>,
    /// Ant-v5: the body whose x velocity is rewarded, by index or name (default 1, the torso).
    pub main_body: Option<BodyRef>,
    /// Ant-v5: observe the clipped contact forces (78 values; default true).
    /// Humanoid(Standup)-v5: observe `cfrc_ext` (default true).
    pub include_cfrc_ext_in_observation: Option<bool>,
    /// Humanoid(Standup)-v5: observe `cinert` (default true).
    pub include_cinert_in_observation: Option<bool>,
    /// Humanoid(Standup)-v5: observe `cvel` (default true).
    pub include_cvel_in_observation: Option<bool>,
    /// Humanoid(Standup)-v5: observe `qfrc_actuator` (default true).
    pub include_qfrc_actuator_in_observation: Option<bool>,
    /// Humanoid-v5: the range the contact cost is clipped to.
    pub contact_cost_range: Option<[f64; 2]>,
    /// HumanoidStandup-v5: accepted and, as in Gymnasium 1.2.2, without effect.
    pub uph_cost_weight: Option<f64>,
    /// HumanoidStandup-v5: weight of the impact cost.
    pub impact_cost_weight: Option<f64>,
    /// HumanoidStandup-v5: the range the impact cost is clipped to.
    pub impact_cost_range: Option<[f64; 2]>,
    /// Reacher-v5, Pusher-v5.
    pub reward_dist_weight: Option<f64>,
    /// Reacher-v5, Pusher-v5: weight of the control cost.
    pub reward_control_weight: Option<f64>,
    /// Pusher-v5.
    pub reward_near_weight: Option<f64>,
    /// Steps after which an episode is truncated (Gymnasium's `TimeLimit`; its registry's
    /// value by default: 50 for Reacher, 100 for Pusher, 1000 for the others).
    pub max_episode_steps: Option<usize>,
    /// Directory holding Gymnasium's MuJoCo XML files; see [`Options::models_dir`].
    pub models_dir: Option<PathBuf>,
}

/// A body, by index or by name (Gymnasium's `int | str`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum BodyRef {
    /// The body's index in the model.
    Index(usize),
    /// The body's name in the model.
    Name(String),
}

/// The environment variable that points at the model files.
pub const MODELS_ENV_VAR: &str = "JOINTPPO_MUJOCO_MODELS";

impl Options {
    /// Where the model files are, and which setting said so: the `models_dir` option, else the
    /// `JOINTPPO_MUJOCO_MODELS` environment variable, else the directory `scripts/setup` filled
    /// when this crate was built (so binaries run directly, outside cargo, find it too).
    pub fn models_dir(&self) -> (PathBuf, &'static str) {
        if let Some(dir) = &self.models_dir {
            return (dir.clone(), "the models_dir option (--models)");
        }
        if let Some(dir) = std::env::var_os(MODELS_ENV_VAR) {
            return (
                PathBuf::from(dir),
                "the JOINTPPO_MUJOCO_MODELS environment variable",
            );
        }
        let built_in = match option_env!("JOINTPPO_MUJOCO_MODELS") {
            Some(dir) => PathBuf::from(dir),
            None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.deps/mujoco-models"),
        };
        (built_in, "the built-in default")
    }

    /// Checks the values, and that every option set is one of `accepted` (the environment's).
    pub(crate) fn check(&self, env_id: &str, accepted: &[&str]) -> Result<()> {
        for name in self.set_names() {
            if name == "reset_noise_scale" && !accepted.contains(&name) {
                if self.reset_noise_scale != Some(0.0) {
                    return Err(Error::option(
                        name,
                        format!(
                            "{env_id} has no reset_noise_scale in Gymnasium (its reset noise is \
                             fixed); only 0 is accepted, which starts every episode from the \
                             model's initial state"
                        ),
                    ));
                }
            } else if !accepted.contains(&name) {
                return Err(Error::option(
                    name,
                    format!(
                        "{env_id} has no such option; its options are {}",
                        if accepted.is_empty() {
                            "none (besides reset_noise_scale = 0)".to_string()
                        } else {
                            accepted.join(", ")
                        }
                    ),
                ));
            }
        }
        let weights = [
            ("forward_reward_weight", self.forward_reward_weight),
            ("ctrl_cost_weight", self.ctrl_cost_weight),
            ("healthy_reward", self.healthy_reward),
            ("contact_cost_weight", self.contact_cost_weight),
            ("uph_cost_weight", self.uph_cost_weight),
            ("impact_cost_weight", self.impact_cost_weight),
            ("reward_dist_weight", self.reward_dist_weight),
            ("reward_control_weight", self.reward_control_weight),
            ("reward_near_weight", self.reward_near_weight),
        ];
        for (name, value) in weights {
            if value.is_some_and(|v| !v.is_finite()) {
                return Err(Error::option(name, "must be finite"));
            }
        }
        if self
            .reset_noise_scale
            .is_some_and(|s| !s.is_finite() || s < 0.0)
        {
            return Err(Error::option(
                "reset_noise_scale",
                "must be finite and at least 0",
            ));
        }
        let ranges = [
            ("healthy_state_range", self.healthy_state_range),
            ("healthy_z_range", self.healthy_z_range),
            ("healthy_angle_range", self.healthy_angle_range),
            ("contact_force_range", self.contact_force_range),
            ("contact_cost_range", self.contact_cost_range),
            ("impact_cost_range", self.impact_cost_range),
        ];
        for (name, range) in ranges {
            if let Some([low, high]) = range {
                if low.is_nan() || high.is_nan() || low > high {
                    return Err(Error::option(
                        name,
                        format!("[{low}, {high}] is not a range (needs low <= high, no NaN)"),
                    ));
                }
            }
        }
        if self.frame_skip == Some(0) {
            return Err(Error::option("frame_skip", "must be at least 1"));
        }
        if self.max_episode_steps == Some(0) {
            return Err(Error::option("max_episode_steps", "must be at least 1"));
        }
        Ok(())
    }

    /// The names of the environment-specific options that are set (`models_dir` and
    /// `max_episode_steps` apply to every environment).
    fn set_names(&self) -> Vec<&'static str> {
        [
            (
                "forward_reward_weight",
                self.forward_reward_weight.is_some(),
            ),
            ("ctrl_cost_weight", self.ctrl_cost_weight.is_some()),
            ("healthy_reward", self.healthy_reward.is_some()),
            (
                "terminate_when_unhealthy",
                self.terminate_when_unhealthy.is_some(),
            ),
            ("healthy_state_range", self.healthy_state_range.is_some()),
            ("healthy_z_range", self.healthy_z_range.is_some()),
            ("healthy_angle_range", self.healthy_angle_range.is_some()),
            ("reset_noise_scale", self.reset_noise_scale.is_some()),
            (
                "exclude_current_positions_from_observation",
                self.exclude_current_positions_from_observation.is_some(),
            ),
            ("use_contact_forces", self.use_contact_forces.is_some()),
            ("contact_cost_weight", self.contact_cost_weight.is_some()),
            ("contact_force_range", self.contact_force_range.is_some()),
            ("xml_file", self.xml_file.is_some()),
            ("frame_skip", self.frame_skip.is_some()),
            (
                "default_camera_config",
                self.default_camera_config.is_some(),
            ),
            ("main_body", self.main_body.is_some()),
            (
                "include_cfrc_ext_in_observation",
                self.include_cfrc_ext_in_observation.is_some(),
            ),
            (
                "include_cinert_in_observation",
                self.include_cinert_in_observation.is_some(),
            ),
            (
                "include_cvel_in_observation",
                self.include_cvel_in_observation.is_some(),
            ),
            (
                "include_qfrc_actuator_in_observation",
                self.include_qfrc_actuator_in_observation.is_some(),
            ),
            ("contact_cost_range", self.contact_cost_range.is_some()),
            ("uph_cost_weight", self.uph_cost_weight.is_some()),
            ("impact_cost_weight", self.impact_cost_weight.is_some()),
            ("impact_cost_range", self.impact_cost_range.is_some()),
            ("reward_dist_weight", self.reward_dist_weight.is_some()),
            (
                "reward_control_weight",
                self.reward_control_weight.is_some(),
            ),
            ("reward_near_weight", self.reward_near_weight.is_some()),
        ]
        .into_iter()
        .filter_map(|(name, set)| set.then_some(name))
        .collect()
    }
}
