//! The initialisers the networks share (CleanRL's): orthogonal weights, zero biases.

use tch::nn;
use tch::{Device, Tensor};

/// A linear layer with orthogonal weights of `gain` and zero biases.
pub(crate) fn linear(p: nn::Path, inputs: usize, outputs: usize, gain: f64) -> nn::Linear {
    let cfg = nn::LinearConfig {
        ws_init: nn::Init::Orthogonal { gain },
        bs_init: Some(nn::Init::Const(0.0)),
        bias: true,
    };
    nn::linear(p, inputs as i64, outputs as i64, cfg)
}

/// Draws a convolution's 4-D weight orthogonally. tch's orthogonal init yields a 2-D tensor
/// for a 4-D shape; draw it on the flattened `[shape[0], rest]` matrix (what PyTorch's
/// `orthogonal_` does) and fold it back.
pub(crate) fn orthogonal_4d(ws: &Tensor, gain: f64) {
    let shape = ws.size();
    let flat = nn::init(
        nn::Init::Orthogonal { gain },
        &[shape[0], shape[1..].iter().product()],
        Device::Cpu,
    );
    tch::no_grad(|| ws.shallow_clone().copy_(&flat.view(shape.as_slice())));
}
