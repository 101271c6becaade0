//! The C libraries of jointppo: `libjointppo.so` and `libjointppo.a`, exporting the `jp_*`
//! functions of `jointppo-capi` (declared in `include/jointppo.h`).

#![warn(missing_docs)]

pub use jointppo_capi::*;
