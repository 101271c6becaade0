//! The C ABI of jointppo, declared in `include/jointppo.h` (generated from this crate by
//! cbindgen; it includes `include/jointppo_policy.h`, which declares the re-exported play-only
//! part) and built as `libjointppo.so` / `libjointppo.a` by the `libjointppo` package.
//!
//! Three ways in: [`loss`] for callers with their own networks, who want only the joint-action
//! loss and its gradient; [`agent`] for a whole PPO agent behind a handle; and the play-only
//! `jp_policy_*` functions of `jointppo-policy-capi` (also in `libjointppo_policy.so`, without
//! libtorch), re-exported here, for acting with a trained policy.
//!
//! The rules every function keeps: the status is the return value (`JP_OK` or a negative
//! `JP_ERR_*` code, see [`error`], the bridge's) with a message from `jp_last_error()`;
//! pointers, sizes, flags and enum-like integers are checked before use; nothing is written to
//! an output on failure; a panic is caught and reported as `JP_ERR_INTERNAL`, never unwound
//! into C.

#![warn(missing_docs)]

// The play-only crate's items (declared by `jointppo_policy.h`), then in the order
// `jointppo.h` declares them (cbindgen follows the source): the loss kernel, then the agent.
pub use jointppo_policy_capi::*;
pub use jointppo_policy_capi::{args, error};

pub mod loss;

pub mod agent;

pub use agent::*;
pub use loss::*;
