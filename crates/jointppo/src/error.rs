//! The library's error type: every public entry point says what was wrong and where.

use std::path::PathBuf;

/// Errors returned by the jointppo library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An argument of a public call is unusable (wrong shape or length, not finite, out of range).
    #[error("invalid argument `{name}`: {reason}")]
    InvalidArgument {
        /// The argument's name.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A floating-point input holds NaN or an infinity: `name` is the argument, `index` the
    /// first offending element.
    #[error("invalid argument `{name}`: element {index} is {value} (values must be finite)")]
    NonFinite {
        /// The argument's name.
        name: String,
        /// Index of the first non-finite element.
        index: usize,
        /// Its value.
        value: f32,
    },
    /// A configuration value is missing, of the wrong type or out of range; `path` is its key path.
    #[error("config error at `{path}`: {reason}")]
    Config {
        /// The key path of the value.
        path: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A checkpoint file could not be read or does not match what is loading it.
    #[error("checkpoint {path}: {reason}")]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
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
    /// An I/O failure, with the file it concerned.
    #[error("{path}: {source}")]
    Io {
        /// The file the I/O concerned.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// libtorch reported an error.
    #[error("torch: {0}")]
    Torch(#[from] tch::TchError),
}

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An [`Error::InvalidArgument`] for argument `name`.
    pub fn arg(name: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidArgument {
            name: name.into(),
            reason: reason.into(),
        }
    }

    /// An [`Error::Config`] at key path `path`.
    pub fn config(path: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::Config {
            path: path.into(),
            reason: reason.into(),
        }
    }
}

impl From<jointppo_policy::Error> for Error {
    fn from(e: jointppo_policy::Error) -> Self {
        use jointppo_policy::Error as P;
        match e {
            P::InvalidArgument { name, reason } => Error::InvalidArgument { name, reason },
            P::NonFinite { name, index, value } => Error::NonFinite { name, index, value },
            P::Config { path, reason } => Error::Config { path, reason },
            P::Checkpoint { path, reason } | P::PolicyFile { path, reason } => {
                Error::Checkpoint { path, reason }
            }
            P::Io { path, source } => Error::Io { path, source },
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

pub use jointppo_policy::error::panic_message;
