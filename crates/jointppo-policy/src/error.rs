//! The play-only library's error: every public entry point says what was wrong and where, and
//! of what [`ErrorKind`] it is (which the bridges turn into a C code or a Java exception). The
//! core's `jointppo::Error` wraps it in one variant and adds its own.

use std::path::PathBuf;

use jointppo_error::{ErrorKind, HasKind};

/// Errors returned by the play-only library.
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
    /// A policy file (or the checkpoint a policy is loaded from) is unusable for acting.
    #[error("policy file {path}: {reason}")]
    PolicyFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// An I/O failure, with the file it concerned.
    #[error("{path}: {source}")]
    Io {
        /// The file the I/O concerned.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
}

/// Result alias of the play-only library.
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

impl HasKind for Error {
    fn kind(&self) -> ErrorKind {
        match self {
            Error::InvalidArgument { .. } => ErrorKind::InvalidArgument,
            Error::NonFinite { .. } => ErrorKind::NonFinite,
            Error::Config { .. } => ErrorKind::Config,
            // Either is a file that cannot be used: the bridges report both alike.
            Error::Checkpoint { .. } | Error::PolicyFile { .. } => ErrorKind::Checkpoint,
            Error::Io { .. } => ErrorKind::Io,
        }
    }
}

/// Checks that every value of `values` is finite, naming the first offender.
pub fn check_finite(name: &str, values: &[f32]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(Error::NonFinite {
            name: name.to_string(),
            index,
            value: values[index],
        }),
    }
}

/// Checks that `values` has exactly `expected` elements.
pub fn check_len<T>(name: &str, values: &[T], expected: usize) -> Result<()> {
    if values.len() == expected {
        Ok(())
    } else {
        Err(Error::arg(
            name,
            format!("has {} elements, expected {expected}", values.len()),
        ))
    }
}
