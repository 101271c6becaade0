//! The JNI bridge of jointppo: the native methods behind the Java API in `java/` (class
//! `jointppo.Native`), over the same [`jointppo::Agent`] as the CLI and the C ABI.
//!
//! Agents live in a [`registry`] and Java holds their handles; every native call catches
//! panics and maps errors to Java exceptions ([`error`], over `jointppo_bridge::java`); arrays
//! cross by copy (`jointppo_bridge::java::arrays`).
//! Asynchronous training runs the core's samplers over Java environments ([`async_training`]).

#![warn(missing_docs)]

mod async_training;
mod error;
mod natives;
mod registry;
