//! [`EnvSpec`]: an environment id with its options checked and its model compiled once, from
//! which any number of environments are built (sharing the model, read-only).

use std::path::{Path, PathBuf};
use std::sync::{Arc, Once};

use jointppo::ActionSpace;
use mujoco_rs::prelude::{log_config, set_log_config, MjModel};

use crate::envs::{Registration, REFUSED, REGISTRY};
use crate::error::{Error, Result};
use crate::mujoco_env::{action_bounds, MujocoEnv};
use crate::options::Options;

/// The ids of the environments, as Gymnasium names them: the v4 ones, then the v5 ones.
/// (`Pusher-v4` is not among them: Gymnasium 1.2.2 refuses it on MuJoCo 3, and so does
/// [`EnvSpec::new`].)
pub const ENV_IDS: [&str; REGISTRY.len()] = {
    let mut ids = [""; REGISTRY.len()];
    let mut i = 0;
    while i < ids.len() {
        ids[i] = REGISTRY[i].id;
        i += 1;
    }
    ids
};

/// How to build environments of one id.
pub struct EnvSpec {
    registration: &'static Registration,
    options: Options,
    model_path: PathBuf,
    model: Arc<MjModel>,
    obs_dim: usize,
}

impl EnvSpec {
    /// Checks `options` against the environment `id` and compiles its model.
    pub fn new(id: &str, options: &Options) -> Result<Self> {
        if let Some(&(id, reason)) = REFUSED.iter().find(|(refused, _)| *refused == id) {
            return Err(Error::Refused {
                id: id.to_string(),
                reason,
            });
        }
        let registration = REGISTRY
            .iter()
            .find(|r| r.id == id)
            .ok_or_else(|| Error::UnknownEnv { id: id.to_string() })?;
        options
            .check(registration.id, &registration.all_options())
            .map_err(|e| with_other_version(e, registration))?;
        let (dir, source_of_dir) = options.models_dir();
        let model_path = model_file(&dir, options.xml_file.as_deref(), registration.xml_file);
        if !model_path.is_file() {
            return Err(Error::MissingAsset {
                path: model_path,
                dir,
                source_of_dir,
            });
        }
        let model = Arc::new(load_model(&model_path)?);
        let mut spec = EnvSpec {
            registration,
            options: options.clone(),
            model_path,
            model,
            obs_dim: 0,
        };
        spec.obs_dim = spec.make(0)?.obs_dim();
        Ok(spec)
    }

    /// The Gymnasium id, e.g. `"Hopper-v4"`.
    pub fn id(&self) -> &'static str {
        self.registration.id
    }

    /// The model file the environments simulate.
    pub fn model_path(&self) -> &Path {
        &self.model_path
    }

    /// Length of one observation.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// The action space: continuous, one dimension per actuator.
    pub fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous {
            dim: self.model.actuator_ctrlrange().len(),
        }
    }

    /// Each action element's `[low, high]`: the actuators' control ranges.
    pub fn action_bounds(&self) -> Vec<[f32; 2]> {
        action_bounds(&self.model)
    }

    /// One environment whose reset noise is drawn from a stream fixed by `seed`.
    pub fn make(&self, seed: u64) -> Result<MujocoEnv> {
        let registration = self.registration;
        let task = (registration.build)(&self.options, &self.model, registration.version)?;
        Ok(MujocoEnv::new(
            registration.id,
            Arc::clone(&self.model),
            task,
            self.options.reset_noise_scale != Some(0.0),
            self.options
                .max_episode_steps
                .unwrap_or(registration.max_episode_steps),
            seed,
        ))
    }
}

/// Where the model file is, as Gymnasium resolves `xml_file`: a path starting with `.` or `/`
/// as it is, one starting with `~` in the home directory, any other in the models directory.
fn model_file(dir: &Path, xml_file: Option<&str>, default: &str) -> PathBuf {
    let Some(xml_file) = xml_file else {
        return dir.join(default);
    };
    if xml_file.starts_with('.') || xml_file.starts_with('/') {
        return PathBuf::from(xml_file);
    }
    if let (Some(rest), Some(home)) = (xml_file.strip_prefix('~'), std::env::var_os("HOME")) {
        return PathBuf::from(home).join(rest.trim_start_matches('/'));
    }
    dir.join(xml_file)
}

/// An option refused for one version says so if the task's other version has it.
fn with_other_version(error: Error, registration: &Registration) -> Error {
    let Error::Option { name, reason } = error else {
        return error;
    };
    let task = registration
        .id
        .rsplit_once('-')
        .map_or("", |(task, _)| task);
    let other = REGISTRY.iter().find(|r| {
        r.id != registration.id
            && r.id.rsplit_once('-').is_some_and(|(t, _)| t == task)
            && r.all_options().contains(&name.as_str())
    });
    let reason = match other {
        Some(other) if reason.contains("no such option") => {
            format!("{reason} ({name} is an option of {})", other.id)
        }
        _ => reason,
    };
    Error::Option { name, reason }
}

/// Compiles the model file at `path`.
fn load_model(path: &Path) -> Result<MjModel> {
    let model_load = |reason: String| Error::ModelLoad {
        path: path.to_path_buf(),
        reason,
    };
    if path.to_str().is_none_or(|p| p.contains('\0')) {
        return Err(model_load("MuJoCo needs a UTF-8 path without NUL".into()));
    }
    log_to_console_only();
    MjModel::from_xml(path).map_err(|e| model_load(e.to_string()))
}

/// MuJoCo's default log handler also appends every message to `MUJOCO_LOG.TXT` in the working
/// directory (HalfCheetah's model draws a deprecation warning on every load); this keeps
/// messages on the console only, set once before this crate's first model load.
fn log_to_console_only() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let config = log_config().with_logto_file(false);
        // SAFETY: the configuration is a global that MuJoCo reads when it logs. Every use of
        // MuJoCo by this crate starts with a model load, which waits for this `Once`; only a
        // host program using MuJoCo by itself on another thread at this moment could race.
        unsafe { set_log_config(config) };
    });
}
