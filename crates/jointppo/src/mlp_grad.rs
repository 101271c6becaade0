//! A minibatch's forward and backward through the MLP actor-critic in plain Rust, over the
//! optimiser's flat parameter buffer, the gradient written into a flat buffer of the same
//! layout. At the sizes of continuous control (64 rows, 64-64 networks) libtorch spends more on
//! recording and dispatching its operations than on the arithmetic; here a layer is one matrix
//! product (`matrixmultiply`, which picks the CPU's vector kernels at run time) each way.
//! tests/objective.rs holds the gradient to libtorch's autograd within 1e-5.

use crate::network::Activation;
use crate::plain_mlp::{activate, Layer, MlpLayout};

/// A row-major view with explicit strides, for [`gemm`].
struct Mat<'a> {
    data: &'a [f32],
    /// Strides between rows and between columns.
    rs: usize,
    cs: usize,
}

/// `c = a b + beta c` for `a` `[m, k]`, `b` `[k, n]` and `c` `[m, n]` contiguous row-major.
fn gemm(m: usize, k: usize, n: usize, a: Mat, b: Mat, beta: f32, c: &mut [f32]) {
    let last = |rows: usize, cols: usize, mat: &Mat| (rows - 1) * mat.rs + (cols - 1) * mat.cs;
    if m == 0 || n == 0 {
        return;
    }
    assert!(c.len() >= m * n);
    if k > 0 {
        assert!(last(m, k, &a) < a.data.len() && last(k, n, &b) < b.data.len());
    }
    // SAFETY: the asserts above keep every index `sgemm` reads or writes inside the slices.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.data.as_ptr(),
            a.rs as isize,
            a.cs as isize,
            b.data.as_ptr(),
            b.rs as isize,
            b.cs as isize,
            beta,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

/// What one minibatch's forward keeps for its backward: each layer's output, row-major
/// (after the activation, except the last layer's).
pub struct Tape {
    rows: usize,
    actor: Vec<Vec<f32>>,
    critic: Vec<Vec<f32>>,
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
    /// The forward pass of `params` on row-major observations `obs`.
    pub fn forward_batch(&self, params: &[f32], obs: &[f32]) -> Tape {
        assert_eq!(params.len(), self.n_params, "the flat parameter buffer");
        let rows = obs.len() / self.obs_dim();
        let net = |layers: &[Layer]| {
            let mut outs: Vec<Vec<f32>> = Vec::with_capacity(layers.len());
            for (i, l) in layers.iter().enumerate() {
                let input = outs.last().map_or(obs, Vec::as_slice);
                let mut y: Vec<f32> = Vec::with_capacity(rows * l.outputs);
                for _ in 0..rows {
                    y.extend_from_slice(l.bias(params));
                }
                // y [rows, out] += x [rows, in] . W^T, W being [out, in] row-major.
                let x = Mat {
                    data: input,
                    rs: l.inputs,
                    cs: 1,
                };
                let w_t = Mat {
                    data: l.weight(params),
                    rs: 1,
                    cs: l.inputs,
                };
                gemm(rows, l.inputs, l.outputs, x, w_t, 1.0, &mut y);
                if i + 1 < layers.len() {
                    activate(self.activation, &mut y);
                }
                outs.push(y);
            }
            outs
        };
        Tape {
            rows,
            actor: net(&self.actor),
            critic: net(&self.critic),
        }
    }

    /// Writes the gradient with respect to every parameter into `grad` (the flat layout, every
    /// entry overwritten) from the gradients `d` with respect to the outputs of `tape`, the
    /// forward of `params` on `obs`.
    pub fn backward(
        &self,
        params: &[f32],
        obs: &[f32],
        tape: &Tape,
        d: OutputGrads,
        grad: &mut [f32],
    ) {
        assert_eq!(grad.len(), self.n_params, "the flat gradient buffer");
        self.backward_net(
            &self.actor,
            params,
            obs,
            &tape.actor,
            tape.rows,
            d.outputs,
            grad,
        );
        self.backward_net(
            &self.critic,
            params,
            obs,
            &tape.critic,
            tape.rows,
            d.values,
            grad,
        );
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
        grad: &mut [f32],
    ) {
        // `delta`: d loss / d (the pre-activation output of layer `i`), [rows, outputs].
        let mut delta = d_out.to_vec();
        for (i, l) in layers.iter().enumerate().rev() {
            let input = if i == 0 { obs } else { outs[i - 1].as_slice() };
            let d = Mat {
                data: &delta,
                rs: l.outputs,
                cs: 1,
            };
            // dW [out, in] = delta^T [out, rows] . x [rows, in].
            let delta_t = Mat {
                data: &delta,
                rs: 1,
                cs: l.outputs,
            };
            let x = Mat {
                data: input,
                rs: l.inputs,
                cs: 1,
            };
            let dw = &mut grad[l.weight..l.weight + l.outputs * l.inputs];
            gemm(l.outputs, rows, l.inputs, delta_t, x, 0.0, dw);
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
            let mut dx = vec![0f32; rows * l.inputs];
            let w = Mat {
                data: l.weight(params),
                rs: l.inputs,
                cs: 1,
            };
            gemm(rows, l.outputs, l.inputs, d, w, 0.0, &mut dx);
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
            delta = dx;
        }
    }
}
