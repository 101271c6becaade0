//! The play-only C libraries of jointppo: `libjointppo_policy.so` and `libjointppo_policy.a`,
//! exporting the `jp_policy_*` functions of `jointppo-policy-capi` with `jp_last_error` and
//! `jp_abi_version` (declared in `include/jointppo_policy.h`); no libtorch.

#![warn(missing_docs)]

pub use jointppo_policy_capi::*;
