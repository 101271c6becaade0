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

impl<'a> Mat<'a> {
    /// `data` as a row-major matrix `width` wide.
    fn rows(data: &'a [f32], width: usize) -> Self {
        Mat {
            data,
            rs: width,
            cs: 1,
        }
    }

    /// The transpose of `data` as a row-major matrix `width` wide.
    fn transposed(data: &'a [f32], width: usize) -> Self {
        Mat {
            data,
            rs: 1,
            cs: width,
        }
    }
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
    // `matrixmultiply` packs both operands into panels for its 16-wide kernels, which costs more
    // than the product where one side is a single row or column (the critic's value): plain
    // loops over the contiguous dimension are three to four times faster there (a few wide,
    // the Gaussian's means, the panels still pay).
    if m.min(n) == 1 && k > 0 {
        if b.cs == 1 {
            return thin_rows(m, k, n, &a, &b, beta, c);
        }
        if a.cs == 1 && b.rs == 1 {
            return thin_dots(m, k, n, &a, &b, beta, c);
        }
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

jointppo_policy::widest! {
    /// [`gemm`] for `b` with contiguous rows: `c = beta c + sum_p a[:, p] b[p]`, a row of `b`
    /// at a time (`beta` 0 overwrites, as in `sgemm`).
    fn thin_rows(m: usize, k: usize, n: usize, a: &Mat, b: &Mat, beta: f32, c: &mut [f32]) {
        let c = &mut c[..m * n];
        if beta == 0.0 {
            c.fill(0.0);
        } else {
            c.iter_mut().for_each(|x| *x *= beta);
        }
        for p in 0..k {
            let b_row = &b.data[p * b.rs..p * b.rs + n];
            for (i, row) in c.chunks_exact_mut(n).enumerate() {
                let s = a.data[i * a.rs + p * a.cs];
                row.iter_mut().zip(b_row).for_each(|(x, &y)| *x += s * y);
            }
        }
    }
}

jointppo_policy::widest! {
    /// [`gemm`] for `a` with contiguous rows and `b` with contiguous columns: every entry of `c`
    /// is a dot product, four rows of `a` at a time against each column of `b`.
    fn thin_dots(m: usize, k: usize, n: usize, a: &Mat, b: &Mat, beta: f32, c: &mut [f32]) {
        let row = |i: usize| &a.data[i * a.rs..i * a.rs + k];
        let mut put = |i: usize, j: usize, d: f32| {
            let x = &mut c[i * n + j];
            *x = if beta == 0.0 { d } else { beta * *x + d };
        };
        let blocks = m / 4 * 4;
        for i in (0..blocks).step_by(4) {
            for j in 0..n {
                let col = &b.data[j * b.cs..j * b.cs + k];
                let d = dot4([row(i), row(i + 1), row(i + 2), row(i + 3)], col);
                for (r, d) in d.into_iter().enumerate() {
                    put(i + r, j, d);
                }
            }
        }
        for i in blocks..m {
            for j in 0..n {
                put(i, j, dot4([row(i); 4], &b.data[j * b.cs..j * b.cs + k])[0]);
            }
        }
    }
}

/// Four dot products against one vector `v`, each in sixteen lanes: four independent chains of
/// additions that vectorise and overlap (one dot product at a time waits on its own additions).
#[inline(always)]
fn dot4(rows: [&[f32]; 4], v: &[f32]) -> [f32; 4] {
    let n = v.len();
    // Cut to one length first, so that the loop below needs no bounds checks.
    let [r0, r1, r2, r3] = rows.map(|r| &r[..n]);
    let mut lanes = [[0f32; 16]; 4];
    let chunks = v
        .chunks_exact(16)
        .zip(r0.chunks_exact(16))
        .zip(r1.chunks_exact(16))
        .zip(r2.chunks_exact(16))
        .zip(r3.chunks_exact(16));
    for ((((v, a), b), c), d) in chunks {
        for q in 0..16 {
            lanes[0][q] += a[q] * v[q];
            lanes[1][q] += b[q] * v[q];
            lanes[2][q] += c[q] * v[q];
            lanes[3][q] += d[q] * v[q];
        }
    }
    let whole = n / 16 * 16;
    let mut out = [0f32; 4];
    for ((o, l), r) in out.iter_mut().zip(&lanes).zip([r0, r1, r2, r3]) {
        let tail: f32 = r[whole..].iter().zip(&v[whole..]).map(|(x, y)| x * y).sum();
        *o = l.iter().sum::<f32>() + tail;
    }
    out
}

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
        self.forward_net(&self.actor, params, obs, rows, &mut tape.actor);
        self.forward_net(&self.critic, params, obs, rows, &mut tape.critic);
    }

    fn forward_net(
        &self,
        layers: &[Layer],
        params: &[f32],
        obs: &[f32],
        rows: usize,
        outs: &mut Vec<Vec<f32>>,
    ) {
        outs.resize_with(layers.len(), Vec::new);
        for (i, l) in layers.iter().enumerate() {
            let (before, rest) = outs.split_at_mut(i);
            let input = before.last().map_or(obs, Vec::as_slice);
            let y = &mut rest[0];
            y.clear();
            for _ in 0..rows {
                y.extend_from_slice(l.bias(params));
            }
            // y [rows, out] += x [rows, in] . W^T, W being [out, in] row-major.
            let x = Mat::rows(input, l.inputs);
            let w_t = Mat::transposed(l.weight(params), l.inputs);
            gemm(rows, l.inputs, l.outputs, x, w_t, 1.0, y);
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
        } = tape;
        let mut scratch = (delta, dx);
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
        (delta, dx): &mut (&mut Vec<f32>, &mut Vec<f32>),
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
            dx.clear();
            dx.resize(rows * l.inputs, 0.0);
            let d = Mat::rows(delta, l.outputs);
            let w = Mat::rows(l.weight(params), l.inputs);
            gemm(rows, l.outputs, l.inputs, d, w, 0.0, dx);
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
