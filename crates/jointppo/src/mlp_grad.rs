//! A minibatch's forward and backward through the MLP actor-critic in plain Rust, over the
//! optimiser's flat parameter buffer, the gradient written into a flat buffer of the same
//! layout. At the sizes of continuous control (64 rows, 64-64 networks) libtorch spends more on
//! recording and dispatching its operations than on the arithmetic; here a layer is one matrix
//! product (`small_gemm`) each way.
//! tests/objective.rs holds the gradient to libtorch's autograd within 1e-5.

use crate::mlp_layout::MlpLayout;
use crate::small_gemm::{Mat, Products};
use jointppo_policy::network::Activation;
use jointppo_policy::plain_mlp::{activate, Layer};

/// What one minibatch's forward keeps for its backward: each layer's output, row-major
/// (after the activation, except the last layer's); and the backward's scratch. One tape serves
/// every minibatch of an update, so that its buffers are allocated once.
#[derive(Default)]
pub struct Tape {
    rows: usize,
    actor: Vec<Vec<f32>>,
    critic: Vec<Vec<f32>>,
    /// d loss / d (the pre-activation output of the layer the backward is at).
    delta: Vec<f32>,
    /// d loss / d (that layer's input).
    dx: Vec<f32>,
    products: Products,
}

impl Tape {
    /// Actor outputs `[rows, n_outputs]`.
    pub fn outputs(&self) -> &[f32] {
        self.actor.last().map_or(&[], Vec::as_slice)
    }

    /// Critic values `[rows]`.
    pub fn values(&self) -> &[f32] {
        self.critic.last().map_or(&[], Vec::as_slice)
    }
}

/// The gradients of a loss with respect to the networks' outputs, where the backward starts.
pub struct OutputGrads<'a> {
    /// `[rows, n_outputs]`.
    pub outputs: &'a [f32],
    /// `[rows]`.
    pub values: &'a [f32],
    /// `[n_outputs]` (empty without a log-std).
    pub log_std: &'a [f32],
}

impl MlpLayout {
    /// The forward pass of `params` on row-major observations `obs`, into `tape`.
    pub fn forward_batch(&self, params: &[f32], obs: &[f32], tape: &mut Tape) {
        assert_eq!(params.len(), self.n_params, "the flat parameter buffer");
        let rows = obs.len() / self.obs_dim();
        tape.rows = rows;
        let products = &mut tape.products;
        self.forward_net(&self.actor, params, obs, rows, &mut tape.actor, products);
        self.forward_net(&self.critic, params, obs, rows, &mut tape.critic, products);
    }

    fn forward_net(
        &self,
        layers: &[Layer],
        params: &[f32],
        obs: &[f32],
        rows: usize,
        outs: &mut Vec<Vec<f32>>,
        products: &mut Products,
    ) {
        outs.resize_with(layers.len(), Vec::new);
        for (i, l) in layers.iter().enumerate() {
            let (before, rest) = outs.split_at_mut(i);
            let input = before.last().map_or(obs, Vec::as_slice);
            let y = &mut rest[0];
            y.resize(rows * l.outputs, 0.0);
            // y [rows, out] = x [rows, in] . W^T + b, W being [out, in] row-major.
            let x = Mat::rows(input, l.inputs);
            let w_t = Mat::transposed(l.weight(params), l.inputs);
            products.gemm_bias(rows, l.inputs, l.outputs, x, w_t, l.bias(params), y);
            if i + 1 < layers.len() {
                activate(self.activation, y);
            }
        }
    }

    /// Writes the gradient with respect to every parameter into `grad` (the flat layout, every
    /// entry overwritten) from the gradients `d` with respect to the outputs of `tape`, the
    /// forward of `params` on `obs`.
    pub fn backward(
        &self,
        params: &[f32],
        obs: &[f32],
        tape: &mut Tape,
        d: OutputGrads,
        grad: &mut [f32],
    ) {
        assert_eq!(grad.len(), self.n_params, "the flat gradient buffer");
        let Tape {
            rows,
            actor,
            critic,
            delta,
            dx,
            products,
        } = tape;
        let mut scratch = (delta, dx, products);
        for (layers, outs, d_out) in [
            (&self.actor, actor, d.outputs),
            (&self.critic, critic, d.values),
        ] {
            self.backward_net(layers, params, obs, outs, *rows, d_out, &mut scratch, grad);
        }
        if let Some(range) = &self.log_std {
            grad[range.clone()].copy_from_slice(d.log_std);
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn backward_net(
        &self,
        layers: &[Layer],
        params: &[f32],
        obs: &[f32],
        outs: &[Vec<f32>],
        rows: usize,
        d_out: &[f32],
        (delta, dx, products): &mut (&mut Vec<f32>, &mut Vec<f32>, &mut Products),
        grad: &mut [f32],
    ) {
        delta.clear();
        delta.extend_from_slice(d_out);
        for (i, l) in layers.iter().enumerate().rev() {
            let input = if i == 0 { obs } else { outs[i - 1].as_slice() };
            // dW [out, in] = delta^T [out, rows] . x [rows, in].
            let delta_t = Mat::transposed(delta, l.outputs);
            let x = Mat::rows(input, l.inputs);
            let dw = &mut grad[l.weight..l.weight + l.outputs * l.inputs];
            products.gemm(l.outputs, rows, l.inputs, delta_t, x, 0.0, dw);
            let db = &mut grad[l.bias..l.bias + l.outputs];
            db.fill(0.0);
            for row in delta.chunks_exact(l.outputs) {
                db.iter_mut().zip(row).for_each(|(g, &r)| *g += r);
            }
            if i == 0 {
                break;
            }
            // dx [rows, in] = delta [rows, out] . W [out, in], then back through the
            // activation, whose output `input` is.
            dx.clear();
            dx.resize(rows * l.inputs, 0.0);
            let d = Mat::rows(delta, l.outputs);
            let w = Mat::rows(l.weight(params), l.inputs);
            products.gemm(rows, l.outputs, l.inputs, d, w, 0.0, dx);
            match self.activation {
                Activation::Tanh => dx
                    .iter_mut()
                    .zip(input)
                    .for_each(|(g, &h)| *g *= 1.0 - h * h),
                Activation::Relu => dx
                    .iter_mut()
                    .zip(input)
                    .for_each(|(g, &h)| *g = if h > 0.0 { *g } else { 0.0 }),
            }
            std::mem::swap(*delta, *dx);
        }
    }
}
