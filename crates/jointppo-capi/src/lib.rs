//! The C ABI of jointppo, declared in `include/jointppo.h` (generated from this crate by
//! cbindgen) and built as `libjointppo.so` / `libjointppo.a` by the `libjointppo` package.
//!
//! Two ways in: [`loss`] for callers with their own networks, who want only the joint-action
//! loss and its gradient; [`agent`] for a whole PPO agent behind a handle.
//!
//! The rules every function keeps: the status is the return value (`JP_OK` or a negative
//! `JP_ERR_*` code, see [`error`]) with a message from `jp_last_error()`; pointers, sizes, flags
//! and enum-like integers are checked before use; nothing is written to an output on failure;
//! a panic is caught and reported as `JP_ERR_INTERNAL`, never unwound into C.

// In the order the header declares them (cbindgen follows the source): status codes first,
// then the loss kernel, then the agent.
pub mod args;
pub mod error;

pub mod loss;

pub mod agent;
pub mod handle;

pub use agent::*;
pub use error::*;
pub use handle::Agent;
pub use loss::*;

/// The version of the ABI this header describes; `jp_abi_version()` returns the library's.
/// A library with another value may lay out structs or take arguments differently.
/// Version 2: `jp_agent_act` and `jp_agent_act_greedy` take a row count, `jp_agent_observe`
/// takes the next observations and reports whether it trained, `jp_agent_train_pending` is
/// gone (the update runs inside `jp_agent_observe`), and `jp_agent_save` works between `act`
/// and `observe`.
pub const JP_ABI_VERSION: u32 = 2;

/// The ABI version of the loaded library; compare it with `JP_ABI_VERSION`. Thread-safe.
#[no_mangle]
pub extern "C" fn jp_abi_version() -> u32 {
    JP_ABI_VERSION
}
