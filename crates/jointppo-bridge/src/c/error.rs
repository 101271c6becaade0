//! Status codes, the one table from an error's kind to its code, the thread-local last error,
//! and the guard that every entry point runs its body in, so that neither a Rust error nor a
//! panic crosses the C boundary unreported.

use std::cell::RefCell;
use std::ffi::{c_char, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use jointppo_error::{panic_message, ErrorKind, HasKind};

/// Success.
pub const JP_OK: i32 = 0;
/// A required pointer argument is NULL.
pub const JP_ERR_NULL_POINTER: i32 = -1;
/// A size argument is zero.
pub const JP_ERR_ZERO_SIZE: i32 = -2;
/// Sizes whose product, in elements or in bytes, does not fit in the address space.
pub const JP_ERR_SIZE_OVERFLOW: i32 = -3;
/// A floating-point input holds NaN or an infinity.
pub const JP_ERR_NON_FINITE: i32 = -4;
/// A configuration is invalid: a field of a `JpLossConfig`, or a key of an agent's TOML.
pub const JP_ERR_INVALID_CONFIG: i32 = -5;
/// Another argument is unusable: a buffer of the wrong length, a flag other than 0 or 1, a
/// misaligned pointer, overlapping input and output arrays, text that is not UTF-8.
pub const JP_ERR_INVALID_ARGUMENT: i32 = -6;
/// An agent or policy handle that is not live: already freed, or never returned by
/// `jp_agent_new`, `jp_agent_load` or `jp_policy_load`.
pub const JP_ERR_INVALID_HANDLE: i32 = -7;
/// A call the agent's state does not allow now, such as `act` twice without `observe`.
pub const JP_ERR_INVALID_STATE: i32 = -8;
/// A file could not be read or written.
pub const JP_ERR_IO: i32 = -9;
/// A checkpoint or policy file is malformed or does not fit the agent it describes.
pub const JP_ERR_CHECKPOINT: i32 = -10;
/// An internal failure: a panic caught at the boundary, or an error from libtorch.
pub const JP_ERR_INTERNAL: i32 = -11;

/// An error on its way to C: a status code and a message naming what was wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    /// The `JP_*` status code returned to C.
    pub code: i32,
    /// The message `jp_last_error` hands out.
    pub message: String,
}

/// Result alias of the C ABI's internals.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An error with this code and message.
    pub fn new(code: i32, message: impl Into<String>) -> Self {
        Error {
            code,
            message: message.into(),
        }
    }

    /// [`JP_ERR_INVALID_ARGUMENT`] for argument `name`, worded as the core words its own.
    pub fn arg(name: &str, reason: impl std::fmt::Display) -> Self {
        Error::new(
            JP_ERR_INVALID_ARGUMENT,
            format!("invalid argument `{name}`: {reason}"),
        )
    }
}

/// The status code of an error of `kind`, for every library error that reaches C.
pub const fn code(kind: ErrorKind) -> i32 {
    match kind {
        ErrorKind::InvalidArgument => JP_ERR_INVALID_ARGUMENT,
        ErrorKind::NonFinite => JP_ERR_NON_FINITE,
        ErrorKind::Config => JP_ERR_INVALID_CONFIG,
        ErrorKind::Checkpoint => JP_ERR_CHECKPOINT,
        ErrorKind::Io => JP_ERR_IO,
        ErrorKind::State => JP_ERR_INVALID_STATE,
        // The store has no code of its own (yet): no C function reaches it today.
        ErrorKind::Store | ErrorKind::Internal => JP_ERR_INTERNAL,
    }
}

/// A library's error (`jointppo_policy::Error`, `jointppo::Error`): its kind's code and its
/// message, so that `?` in an entry point reports it.
impl<E: HasKind> From<E> for Error {
    fn from(e: E) -> Self {
        Error::new(code(e.kind()), e.to_string())
    }
}

thread_local! {
    /// The message of this thread's latest failed call; `None` after a successful one.
    static LAST_ERROR: RefCell<Option<CString>> = const { RefCell::new(None) };
}

fn set_last_error(message: Option<String>) {
    // A message with a NUL inside would be cut short in C: show the NULs instead.
    let message = message.map(|m| CString::new(m.replace('\0', "\\0")).unwrap_or_default());
    // `try_with` fails only while the thread is being torn down; nothing can read it then.
    let _ = LAST_ERROR.try_with(|slot| *slot.borrow_mut() = message);
}

/// Runs the body of the C function `function`: returns [`JP_OK`], or the error's code with the
/// message stored for [`last_error`] (`jp_last_error`). A panic becomes [`JP_ERR_INTERNAL`].
pub fn guard(function: &str, body: impl FnOnce() -> Result<()>) -> i32 {
    // AssertUnwindSafe: the state a body can leave half-updated when it panics is an agent, and
    // its lock is then poisoned; the registries refuse poisoned objects ([`crate::Registry`]).
    let outcome = catch_unwind(AssertUnwindSafe(body)).unwrap_or_else(|payload| {
        Err(Error::new(
            JP_ERR_INTERNAL,
            format!(
                "internal error (panic): {}",
                panic_message(payload.as_ref())
            ),
        ))
    });
    match outcome {
        Ok(()) => {
            set_last_error(None);
            JP_OK
        }
        Err(e) => {
            set_last_error(Some(format!("{function}: {}", e.message)));
            e.code
        }
    }
}

/// The message of the calling thread's latest failed call, for `jp_last_error` (whose
/// declaration says what C may rely on): `""` after a successful one, never NULL.
pub fn last_error() -> *const c_char {
    LAST_ERROR
        .try_with(|slot| slot.borrow().as_ref().map(|m| m.as_ptr()))
        .ok()
        .flatten()
        .unwrap_or(c"".as_ptr())
}

#[cfg(test)]
mod tests {
    use std::ffi::CStr;

    use super::*;

    /// A library error of any kind.
    struct Refused(ErrorKind);

    impl std::fmt::Display for Refused {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "refused as {:?}", self.0)
        }
    }

    impl HasKind for Refused {
        fn kind(&self) -> ErrorKind {
            self.0
        }
    }

    #[test]
    fn a_library_error_reaches_c_as_its_kinds_code_with_its_message() {
        for (kind, expected) in [
            (ErrorKind::InvalidArgument, JP_ERR_INVALID_ARGUMENT),
            (ErrorKind::NonFinite, JP_ERR_NON_FINITE),
            (ErrorKind::Config, JP_ERR_INVALID_CONFIG),
            (ErrorKind::Checkpoint, JP_ERR_CHECKPOINT),
            (ErrorKind::Io, JP_ERR_IO),
            (ErrorKind::Store, JP_ERR_INTERNAL),
            (ErrorKind::State, JP_ERR_INVALID_STATE),
            (ErrorKind::Internal, JP_ERR_INTERNAL),
        ] {
            assert_eq!(guard("jp_test", || Err(Refused(kind).into())), expected);
            // SAFETY: `last_error` never returns NULL, and the text lives until the next call.
            let message = unsafe { CStr::from_ptr(last_error()) };
            assert_eq!(
                message.to_str(),
                Ok(format!("jp_test: refused as {kind:?}").as_str())
            );
        }
        assert_eq!(guard("jp_test", || Ok(())), JP_OK);
        // SAFETY: as above.
        assert_eq!(unsafe { CStr::from_ptr(last_error()) }, c"");
    }
}
