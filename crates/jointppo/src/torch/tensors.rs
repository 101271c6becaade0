//! Conversions between row-major slices and libtorch tensors, shared by the policy, the
//! objective and the plain-Rust copy of the MLP, and copying a checkpoint's stored array into
//! a tensor ([`CopyInto`]).

use jointppo_policy::container::Checkpoint;
use tch::{Kind, Tensor};

use crate::error::Result;

/// A tensor's shape as `usize`s.
pub fn shape_of(t: &Tensor) -> Vec<usize> {
    t.size().iter().map(|&d| d as usize).collect()
}

/// A tensor's values, row-major.
pub fn to_vec(t: &Tensor) -> Vec<f32> {
    Vec::<f32>::try_from(t.to_kind(Kind::Float).flatten(0, -1)).unwrap_or_default()
}

/// A `[rows, cols]` float tensor from a row-major slice.
pub fn tensor_2d(data: &[f32], cols: usize) -> Tensor {
    Tensor::from_slice(data).view([-1, cols as i64])
}

/// A `[rows, cols]` bool tensor from a row-major slice.
pub fn bool_2d(data: &[bool], cols: usize) -> Tensor {
    let bytes: Vec<u8> = data.iter().map(|&b| b as u8).collect();
    Tensor::from_slice(&bytes)
        .view([-1, cols as i64])
        .to_kind(Kind::Bool)
}

/// Copying stored arrays into libtorch tensors.
pub trait CopyInto {
    /// Copies the stored array `key` into `target`; shapes must agree and values be finite.
    fn copy_into(&self, key: &str, target: &Tensor) -> Result<()>;
}

impl CopyInto for Checkpoint {
    fn copy_into(&self, key: &str, target: &Tensor) -> Result<()> {
        let data = self.f32_array(key, &shape_of(target))?;
        let _guard = tch::no_grad_guard();
        target
            .shallow_clone()
            .copy_(&Tensor::from_slice(&data).view_(target.size()));
        Ok(())
    }
}
