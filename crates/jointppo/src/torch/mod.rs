//! The libtorch half of the core: the networks' forward and backward for training, their
//! action distributions as differentiable tensors, and the [`TorchPolicy`] that holds them
//! with their variables. The play-only crate (`jointppo-policy`) holds the same networks and
//! distributions in plain Rust, for acting without libtorch.

pub mod distributions;
pub mod gridnet;
mod init;
pub mod network;
pub mod policy;
pub mod tensors;

pub use policy::TorchPolicy;
