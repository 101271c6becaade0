//! What the two JNI libraries (`jointppo-jni`, the full agent; `jointppo-policy-jni`, play
//! only) share (feature `jni`): turning a native call's error into the Java exception the Java
//! API documents ([`ThrowJavaException`] over any [`JavaError`]), panics included, which never
//! cross into the JVM; and copying Java arrays and strings in and out ([`arrays`]).

pub mod arrays;

use std::any::Any;

use jni::errors::ErrorPolicy;
use jni::strings::{JNIStr, JNIString};
use jni::{jni_str, Env, EnvUnowned};

/// `java.lang.IllegalArgumentException`: an argument Java passed is unusable.
pub const ILLEGAL_ARGUMENT: &JNIStr = jni_str!("java/lang/IllegalArgumentException");
/// `java.lang.IllegalStateException`: the handle is closed or the object in the wrong state.
pub const ILLEGAL_STATE: &JNIStr = jni_str!("java/lang/IllegalStateException");
/// `jointppo.JointPpoException`: every other failure (files, configs, the core's errors).
pub const JOINTPPO_EXCEPTION: &JNIStr = jni_str!("jointppo/JointPpoException");

/// An error of a native call, and the Java exception class it is thrown as.
pub trait JavaError: std::fmt::Display {
    /// The class this error is thrown as.
    fn exception_class(&self) -> &'static JNIStr;
}

/// A Java argument that cannot be used (null, the wrong length), or a failed JNI call.
#[derive(Debug, thiserror::Error)]
pub enum ArrayError {
    #[error("invalid argument `{name}`: {reason}")]
    /// An argument is null or of the wrong length: `name` is the argument.
    Argument {
        /// The argument's name.
        name: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// A JNI call failed.
    #[error("JNI: {0}")]
    Jni(#[from] jni::errors::Error),
}

impl ArrayError {
    /// An [`ArrayError::Argument`] for the argument `name`.
    pub fn argument(name: &'static str, reason: impl Into<String>) -> Self {
        ArrayError::Argument {
            name,
            reason: reason.into(),
        }
    }
}

/// Result alias of the array helpers.
pub type Result<T> = std::result::Result<T, ArrayError>;

/// Throws `class(message)`, unless an exception is already pending (which then wins).
pub fn throw(env: &mut Env<'_>, class: &JNIStr, message: String) {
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

impl<T: Default, E: JavaError> ErrorPolicy<T, E> for ThrowJavaException {
    type Captures<'unowned_env_local: 'native_method, 'native_method> = ();

    fn on_error<'unowned_env_local: 'native_method, 'native_method>(
        env: &mut Env<'unowned_env_local>,
        _cap: &mut (),
        err: E,
    ) -> jni::errors::Result<T> {
        throw(env, err.exception_class(), err.to_string());
        Ok(T::default())
    }

    fn on_panic<'unowned_env_local: 'native_method, 'native_method>(
        env: &mut Env<'unowned_env_local>,
        _cap: &mut (),
        payload: Box<dyn Any + Send + 'static>,
    ) -> jni::errors::Result<T> {
        let message = format!(
            "internal error (panic in jointppo): {}",
            jointppo_policy::error::panic_message(&*payload)
        );
        // Dropping a payload can itself panic; leaking it is the safe choice here.
        std::mem::forget(payload);
        throw(env, JOINTPPO_EXCEPTION, message);
        Ok(T::default())
    }
}

/// Runs the body of one native method: its value, or (for an error or a panic) a thrown
/// exception and `T::default()`.
pub fn call<'local, T: Default, E: JavaError + From<jni::errors::Error>>(
    env: &mut EnvUnowned<'local>,
    body: impl FnOnce(&mut Env<'local>) -> std::result::Result<T, E>,
) -> T {
    env.with_env(body).resolve::<ThrowJavaException>()
}
