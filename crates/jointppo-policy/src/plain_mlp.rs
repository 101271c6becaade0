//! An MLP's weights in plain Rust, for acting ([`PlainMlp`]): a forward pass of a 64-64 network
//! on one observation is a few microseconds here against tens through libtorch's per-operation
//! dispatch, and acting is once per environment step. The core keeps a copy of its training
//! weights in one (refreshed whenever they change) and a policy file's MLP is one; both match
//! the libtorch forward within 1e-5 (the core's tests/plain_mlp.rs and tests/policy_file.rs).
//! The layout of an MLP in the optimiser's flat buffer is the core's (`jointppo::mlp_layout`).

use crate::cnn::{bias_relu, matmul};
use crate::network::Activation;
use crate::widest;

/// Rows x parameters above which libtorch's matrix kernels beat these loops.
const MAX_WORK: usize = 1 << 22;

/// `y = W x + b` with `W` row-major `[outputs, inputs]` (the layout of `tch`'s `Linear`), as
/// offsets into the flat parameter buffer.
#[derive(Clone, Debug, PartialEq)]
pub struct Layer {
    /// Offset of `W` in the parameter buffer.
    pub weight: usize,
    /// Offset of `b` in the parameter buffer.
    pub bias: usize,
    /// Width of the input `x`.
    pub inputs: usize,
    /// Width of the output `y`.
    pub outputs: usize,
}

impl Layer {
    /// `W` within `params`, `[outputs, inputs]` row-major.
    pub fn weight<'a>(&self, params: &'a [f32]) -> &'a [f32] {
        &params[self.weight..self.weight + self.inputs * self.outputs]
    }

    /// `b` within `params`, `[outputs]`.
    pub fn bias<'a>(&self, params: &'a [f32]) -> &'a [f32] {
        &params[self.bias..self.bias + self.outputs]
    }
}

/// `activation(x)` in place.
pub fn activate(activation: Activation, x: &mut [f32]) {
    match activation {
        Activation::Tanh => tanh_in_place(x),
        Activation::Relu => x.iter_mut().for_each(|v| *v = v.max(0.0)),
    }
}

widest! {
    /// `tanh` of every element, within 5e-7 of the exact value (tests/plain_mlp.rs), vectorised:
    /// libm's `tanhf`, one element at a time, was half of a training run's time. It is Eigen's
    /// (and TensorFlow's) rational approximation: a degree-13 odd polynomial over a degree-6
    /// even one on `[-7.905, 7.905]` (beyond, `tanh` is 1 to within f32 rounding), and `x`
    /// itself below 4e-4.
    pub fn tanh_in_place(x: &mut [f32]) {
        const CLAMP: f32 = 7.905_311;
        const ALPHA: [f32; 7] = [
            4.893_524_6e-3,
            6.372_619_3e-4,
            1.485_722_4e-5,
            5.122_297e-8,
            -8.604_672e-11,
            2.000_188e-13,
            -2.760_768_5e-16,
        ];
        const BETA: [f32; 4] = [4.893_525e-3, 2.268_434_7e-3, 1.185_347_1e-4, 1.198_258_4e-6];
        for v in x {
            let c = v.clamp(-CLAMP, CLAMP);
            let x2 = c * c;
            let mut p = ALPHA[6];
            for &a in ALPHA[..6].iter().rev() {
                p = p * x2 + a;
            }
            let mut q = BETA[3];
            for &b in BETA[..3].iter().rev() {
                q = q * x2 + b;
            }
            let t = c * p / q;
            *v = if v.abs() < 4e-4 { *v } else { t };
        }
    }
}

