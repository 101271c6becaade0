//! The core's errors as C status codes. (The codes, the error type and `jp_last_error` are
//! the play-only library's, `jointppo_policy_capi::error`, shared so that both report alike.)

use crate::error::{
    Error, Result, JP_ERR_CHECKPOINT, JP_ERR_INTERNAL, JP_ERR_INVALID_ARGUMENT,
    JP_ERR_INVALID_CONFIG, JP_ERR_INVALID_STATE, JP_ERR_IO, JP_ERR_NON_FINITE,
};

/// The status code and message of a core error.
pub fn from_core(e: jointppo::Error) -> Error {
    use jointppo::Error as E;
    let code = match &e {
        E::InvalidArgument { .. } => JP_ERR_INVALID_ARGUMENT,
        E::NonFinite { .. } => JP_ERR_NON_FINITE,
        E::Config { .. } => JP_ERR_INVALID_CONFIG,
        E::Checkpoint { .. } => JP_ERR_CHECKPOINT,
        E::State(_) => JP_ERR_INVALID_STATE,
        E::Io { .. } => JP_ERR_IO,
        // libtorch's errors, and kinds the C ABI has no code of its own for (yet).
        _ => JP_ERR_INTERNAL,
    };
    Error::new(code, e.to_string())
}

/// A core result as the C ABI's: `core_call().c()?`.
pub trait CoreResult<T> {
    /// The result with a core error mapped to its C status code and message.
    fn c(self) -> Result<T>;
}

impl<T> CoreResult<T> for jointppo::Result<T> {
    fn c(self) -> Result<T> {
        self.map_err(from_core)
    }
}
