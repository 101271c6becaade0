//! A plain-Rust copy of an MLP actor-critic's weights for acting: a forward pass of a 64-64
//! network on one observation is a few microseconds here against tens through libtorch's
//! per-operation dispatch, and acting is once per environment step. Training stays on `tch`;
//! the copy is refreshed whenever the weights change and matches the `tch` forward within 1e-5
//! (tests/plain_mlp.rs).

use tch::Tensor;

use crate::network::Activation;
use crate::tensors::to_vec;

/// Rows x parameters above which libtorch's matrix kernels beat these loops.
const MAX_WORK: usize = 1 << 22;

/// `y = W x + b` with `W` row-major `[outputs, inputs]` (the layout of `tch`'s `Linear`).
#[derive(Clone, Debug)]
struct Layer {
    weight: Vec<f32>,
    bias: Vec<f32>,
    inputs: usize,
}

impl Layer {
    fn outputs(&self) -> usize {
        self.bias.len()
    }

    fn apply(&self, x: &[f32], y: &mut Vec<f32>) {
        y.clear();
        y.extend(
            self.weight
                .chunks_exact(self.inputs)
                .zip(&self.bias)
                .map(|(row, &b)| dot(row, x) + b),
        );
    }
}

/// A dot product in eight independent lanes, so the compiler vectorises it.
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

/// The copied actor and critic MLPs.
#[derive(Clone, Debug)]
pub struct PlainMlp {
    actor: Vec<Layer>,
    critic: Vec<Layer>,
    activation: Activation,
    n_params: usize,
}

impl PlainMlp {
    /// Copies the weights of `{actor,critic}.{i}.{weight,bias}` from `params` (a policy's named
    /// parameters, see `network::mlp`) with `n_layers` linear layers each.
    pub fn copy(params: &[(String, Tensor)], n_layers: usize, activation: Activation) -> Self {
        let find = |name: String| {
            params
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, t)| t)
                .unwrap_or_else(|| panic!("an MLP policy has the parameter {name}"))
        };
        let layers = |net: &str| -> Vec<Layer> {
            (0..n_layers)
                .map(|i| {
                    let w = find(format!("{net}.{i}.weight"));
                    Layer {
                        weight: to_vec(w),
                        bias: to_vec(find(format!("{net}.{i}.bias"))),
                        inputs: w.size()[1] as usize,
                    }
                })
                .collect()
        };
        PlainMlp {
            actor: layers("actor"),
            critic: layers("critic"),
            activation,
            n_params: params.iter().map(|(_, t)| t.numel()).sum(),
        }
    }

    /// Whether acting on `rows` observations is faster here than through libtorch.
    pub fn worth_it(&self, rows: usize) -> bool {
        rows.saturating_mul(self.n_params) <= MAX_WORK
    }

    fn run(&self, net: &[Layer], x: &[f32], out: &mut Vec<f32>, scratch: &mut Vec<f32>) {
        out.clear();
        out.extend_from_slice(x);
        for (i, layer) in net.iter().enumerate() {
            layer.apply(out, scratch);
            if i + 1 < net.len() {
                match self.activation {
                    Activation::Tanh => scratch.iter_mut().for_each(|v| *v = v.tanh()),
                    Activation::Relu => scratch.iter_mut().for_each(|v| *v = v.max(0.0)),
                }
            }
            std::mem::swap(out, scratch);
        }
    }

    /// Actor outputs `[rows, n_outputs]` and values `[rows]` for row-major observations.
    pub fn forward(&self, obs: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let obs_dim = self.actor[0].inputs;
        let rows = obs.len() / obs_dim;
        let n_out = self.actor.last().map_or(0, Layer::outputs);
        let mut outputs = Vec::with_capacity(rows * n_out);
        let mut values = Vec::with_capacity(rows);
        let (mut y, mut scratch) = (Vec::new(), Vec::new());
        for x in obs.chunks_exact(obs_dim) {
            self.run(&self.actor, x, &mut y, &mut scratch);
            outputs.extend_from_slice(&y);
            self.run(&self.critic, x, &mut y, &mut scratch);
            values.push(y[0]);
        }
        (outputs, values)
    }
}