/// A dot product in eight independent lanes, so the compiler vectorises it.
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut lanes = [0f32; 8];
    let (a8, a_rest) = a.split_at(a.len() / 8 * 8);
    let (b8, b_rest) = b.split_at(a8.len());
    for (ca, cb) in a8.chunks_exact(8).zip(b8.chunks_exact(8)) {
        for i in 0..8 {
            lanes[i] += ca[i] * cb[i];
        }
    }
    let tail: f32 = a_rest.iter().zip(b_rest).map(|(x, y)| x * y).sum();
    lanes.iter().sum::<f32>() + tail
}

/// Layers with at least this many outputs run the one-row forward from transposed weights.
const WIDE: usize = 16;

/// A copy of an MLP actor-critic's weights, for acting: layers as offsets into one buffer.
#[derive(Clone, Debug)]
pub struct PlainMlp {
    actor: Vec<Layer>,
    /// Empty where only the actor is kept (a policy file).
    critic: Vec<Layer>,
    activation: Activation,
    params: Vec<f32>,
    /// Per layer of `actor` then `critic`, a wide layer's weights transposed (`[inputs,
    /// outputs]`; empty for a narrow one). One row's forward is then a sum of weight rows
    /// scaled by the inputs: no dot product's chain of dependent additions, and inputs that are
    /// zero (one-hot planes) skipped.
    transposed: Vec<Vec<f32>>,
}

impl PlainMlp {
    /// An MLP of `actor` and `critic` layers (offsets into `params`), `activation` between
    /// layers. The layers must lie within `params` and chain (each one's inputs the previous
    /// one's outputs); the caller checks that.
    pub fn new(
        actor: Vec<Layer>,
        critic: Vec<Layer>,
        activation: Activation,
        params: Vec<f32>,
    ) -> Self {
        let transposed = actor
            .iter()
            .chain(&critic)
            .map(|l| {
                if l.outputs < WIDE {
                    return Vec::new();
                }
                let w = l.weight(&params);
                let mut t = vec![0f32; w.len()];
                for (o, row) in w.chunks_exact(l.inputs).enumerate() {
                    for (i, &x) in row.iter().enumerate() {
                        t[i * l.outputs + o] = x;
                    }
                }
                t
            })
            .collect();
        PlainMlp {
            actor,
            critic,
            activation,
            params,
            transposed,
        }
    }

    /// Width of the observations the network reads.
    pub fn obs_dim(&self) -> usize {
        self.actor[0].inputs
    }

    /// Width of the actor's output (means or logits).
    pub fn n_outputs(&self) -> usize {
        self.actor.last().map_or(0, |l| l.outputs)
    }

    /// Whether acting on `rows` observations is faster here than through libtorch.
    pub fn worth_it(&self, rows: usize) -> bool {
        rows.saturating_mul(self.params.len()) <= MAX_WORK
    }

    /// The one-row forward of `net`, whose transposed weights are `transposed`.
    #[inline(always)]
    fn run(
        &self,
        net: &[Layer],
        transposed: &[Vec<f32>],
        x: &[f32],
        out: &mut Vec<f32>,
        scratch: &mut Vec<f32>,
    ) {
        out.clear();
        out.extend_from_slice(x);
        for (i, (layer, t)) in net.iter().zip(transposed).enumerate() {
            scratch.clear();
            scratch.extend_from_slice(layer.bias(&self.params));
            if t.is_empty() {
                let weight = layer.weight(&self.params).chunks_exact(layer.inputs);
                for (y, row) in scratch.iter_mut().zip(weight) {
                    *y += dot(row, out);
                }
            } else {
                add_weighted_rows(t, out, scratch);
            }
            if i + 1 < net.len() {
                activate(self.activation, scratch);
            }
            std::mem::swap(out, scratch);
        }
    }

    /// Actor outputs `[rows, n_outputs]` and values `[rows]` for row-major observations (a
    /// copy with a critic only).
    pub fn forward(&self, obs: &[f32]) -> (Vec<f32>, Vec<f32>) {
        forward_rows(self, obs, true)
    }

    /// Actor outputs `[rows, n_outputs]` only.
    pub fn actor_outputs(&self, obs: &[f32]) -> Vec<f32> {
        forward_rows(self, obs, false).0
    }

