//! jointppo-mujoco: the MuJoCo environments of Gymnasium 1.2.2 in Rust, all 11 tasks in v4
//! and v5 ([`ENV_IDS`]: HalfCheetah, Hopper, Walker2d, Ant, Swimmer, Humanoid,
//! InvertedPendulum, InvertedDoublePendulum, Reacher, HumanoidStandup as `-v4` and `-v5`, and
//! `Pusher-v5`; `Pusher-v4` is refused, as Gymnasium 1.2.2 refuses it on MuJoCo 3), on the same
//! libmujoco 3.17.0 and XML models, with the same observations, rewards, terminations, reset
//! noise and time limits (held to Gymnasium within 1e-9 by the parity tests), and a
//! [`VecEnv`] that steps many of them across threads.
//!
//! Each version has its own options, under Gymnasium's keyword names ([`Options`]): v4's few,
//! v5's `xml_file`, `frame_skip`, weights and observation switches; an option the id does not
//! have is refused, naming both. `reset_noise_scale = 0` starts every id from its model's
//! initial state (`qpos0`, zero velocities, Reacher's and Pusher's targets where the model
//! puts them), also the ids whose Gymnasium constructor has no `reset_noise_scale`. The reset
//! noise is drawn from our own seeded stream with Gymnasium's distributions, not numpy's.
//!
//! [`make`] builds one environment behind the core's [`jointppo::envs::Env`]; [`EnvSpec`]
//! builds many from one compiled model; [`MujocoEnv`] has the `f64` interface.
//!
//! Observation normalisation and reward scaling are not here: the [`jointppo::Agent`] does
//! them itself (`ppo.obs_clip`, `ppo.reward_clip`). The [`VecEnv`] clips actions to the space.
//!
//! ```no_run
//! use jointppo_mujoco::{Options, VecEnv};
//!
//! let mut envs = VecEnv::new("HalfCheetah-v4", &Options::default(), 4, 1)?;
//! let obs = envs.reset(); // [4, 17], row-major
//! let step = envs.step(&[0.5; 4 * 6])?; // clipped to [-1, 1], auto-reset
//! assert_eq!((obs.len(), step.final_obs.len()), (4 * 17, 4 * 17));
//! # Ok::<(), jointppo_mujoco::Error>(())
//! ```

#![warn(missing_docs)]

mod envs;
mod error;
mod mujoco_env;
mod options;
mod spec;
mod vec_env;

pub use error::{Error, Result};
pub use mujoco_env::{MujocoEnv, StepF64};
pub use options::{BodyRef, Options, MODELS_ENV_VAR};
pub use spec::{EnvSpec, ENV_IDS};
pub use vec_env::VecEnv;

/// One environment `id` (one of [`ENV_IDS`]) with `options`, its reset noise seeded by `seed`.
pub fn make(id: &str, options: &Options, seed: u64) -> Result<Box<dyn jointppo::envs::Env>> {
    Ok(Box::new(EnvSpec::new(id, options)?.make(seed)?))
}
