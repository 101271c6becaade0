//! What can go wrong in a native call, and the Java exception the Java API documents for it
//! (thrown by `jointppo_bridge::java::call`): `IllegalArgumentException` for a bad argument or
//! config, `IllegalStateException` for a closed handle or a call out of order,
//! `JointPpoException` for the rest (checkpoints, I/O, libtorch, and panics, which never cross into the JVM).

use jni::strings::JNIStr;
use jointppo_bridge::java::{
    ArrayError, JavaError, ILLEGAL_ARGUMENT, ILLEGAL_STATE, JOINTPPO_EXCEPTION,
};

/// The error of a native call.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// The core library refused the call.
    #[error(transparent)]
    Core(#[from] jointppo::Error),
    /// An argument is unusable before the core sees it (null, not representable).
    #[error("invalid argument `{name}`: {reason}")]
    Argument { name: &'static str, reason: String },
    /// The handle names no live agent (closed, or never created), or one a panic left unusable.
    #[error("agent {0}")]
    Handle(#[from] jointppo_bridge::HandleError),
    /// A sampler of the asynchronous learner failed.
    #[error("asynchronous training: {0}")]
    Sampler(String),
    /// A JNI call failed (usually: a Java exception is already pending).
    #[error("JNI: {0}")]
    Jni(#[from] jni::errors::Error),
}

pub type Result<T> = std::result::Result<T, BridgeError>;

impl BridgeError {
    pub fn argument(name: &'static str, reason: impl Into<String>) -> Self {
        BridgeError::Argument {
            name,
            reason: reason.into(),
        }
    }
}

impl From<ArrayError> for BridgeError {
    fn from(e: ArrayError) -> Self {
        match e {
            ArrayError::Argument { name, reason } => BridgeError::Argument { name, reason },
            ArrayError::Jni(e) => BridgeError::Jni(e),
        }
    }
}

impl JavaError for BridgeError {
    fn exception_class(&self) -> &'static JNIStr {
        use jointppo::Error as Core;
        match self {
            BridgeError::Argument { .. }
            | BridgeError::Core(
                Core::InvalidArgument { .. } | Core::NonFinite { .. } | Core::Config { .. },
            ) => ILLEGAL_ARGUMENT,
            BridgeError::Handle(_) | BridgeError::Core(Core::State(_)) => ILLEGAL_STATE,
            BridgeError::Core(_) | BridgeError::Sampler(_) | BridgeError::Jni(_) => {
                JOINTPPO_EXCEPTION
            }
        }
    }
}
