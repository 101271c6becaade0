//! Checkpoint files: the safetensors container of `jointppo-policy` (`container`: writing
//! whole or not at all, reading regular files only, format, version and checksum), re-exported
//! here, and copying a stored array into a libtorch tensor ([`CopyInto`]).

pub use jointppo_policy::container::*;

use crate::error::Result;

/// Copying stored arrays into libtorch tensors.
pub trait CopyInto {
    /// Copies the stored array `key` into `target`; shapes must agree and values be finite.
    fn copy_into(&self, key: &str, target: &tch::Tensor) -> Result<()>;
}

impl CopyInto for Checkpoint {
    fn copy_into(&self, key: &str, target: &tch::Tensor) -> Result<()> {
        let expected: Vec<usize> = target.size().iter().map(|&d| d as usize).collect();
        let data = self.f32_array(key, &expected)?;
        let _guard = tch::no_grad_guard();
        target
            .shallow_clone()
            .copy_(&tch::Tensor::from_slice(&data).view_(target.size()));
        Ok(())
    }
}
