//! The C half: what both C libraries (`libjointppo_policy`, and `libjointppo`, which exports
//! the play-only functions too) share, so that they report alike through one `jp_last_error`.
//! [`error`] holds the status codes, the table from an error's kind to its code, the
//! thread-local last error and the guard every entry point runs its body in; [`args`] makes raw
//! C arguments into checked Rust values; [`handle`] puts live objects behind opaque pointers
//! that are registry ids.
//!
//! The `JP_*` constants are declared in `include/jointppo_policy.h` from here: that crate's
//! cbindgen parses this one too (`parse_deps`, `extra_bindings`).

pub mod args;
pub mod error;
pub mod handle;
