//! The JNI bridge of jointppo: the native methods behind the Java API in `java/` (class
//! `jointppo.Native`), over the same [`jointppo::Agent`] as the CLI and the C ABI.
//!
//! Agents live behind the bridge's handles (`jointppo_bridge::java::handle`) and Java holds
//! their ids; every native call runs in the bridge's guard, which catches panics and throws
//! errors as the Java exceptions their kinds map to (`jointppo_bridge::java::error`); arrays
//! cross by copy (`jointppo_bridge::java::arrays`).
//! Asynchronous training runs the core's samplers over Java environments (the `async_training` module).

#![warn(missing_docs)]

mod async_training;
mod natives;
