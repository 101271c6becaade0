//! Conversions between row-major slices and libtorch tensors, shared by the policy, the
//! objective and the plain-Rust copy of the MLP.

use tch::{Kind, Tensor};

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
