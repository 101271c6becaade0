//! The error of a native call, the one table from an error's kind to the Java exception it is
//! thrown as, and the guard every native method runs its body in ([`call`]), which throws errors
//! and panics as exceptions.

use std::any::Any;

use jni::errors::ErrorPolicy;
use jni::strings::{JNIStr, JNIString};
use jni::{jni_str, Env, EnvUnowned};
use jointppo_error::{panic_message, ErrorKind, HasKind};

use crate::registry::HandleError;

/// `java.lang.IllegalArgumentException`: an argument Java passed is unusable.
pub const ILLEGAL_ARGUMENT: &JNIStr = jni_str!("java/lang/IllegalArgumentException");
/// `java.lang.IllegalStateException`: the handle is closed or the object in the wrong state.
pub const ILLEGAL_STATE: &JNIStr = jni_str!("java/lang/IllegalStateException");
/// `jointppo.JointPpoException`: every other failure (files, I/O, libtorch, panics).
pub const JOINTPPO_EXCEPTION: &JNIStr = jni_str!("jointppo/JointPpoException");

/// The exception an error of `kind` is thrown as (what `jointppo.Agent` documents).
pub fn exception_class(kind: ErrorKind) -> &'static JNIStr {
    match kind {
        ErrorKind::InvalidArgument | ErrorKind::NonFinite | ErrorKind::Config => ILLEGAL_ARGUMENT,
        ErrorKind::State => ILLEGAL_STATE,
        ErrorKind::Checkpoint | ErrorKind::Io | ErrorKind::Store | ErrorKind::Internal => {
            JOINTPPO_EXCEPTION
        }
    }
}

/// What can go wrong in a native call. A library's error converts by `?`; a failed JNI call
/// by `.map_err(Error::Jni)?` (a `From` for it would collide with the libraries' one).
#[derive(Debug)]
pub enum Error {
    /// A library refused the call: its error's kind and message.
    Library {
        /// The error's kind, which picks the exception.
        kind: ErrorKind,
        /// The error's message.
        message: String,
    },
    /// An argument is unusable before the library sees it (null, the wrong length).
    Argument {
        /// The argument's name.
        name: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The handle names no live object (closed, or never created), or one a panic left
    /// unusable; `what` names the object ("agent", "policy").
    Handle {
        /// What the handle is of.
        what: &'static str,
        /// Why it cannot be used.
        error: HandleError,
    },
    /// A JNI call failed (usually: a Java exception is already pending).
    Jni(jni::errors::Error),
}

/// Result alias of the native calls.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An [`Error::Argument`] for the argument `name`.
    pub fn argument(name: &'static str, reason: impl Into<String>) -> Self {
        Error::Argument {
            name,
            reason: reason.into(),
        }
    }

    /// A failure inside, thrown as `JointPpoException`.
    pub fn internal(message: impl Into<String>) -> Self {
        Error::Library {
            kind: ErrorKind::Internal,
            message: message.into(),
        }
    }

    /// The kind whose exception this error is thrown as.
    pub fn kind(&self) -> ErrorKind {
        match self {
            Error::Library { kind, .. } => *kind,
            Error::Argument { .. } => ErrorKind::InvalidArgument,
            Error::Handle { .. } => ErrorKind::State,
            Error::Jni(_) => ErrorKind::Internal,
        }
    }
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Error::Library { message, .. } => f.write_str(message),
            Error::Argument { name, reason } => write!(f, "invalid argument `{name}`: {reason}"),
            Error::Handle { what, error } => write!(f, "{what} {error}"),
            Error::Jni(e) => write!(f, "JNI: {e}"),
        }
    }
}

/// A library's error (`jointppo_policy::Error`, `jointppo::Error`), by its kind.
impl<E: HasKind> From<E> for Error {
    fn from(e: E) -> Self {
        Error::Library {
            kind: e.kind(),
            message: e.to_string(),
        }
    }
}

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

/// An [`Error`] on its way out of [`call`] (JNI needs a `From` of its own errors there).
struct Thrown(Error);

impl From<jni::errors::Error> for Thrown {
    fn from(e: jni::errors::Error) -> Self {
        Thrown(Error::Jni(e))
    }
}

/// Maps every failure of a native method to a Java exception and a default return value.
struct ThrowJavaException;

impl<T: Default> ErrorPolicy<T, Thrown> for ThrowJavaException {
    type Captures<'unowned_env_local: 'native_method, 'native_method> = ();

    fn on_error<'unowned_env_local: 'native_method, 'native_method>(
        env: &mut Env<'unowned_env_local>,
        _cap: &mut (),
        Thrown(err): Thrown,
    ) -> jni::errors::Result<T> {
        throw(env, exception_class(err.kind()), err.to_string());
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

/// Runs the body of one native method: its value, or (for an error or a panic) a thrown
/// exception and `T::default()`.
pub fn call<'local, T: Default>(
    env: &mut EnvUnowned<'local>,
    body: impl FnOnce(&mut Env<'local>) -> Result<T>,
) -> T {
    env.with_env(|env| body(env).map_err(Thrown))
        .resolve::<ThrowJavaException>()
}
