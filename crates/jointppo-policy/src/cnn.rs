//! The Gym-microRTS CNN's actor in plain Rust, for acting: Conv(3x3, stride 2, 16) ReLU,
//! Conv(2x2, 32) ReLU, flatten, Linear(256) ReLU, the actor head. The convolutions are matrix
//! products over unfolded patches and the linear layers products over all rows at once
//! (`matrixmultiply`); held to the libtorch forward within 1e-5 (the core's
//! tests/policy_file.rs).

/// The sizes of one observation through the trunk.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrunkSizes {
    /// Input channels.
    pub channels: usize,
    /// Input height.
    pub height: usize,
    /// Input width.
    pub width: usize,
    /// After the first convolution (3x3, stride 2, no padding).
    pub h1: usize,
    /// Width after the first convolution.
    pub w1: usize,
    /// After the second (2x2, stride 1).
    pub h2: usize,
    /// Width after the second convolution.
    pub w2: usize,
}

/// Channels of the two convolutions and width of the trunk's linear layer.
pub const CONV1: usize = 16;
/// Channels of the second convolution.
pub const CONV2: usize = 32;
/// Width of the trunk's linear layer (the features the heads read).
pub const FEATURES: usize = 256;

impl TrunkSizes {
    /// The sizes for observations of shape `[c, h, w]` (`h`, `w` at least 4).
    pub fn new([channels, height, width]: [usize; 3]) -> Self {
        let (h1, w1) = ((height - 3) / 2 + 1, (width - 3) / 2 + 1);
        TrunkSizes {
            channels,
            height,
            width,
            h1,
            w1,
            h2: h1 - 1,
            w2: w1 - 1,
        }
    }

    /// The inputs of the trunk's linear layer (the flattened second convolution).
    pub fn flat(&self) -> usize {
        CONV2 * self.h2 * self.w2
    }
}

/// `(weight, bias)` of one layer, row-major (`tch`'s layouts: `[out, in, k, k]`, `[out, in]`).
pub type Weights = (Vec<f32>, Vec<f32>);

/// The actor of a CNN policy.
#[derive(Clone, Debug)]
pub struct PlainCnn {
    sizes: TrunkSizes,
    conv1: Weights,
    conv2: Weights,
    fc: Weights,
    head: Weights,
    n_outputs: usize,
}

/// `c[m, n] = a[m, k] b[k, n]` with the given (row, column) strides of `a` and `b`; `c` is
/// row-major and overwritten.
#[allow(clippy::too_many_arguments)]
pub(crate) fn matmul(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    sa: (usize, usize),
    b: &[f32],
    sb: (usize, usize),
    c: &mut [f32],
) {
    assert!(a.len() > (m - 1) * sa.0 + (k - 1) * sa.1);
    assert!(b.len() > (k - 1) * sb.0 + (n - 1) * sb.1);
    assert_eq!(c.len(), m * n);
    // SAFETY: the asserts above keep every index sgemm reads or writes inside the slices.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            sa.0 as isize,
            sa.1 as isize,
            b.as_ptr(),
            sb.0 as isize,
            sb.1 as isize,
            0.0,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

/// Adds `bias[i]` to each row `i` of `[bias.len(), n]` (a convolution's channel) or, with
/// `per_column`, to each column of `[rows, bias.len()]`; then ReLU if `relu`.
pub(crate) fn bias_relu(x: &mut [f32], bias: &[f32], per_column: bool, relu: bool) {
    let n = if per_column {
        bias.len()
    } else {
        x.len() / bias.len()
    };
    for (i, row) in x.chunks_exact_mut(n).enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v += if per_column { bias[j] } else { bias[i] };
            if relu {
                *v = v.max(0.0);
            }
        }
    }
}

impl PlainCnn {
    /// An actor of these weights; the shapes must be those [`crate::policy`] expects (it
    /// checks them against the config before building this).
    pub fn new(
        obs_shape: [usize; 3],
        conv1: Weights,
        conv2: Weights,
        fc: Weights,
        head: Weights,
    ) -> Self {
        let n_outputs = head.1.len();
        PlainCnn {
            sizes: TrunkSizes::new(obs_shape),
            conv1,
            conv2,
            fc,
            head,
            n_outputs,
        }
    }

    /// Actor outputs `[rows, n_outputs]` for row-major observations `[rows, c*h*w]`.
    pub fn actor_outputs(&self, obs: &[f32]) -> Vec<f32> {
        let s = self.sizes;
        let obs_dim = s.channels * s.height * s.width;
        let rows = obs.len() / obs_dim;
        if rows == 0 {
            return Vec::new();
        }
        let (p1, p2) = (s.h1 * s.w1, s.h2 * s.w2);
        let mut features = vec![0f32; rows * s.flat()];
        let mut cols1 = vec![0f32; s.channels * 9 * p1];
        let mut out1 = vec![0f32; CONV1 * p1];
        let mut cols2 = vec![0f32; CONV1 * 4 * p2];
        for (x, feat) in obs
            .chunks_exact(obs_dim)
            .zip(features.chunks_exact_mut(s.flat()))
        {
            // Unfold 3x3 patches at stride 2: row (channel, ky, kx), column (oy, ox).
            for c in 0..s.channels {
                for ky in 0..3 {
                    for kx in 0..3 {
                        let r = (c * 9 + ky * 3 + kx) * p1;
                        for oy in 0..s.h1 {
                            let src = c * s.height * s.width + (oy * 2 + ky) * s.width + kx;
                            for ox in 0..s.w1 {
                                cols1[r + oy * s.w1 + ox] = x[src + ox * 2];
                            }
                        }
                    }
                }
            }
            matmul(
                CONV1,
                s.channels * 9,
                p1,
                &self.conv1.0,
                (s.channels * 9, 1),
                &cols1,
                (p1, 1),
                &mut out1,
            );
            bias_relu(&mut out1, &self.conv1.1, false, true);
            // Unfold 2x2 patches at stride 1 of the first convolution's `[16, h1, w1]`.
            for c in 0..CONV1 {
                for ky in 0..2 {
                    for kx in 0..2 {
                        let r = (c * 4 + ky * 2 + kx) * p2;
                        for oy in 0..s.h2 {
                            let src = c * p1 + (oy + ky) * s.w1 + kx;
                            cols2[r + oy * s.w2..r + (oy + 1) * s.w2]
                                .copy_from_slice(&out1[src..src + s.w2]);
                        }
                    }
                }
            }
            // `[32, h2, w2]` row-major is the flattening libtorch's `flatten(1, -1)` gives.
            matmul(
                CONV2,
                CONV1 * 4,
                p2,
                &self.conv2.0,
                (CONV1 * 4, 1),
                &cols2,
                (p2, 1),
                feat,
            );
            bias_relu(feat, &self.conv2.1, false, true);
        }
        // Both linear layers over all rows: `x W^T + b`.
        let mut hidden = vec![0f32; rows * FEATURES];
        matmul(
            rows,
            s.flat(),
            FEATURES,
            &features,
            (s.flat(), 1),
            &self.fc.0,
            (1, s.flat()),
            &mut hidden,
        );
        bias_relu(&mut hidden, &self.fc.1, true, true);
        let mut out = vec![0f32; rows * self.n_outputs];
        matmul(
            rows,
            FEATURES,
            self.n_outputs,
            &hidden,
            (FEATURES, 1),
            &self.head.0,
            (1, FEATURES),
            &mut out,
        );
        bias_relu(&mut out, &self.head.1, true, false);
        out
    }
}
