//! The vocabulary of jointppo's errors, shared by the libraries that report them
//! (`jointppo-policy`, `jointppo`) and the bridges that hand them on (`jointppo-bridge`): each
//! library error says its [`ErrorKind`], and the bridge has one table from kind to C status
//! code and one from kind to Java exception, so the bridges need nothing of the libraries.

#![warn(missing_docs)]

/// What kind of thing went wrong, as far as a caller in another language needs to know.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// An argument of a public call is unusable (wrong shape or length, out of range).
    InvalidArgument,
    /// A floating-point input holds NaN or an infinity.
    NonFinite,
    /// A configuration value is missing, of the wrong type or out of range.
    Config,
    /// A checkpoint or policy file is malformed or does not fit what loads it.
    Checkpoint,
    /// A file could not be read or written.
    Io,
    /// The experience store (e.g. Redis) could not be used.
    Store,
    /// A call the object's current state does not allow.
    State,
    /// A failure inside: libtorch's errors, caught panics.
    Internal,
}

/// An error that says its kind (and, through `Display`, its message).
pub trait HasKind: std::fmt::Display {
    /// The kind the bridges report this error as.
    fn kind(&self) -> ErrorKind;
}

/// The message of a caught panic's payload (the bridges report panics with it; the agent
/// reports an update that panicked with it).
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> &str {
    payload
        .downcast_ref::<&str>()
        .copied()
        .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("(no message)")
}