    /// [`PlainMlp::actor_outputs`] as one matrix product per layer over all rows
    /// (`matrixmultiply`), which batches of more than a few rows of a large network want.
    pub fn actor_outputs_batched(&self, obs: &[f32]) -> Vec<f32> {
        let rows = obs.len() / self.obs_dim();
        let mut x = obs.to_vec();
        if rows == 0 {
            return Vec::new();
        }
        for (i, layer) in self.actor.iter().enumerate() {
            let (k, n) = (layer.inputs, layer.outputs);
            let mut y = vec![0f32; rows * n];
            // x [rows, k] times W^T, W row-major [n, k].
            matmul(
                rows,
                k,
                n,
                &x,
                (k, 1),
                layer.weight(&self.params),
                (1, k),
                &mut y,
            );
            bias_relu(&mut y, layer.bias(&self.params), true, false);
            if i + 1 < self.actor.len() {
                activate(self.activation, &mut y);
            }
            x = y;
        }
        x
    }
}

/// `y += sum_i x[i] t[i]` for the rows `t[i]` of a transposed weight (`y.len()` wide), zero
/// inputs skipped. Inputs go in pairs into two sums that each stay in registers for 64 outputs
/// at a time, so that an input's additions wait on the one two before, not on the one before.
/// Inlined into [`forward_rows`], so vectorised as it is.
#[inline(always)]
fn add_weighted_rows(t: &[f32], x: &[f32], y: &mut [f32]) {
    const SPAN: usize = 64;
    let width = y.len();
    let rows = t.chunks_exact(width);
    let pairs = x.len() / 2;
    let mut start = 0;
    while start + SPAN <= width {
        let mut sums = [[0f32; SPAN]; 2];
        sums[0].copy_from_slice(&y[start..start + SPAN]);
        for (xs, two) in x.chunks_exact(2).zip(t.chunks_exact(2 * width)) {
            if xs[0] == 0.0 && xs[1] == 0.0 {
                continue;
            }
            let (first, second) = two.split_at(width);
            let (first, second) = (&first[start..start + SPAN], &second[start..start + SPAN]);
            for q in 0..SPAN {
                sums[0][q] += xs[0] * first[q];
                sums[1][q] += xs[1] * second[q];
            }
        }
        for (q, y) in y[start..start + SPAN].iter_mut().enumerate() {
            *y = sums[0][q] + sums[1][q];
        }
        start += SPAN;
    }
    // The inputs left over from the pairs, and the outputs left over from the spans.
    for (i, (&input, row)) in x.iter().zip(rows).enumerate() {
        let from = if i < 2 * pairs { start } else { 0 };
        if input != 0.0 && from < width {
            y[from..]
                .iter_mut()
                .zip(&row[from..])
                .for_each(|(y, &w)| *y += input * w);
        }
    }
}

widest! {
    /// [`PlainMlp::forward`] (`critic`) or [`PlainMlp::actor_outputs`], vectorised.
    fn forward_rows(mlp: &PlainMlp, obs: &[f32], critic: bool) -> (Vec<f32>, Vec<f32>) {
        let rows = obs.len() / mlp.obs_dim();
        let mut outputs = Vec::with_capacity(rows * mlp.n_outputs());
        let mut values = Vec::with_capacity(rows);
        let (mut y, mut scratch) = (Vec::new(), Vec::new());
        let (actor_t, critic_t) = mlp.transposed.split_at(mlp.actor.len());
        for x in obs.chunks_exact(mlp.obs_dim()) {
            mlp.run(&mlp.actor, actor_t, x, &mut y, &mut scratch);
            outputs.extend_from_slice(&y);
            if critic {
                mlp.run(&mlp.critic, critic_t, x, &mut y, &mut scratch);
                values.push(y[0]);
            }
        }
        (outputs, values)
    }
}
