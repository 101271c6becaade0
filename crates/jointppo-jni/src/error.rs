//! What can go wrong in a native call, and the [`ErrorPolicy`] that turns it into the Java
//! exception the Java API documents: `IllegalArgumentException` for a bad argument or config,
//! `IllegalStateException` for a closed handle or a call out of order, `JointPpoException` for
//! the rest (checkpoints, I/O, libtorch, and panics, which never cross into the JVM).

use std::any::Any;

use jni::errors::ErrorPolicy;
use jni::strings::{JNIStr, JNIString};
use jni::{jni_str, Env};
use jointppo::error::panic_message;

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

/// The Java exception class a [`BridgeError`] is thrown as.
fn exception_class(err: &BridgeError) -> &'static JNIStr {
    use jointppo::Error as Core;
    match err {
        BridgeError::Argument { .. }
        | BridgeError::Core(
            Core::InvalidArgument { .. } | Core::NonFinite { .. } | Core::Config { .. },
        ) => {
            jni_str!("java/lang/IllegalArgumentException")
        }
        BridgeError::Handle(_) | BridgeError::Core(Core::State(_)) => {
            jni_str!("java/lang/IllegalStateException")
        }
        BridgeError::Core(_) | BridgeError::Sampler(_) | BridgeError::Jni(_) => JOINTPPO_EXCEPTION,
    }
}

const JOINTPPO_EXCEPTION: &JNIStr = jni_str!("jointppo/JointPpoException");

/// Throws `class(message)`, unless an exception is already pending (which then wins).
fn throw(env: &mut Env<'_>, class: &JNIStr, message: String) {
    if env.exception_check() {
        return;
    }
    let message = JNIString::from(message);
    // `throw_new` reports the now pending exception as an error: that is the success case.
    if env.throw_new(class, &message).is_err() && !env.exception_check() {
        let _ = env.throw_new(jni_str!("java/lang/RuntimeException"), &message);
    }
}

/// Maps every failure of a native method to a Java exception and a default return value.
pub struct ThrowJavaException;

impl<T: Default> ErrorPolicy<T, BridgeError> for ThrowJavaException {
    type Captures<'unowned_env_local: 'native_method, 'native_method> = ();

    fn on_error<'unowned_env_local: 'native_method, 'native_method>(
        env: &mut Env<'unowned_env_local>,
        _cap: &mut (),
        err: BridgeError,
    ) -> jni::errors::Result<T> {
        throw(env, exception_class(&err), err.to_string());
        Ok(T::default())
    }

    fn on_panic<'unowned_env_local: 'native_method, 'native_method>(
        env: &mut Env<'unowned_env_local>,
        _cap: &mut (),
        payload: Box<dyn Any + Send + 'static>,
    ) -> jni::errors::Result<T> {
        let message = format!(
            "internal error (panic in jointppo): {}",
            panic_message(&*payload)
        );
        // Dropping a payload can itself panic; leaking it is the safe choice here.
        std::mem::forget(payload);
        throw(env, JOINTPPO_EXCEPTION, message);
        Ok(T::default())
    }
}
