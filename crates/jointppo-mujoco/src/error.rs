//! The crate's error type: each variant says what was wrong and what to do about it.

use std::path::PathBuf;

/// Errors returned by the MuJoCo environments.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The environment id is not one of [`crate::ENV_IDS`].
    #[error("unknown environment `{id}`; known: {}", crate::ENV_IDS.join(", "))]
    UnknownEnv {
        /// The id asked for.
        id: String,
    },
    /// Gymnasium registers the id but refuses to build it with this MuJoCo.
    #[error("environment `{id}` is refused: {reason}")]
    Refused {
        /// The id asked for.
        id: String,
        /// Why Gymnasium refuses it.
        reason: &'static str,
    },
    /// An option is out of range or does not apply to the environment.
    #[error("option `{name}`: {reason}")]
    Option {
        /// The option's name.
        name: String,
        /// What is wrong with its value.
        reason: String,
    },
    /// A model file is not where the models directory says.
    #[error(
        "MuJoCo model {} not found (models directory {}, from {source_of_dir}); \
         run scripts/setup, or point --models / JOINTPPO_MUJOCO_MODELS at Gymnasium's \
         gymnasium/envs/mujoco/assets",
        path.display(),
        dir.display()
    )]
    MissingAsset {
        /// The model file looked for.
        path: PathBuf,
        /// The models directory it was looked for in.
        dir: PathBuf,
        /// Where the directory came from (`--models`, the environment variable, the default).
        source_of_dir: &'static str,
    },
    /// MuJoCo could not compile a model file.
    #[error("MuJoCo could not load {}: {reason}", path.display())]
    ModelLoad {
        /// The model file.
        path: PathBuf,
        /// MuJoCo's message.
        reason: String,
    },
    /// An argument of a call is unusable (wrong length, not finite).
    #[error("invalid argument `{name}`: {reason}")]
    InvalidArgument {
        /// The argument's name.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A saved state does not fit the environment.
    #[error("environment state: {0}")]
    State(String),
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub(crate) fn option(name: &str, reason: impl Into<String>) -> Self {
        Error::Option {
            name: name.to_string(),
            reason: reason.into(),
        }
    }

    pub(crate) fn arg(name: &str, reason: impl Into<String>) -> Self {
        Error::InvalidArgument {
            name: name.to_string(),
            reason: reason.into(),
        }
    }
}

/// The core's `Env` trait returns the core's error type.
impl From<Error> for jointppo::Error {
    fn from(e: Error) -> Self {
        match e {
            Error::InvalidArgument { name, reason } => jointppo::Error::arg(name, reason),
            other => jointppo::Error::State(other.to_string()),
        }
    }
}

/// Checks that `values` has `expected` elements, all finite, naming the first offender.
pub(crate) fn check_action<T: Copy + Into<f64>>(
    name: &str,
    values: &[T],
    expected: usize,
) -> Result<()> {
    if values.len() != expected {
        return Err(Error::arg(
            name,
            format!("has {} elements, expected {expected}", values.len()),
        ));
    }
    match values.iter().position(|&v| !v.into().is_finite()) {
        None => Ok(()),
        Some(i) => Err(Error::arg(
            name,
            format!(
                "element {i} is {} (actions must be finite)",
                values[i].into()
            ),
        )),
    }
}
