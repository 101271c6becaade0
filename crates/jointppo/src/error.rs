//! The library's error type: every public entry point says what was wrong and where, and of what
//! [`ErrorKind`] it is. What the play-only library reports (arguments, configs, files) is its
//! error, wrapped; the store, the state and libtorch are the core's own.

use std::path::PathBuf;

pub use jointppo_error::panic_message;
use jointppo_error::{ErrorKind, HasKind};

/// Errors returned by the jointppo library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An error of a kind the play-only library reports too: an unusable argument
    /// (`InvalidArgument`, `NonFinite`), a config value (`Config`), a checkpoint (`Checkpoint`;
    /// a play-only `PolicyFile` error arrives as one) or an I/O failure (`Io`).
    #[error(transparent)]
    Policy(jointppo_policy::Error),
    /// The experience store (e.g. Redis) could not be used.
    #[error("experience store {store}: {reason}")]
    Store {
        /// The store, its URL without the password.
        store: String,
        /// What failed.
        reason: String,
    },
    /// A call that is not allowed in the object's current state.
    #[error("invalid state: {0}")]
    State(String),
    /// libtorch reported an error.
    #[error("torch: {0}")]
    Torch(#[from] tch::TchError),
}

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An invalid argument `name`.
    pub fn arg(name: impl Into<String>, reason: impl Into<String>) -> Self {
        jointppo_policy::Error::arg(name, reason).into()
    }

    /// A config error at key path `path`.
    pub fn config(path: impl Into<String>, reason: impl Into<String>) -> Self {
        jointppo_policy::Error::config(path, reason).into()
    }

    /// A checkpoint `path` that cannot be used.
    pub fn checkpoint(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        jointppo_policy::Error::Checkpoint {
            path: path.into(),
            reason: reason.into(),
        }
        .into()
    }
}

impl From<jointppo_policy::Error> for Error {
    /// The play-only library's error; a policy file the core reads is one of its checkpoints.
    fn from(e: jointppo_policy::Error) -> Self {
        use jointppo_policy::Error as P;
        Error::Policy(match e {
            P::PolicyFile { path, reason } => P::Checkpoint { path, reason },
            e => e,
        })
    }
}

impl HasKind for Error {
    fn kind(&self) -> ErrorKind {
        match self {
            Error::Policy(e) => e.kind(),
            Error::Store { .. } => ErrorKind::Store,
            Error::State(_) => ErrorKind::State,
            Error::Torch(_) => ErrorKind::Internal,
        }
    }
}

/// Checks that every value of `values` is finite, naming the first offender.
pub fn check_finite(name: &str, values: &[f32]) -> Result<()> {
    Ok(jointppo_policy::error::check_finite(name, values)?)
}

/// Checks that `values` has exactly `expected` elements.
pub fn check_len<T>(name: &str, values: &[T], expected: usize) -> Result<()> {
    Ok(jointppo_policy::error::check_len(name, values, expected)?)
}
