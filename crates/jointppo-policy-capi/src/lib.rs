//! The play-only C ABI of jointppo: a trained policy behind a `JpPolicy*` handle ([`policy`]),
//! acting without libtorch. Built as `libjointppo_policy.so` / `.a` by `artifact/`; the full
//! library (`jointppo-capi`, `libjointppo.so`) exports the same functions. Declared in
//! `include/jointppo_policy.h`, which cbindgen writes from this crate and the C half of
//! `jointppo-bridge` (its `cbindgen.toml`); `include/jointppo.h` includes it.
//!
//! What the two C libraries share, the status codes, the last error, the guard every entry
//! point runs in ([`error`]) and the checks of raw arguments ([`args`]), is the bridge's
//! (`jointppo_bridge::c`), re-exported for Rust callers; here are the entry points.

#![warn(missing_docs)]

use std::ffi::c_char;

pub use jointppo_bridge::c::{args, error};

// In the order the header declares them (cbindgen follows the source).
pub mod policy;

pub use error::*;
pub use policy::*;

/// The version of the ABI this header describes; `jp_abi_version()` returns the library's.
/// A library with another value may lay out structs or take arguments differently.
/// Version 2: `jp_agent_act` and `jp_agent_act_greedy` take a row count, `jp_agent_observe`
/// takes the next observations and reports whether it trained, `jp_agent_train_pending` is
/// gone (the update runs inside `jp_agent_observe`), and `jp_agent_save` works between `act`
/// and `observe`. Version 3: the play-only `jp_policy_*` functions (in `libjointppo.so` and
/// `libjointppo_policy.so`); nothing of version 2 changed. `jp_policy_for_map` and
/// `jp_policy_set_temperature` came later within version 3 (they change nothing else; a
/// library without them fails to link).
pub const JP_ABI_VERSION: u32 = 3;

/// The ABI version of the loaded library; compare it with `JP_ABI_VERSION`. Thread-safe.
#[no_mangle]
pub extern "C" fn jp_abi_version() -> u32 {
    JP_ABI_VERSION
}

/// The message of the calling thread's latest failed `jp_*` call, naming the function and the
/// argument; `""` when its latest call succeeded. Never NULL.
///
/// The text is owned by the library and stays valid until this thread's next `jp_*` call
/// (other than `jp_last_error` and `jp_abi_version`). Thread-safe: each thread has its own.
#[no_mangle]
pub extern "C" fn jp_last_error() -> *const c_char {
    error::last_error()
}
