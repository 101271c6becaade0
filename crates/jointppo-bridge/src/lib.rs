//! The plumbing the foreign-language bridges of jointppo need, written once, in two halves side
//! by side: [`c`] for the C libraries (`jointppo-capi`, `jointppo-policy-capi`: status codes,
//! the thread-local last error, the guard that catches panics, checks of raw arguments,
//! handles) and, with feature `jni`, [`java`] for the JNI libraries (`jointppo-jni`,
//! `jointppo-policy-jni`: exceptions, arrays, handles, the call guard). Both hand out handles
//! from one [`Registry`] (ids, never addresses) and turn a library error into a C code or a Java
//! exception by its `jointppo_error::ErrorKind`, one table each, so this crate depends on nothing
//! of the libraries: the four bridge crates are thin lists of entry points over it.

#![warn(missing_docs)]

pub mod c;
#[cfg(feature = "jni")]
pub mod java;
mod registry;

pub use registry::{HandleError, Registry};
