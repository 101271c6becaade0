//! The Java half (feature `jni`): what the two JNI libraries (`jointppo-jni`, the full agent;
//! `jointppo-policy-jni`, play only) share. [`error`] holds the one error of a native call, the
//! table from an error's kind to the Java exception the Java API documents, and the guard every
//! native method runs its body in ([`error::call`]: errors and panics are thrown, never crossing
//! into the JVM otherwise); [`arrays`] copies Java arrays and strings in and out; [`handle`]
//! puts live objects behind Java `long` handles that are registry ids.

pub mod arrays;
pub mod error;
pub mod handle;
