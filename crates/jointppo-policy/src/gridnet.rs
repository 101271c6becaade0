//! The gridnet's actor in plain Rust, for acting (the architecture is documented at
//! [`crate::network::NetworkConfig::Gridnet`]): per encoder block a 3x3 convolution with
//! padding 1 (a product over unfolded patches), a 3x3 max-pool at stride 2 with padding
//! 1 and ReLU; per decoder block a 3x3 transposed convolution at stride 2 (padding 1, output
//! padding 1: each block doubles the height and width), ReLU between them; the last block's
//! input cut to what the observation's `H x W` cells read, its output cropped to them. Nothing here depends on the map size but the
//! buffers, so one set of weights serves every map. Held to the libtorch forward within 1e-5
//! (the core's tests/policy_file.rs).

use crate::cnn::{bias_relu, matmul, Weights};
use crate::widest;

/// `(inputs, outputs)` channels of one block.
pub type Block = (usize, usize);

/// `(inputs, outputs)` channels of the gridnet's encoder convolutions and decoder transposed
/// convolutions for `planes` input planes: the decoder mirrors the encoder and ends in
/// `per_cell` channels, one per output of a cell (its entity logit and its logits of the later
/// heads).
pub fn gridnet_shapes(
    planes: usize,
    channels: &[usize],
    per_cell: usize,
) -> (Vec<Block>, Vec<Block>) {
    let inputs = std::iter::once(planes).chain(channels.iter().copied());
    let encoder: Vec<Block> = inputs.zip(channels.iter().copied()).collect();
    let decoder = encoder
        .iter()
        .rev()
        .enumerate()
        .map(|(i, &(down_in, down_out))| {
            (
                down_out,
                if i + 1 == channels.len() {
                    per_cell
                } else {
                    down_in
                },
            )
        })
        .collect();
    (encoder, decoder)
}

/// A `[channels, height, width]` feature map, row-major.
struct Map {
    data: Vec<f32>,
    channels: usize,
    height: usize,
    width: usize,
}

/// The actor of a gridnet policy.
#[derive(Clone, Debug)]
pub struct PlainGridnet {
    obs_shape: [usize; 3],
    /// `[out, in, 3, 3]` convolutions.
    encoder: Vec<Weights>,
    /// The transposed convolutions (libtorch's `[in, out, 3, 3]`), as nine `[out, in]` weights
    /// per layer (see [`per_entry`]) and the bias.
    decoder: Vec<(Vec<Vec<f32>>, Vec<f32>)>,
    /// Whether observations are zero-padded maps, each read at its own extent
    /// (`NetworkConfig::Gridnet`'s `padded`).
    padded: bool,
}

impl Map {
    /// The rows and columns up to the last that holds a nonzero value (at least one each, so
    /// that an all-zero map keeps a cell): a padded map's own size.
    fn extent(&self) -> (usize, usize) {
        let (mut rows, mut columns) = (1, 1);
        for (i, &v) in self.data.iter().enumerate() {
            if v != 0.0 {
                let cell = i % (self.height * self.width);
                rows = rows.max(cell / self.width + 1);
                columns = columns.max(cell % self.width + 1);
            }
        }
        (rows, columns)
    }

    /// The first `height` rows and `width` columns (at most all of them).
    fn cropped(self, height: usize, width: usize) -> Map {
        let (h, w) = (height.min(self.height), width.min(self.width));
        if (h, w) == (self.height, self.width) {
            return self;
        }
        let mut data = Vec::with_capacity(self.channels * h * w);
        for c in 0..self.channels {
            for y in 0..h {
                let row = (c * self.height + y) * self.width;
                data.extend_from_slice(&self.data[row..row + w]);
            }
        }
        Map {
            data,
            channels: self.channels,
            height: h,
            width: w,
        }
    }
}

/// Below this many pixels a product runs as dot products over the weights' rows: packing the
/// weights for a blocked product (`matrixmultiply`) would cost as much as the product itself
/// (the deep layers see a few cells through hundreds of channels).
const FEW_PIXELS: usize = 32;

widest! {
    /// `c[m, n] = a[m, k] b[k, n]`, row-major, given `b_t`, `b` transposed (`[n, k]`
    /// row-major).
    fn product(m: usize, k: usize, n: usize, a: &[f32], b_t: &[f32], c: &mut [f32]) {
        if n >= FEW_PIXELS {
            matmul(m, k, n, a, (k, 1), b_t, (1, k), c);
            return;
        }
        for (a_row, c_row) in a.chunks_exact(k).zip(c.chunks_exact_mut(n)) {
            for (b_row, out) in b_t.chunks_exact(k).zip(c_row.iter_mut()) {
                *out = dot(a_row, b_row);
            }
        }
    }
}

/// `sum(x[i] * y[i])` in 16 lanes (the compiler vectorises the lanes, as wide as `product`
/// is compiled for).
#[inline(always)]
fn dot(x: &[f32], y: &[f32]) -> f32 {
    let mut lanes = [0f32; 16];
    let (xs, ys) = (x.chunks_exact(16), y.chunks_exact(16));
    let tail: f32 = xs
        .remainder()
        .iter()
        .zip(ys.remainder())
        .map(|(a, b)| a * b)
        .sum();
    for (a, b) in xs.zip(ys) {
        for l in 0..16 {
            lanes[l] += a[l] * b[l];
        }
    }
    lanes.iter().sum::<f32>() + tail
}

/// 3x3 convolution, stride 1, padding 1: `[in, h, w]` to `[out, h, w]`, bias added.
fn conv3x3(x: &Map, (weight, bias): &Weights) -> Map {
    let (c, h, w) = (x.channels, x.height, x.width);
    let (p, k) = (h * w, c * 9);
    // Unfolded patches, one row per output pixel: `(channel, ky, kx)` along it.
    let mut patches = vec![0f32; p * k];
    for oy in 0..h {
        for ox in 0..w {
            let row = &mut patches[(oy * w + ox) * k..][..k];
            for ky in 0..3 {
                let Some(iy) = (oy + ky).checked_sub(1).filter(|&iy| iy < h) else {
                    continue;
                };
                for kx in 0..3 {
                    if let Some(ix) = (ox + kx).checked_sub(1).filter(|&ix| ix < w) {
                        for ci in 0..c {
                            row[ci * 9 + ky * 3 + kx] = x.data[(ci * h + iy) * w + ix];
                        }
                    }
                }
            }
        }
    }
    let out = bias.len();
    let mut data = vec![0f32; out * p];
    product(out, k, p, weight, &patches, &mut data);
    bias_relu(&mut data, bias, false, false);
    Map {
        data,
        channels: out,
        height: h,
        width: w,
    }
}

/// 3x3 max-pool, stride 2, padding 1 (padding never wins), then ReLU.
fn pool_relu(x: &Map) -> Map {
    let (h, w) = (x.height.div_ceil(2), x.width.div_ceil(2));
    let mut data = vec![0f32; x.channels * h * w];
    for c in 0..x.channels {
        let plane = &x.data[c * x.height * x.width..][..x.height * x.width];
        for oy in 0..h {
            for ox in 0..w {
                let mut best = f32::NEG_INFINITY;
                for iy in (2 * oy).saturating_sub(1)..(2 * oy + 2).min(x.height) {
                    for ix in (2 * ox).saturating_sub(1)..(2 * ox + 2).min(x.width) {
                        best = best.max(plane[iy * x.width + ix]);
                    }
                }
                data[(c * h + oy) * w + ox] = best.max(0.0);
            }
        }
    }
    Map {
        data,
        channels: x.channels,
        height: h,
        width: w,
    }
}

/// 3x3 transposed convolution, stride 2, padding 1, output padding 1: `[in, h, w]` to `[out,
/// 2h, 2w]`, bias added, then ReLU if `relu`. Input cell `(iy, ix)` reaches output cell
/// `(2 iy - 1 + ky, 2 ix - 1 + kx)` through kernel entry `(ky, kx)`: one product per kernel
/// entry (`entries[ky * 3 + kx]`, its `[out, in]` weights), scattered.
fn conv_transpose3x3(x: &Map, entries: &[Vec<f32>], bias: &[f32], relu: bool) -> Map {
    let (c, h, w) = (x.channels, x.height, x.width);
    let out = bias.len();
    let (oh, ow) = (2 * h, 2 * w);
    let p = h * w;
    // The input one row per pixel, as the products take it.
    let mut pixels = vec![0f32; p * c];
    for (ci, plane) in x.data.chunks_exact(p).enumerate() {
        for (pix, &v) in plane.iter().enumerate() {
            pixels[pix * c + ci] = v;
        }
    }
    let mut data = vec![0f32; out * oh * ow];
    let mut products = vec![0f32; out * p];
    for ky in 0..3 {
        for kx in 0..3 {
            product(out, c, p, &entries[ky * 3 + kx], &pixels, &mut products);
            for co in 0..out {
                for iy in 0..h {
                    let Some(oy) = (2 * iy + ky).checked_sub(1) else {
                        continue;
                    };
                    for ix in 0..w {
                        if let Some(ox) = (2 * ix + kx).checked_sub(1) {
                            data[(co * oh + oy) * ow + ox] += products[co * p + iy * w + ix];
                        }
                    }
                }
            }
        }
    }
    bias_relu(&mut data, bias, false, relu);
    Map {
        data,
        channels: out,
        height: oh,
        width: ow,
    }
}

/// A transposed convolution's `[in, out, 3, 3]` weights as nine `[out, in]` matrices, one per
/// kernel entry.
fn per_entry((weight, bias): &Weights) -> (Vec<Vec<f32>>, Vec<f32>) {
    let out = bias.len();
    let inputs = weight.len() / (9 * out);
    let entries = (0..9)
        .map(|e| {
            let mut m = vec![0f32; out * inputs];
            for ci in 0..inputs {
                for co in 0..out {
                    m[co * inputs + ci] = weight[(ci * out + co) * 9 + e];
                }
            }
            m
        })
        .collect();
    (entries, bias.clone())
}

impl PlainGridnet {
    /// An actor of these weights for observations of `obs_shape`; the shapes must be those
    /// [`crate::policy`] expects (it checks them against the config before building this).
    pub fn new(obs_shape: [usize; 3], encoder: Vec<Weights>, decoder: Vec<Weights>) -> Self {
        PlainGridnet {
            obs_shape,
            encoder,
            decoder: decoder.iter().map(per_entry).collect(),
            padded: false,
        }
    }

    /// The same actor reading each observation at its own extent where `padded`.
    pub fn padded(self, padded: bool) -> Self {
        PlainGridnet { padded, ..self }
    }

    /// The same weights for observations of `obs_shape` (another map size).
    pub fn for_shape(&self, obs_shape: [usize; 3]) -> Self {
        PlainGridnet {
            obs_shape,
            ..self.clone()
        }
    }

    /// Actor outputs for row-major observations `[rows, c*h*w]`: per row the `h*w` cells'
    /// entity logits, then per cell its logits of the later heads. A padded row's cells
    /// outside its extent get zeros.
    pub fn actor_outputs(&self, obs: &[f32]) -> Vec<f32> {
        let [channels, height, width] = self.obs_shape;
        let cells = height * width;
        let per_cell = self.decoder.last().map_or(0, |(_, b)| b.len());
        let mut out = Vec::with_capacity(obs.len() / (channels * cells) * cells * per_cell);
        for x in obs.chunks_exact(channels * cells) {
            let map = Map {
                data: x.to_vec(),
                channels,
                height,
                width,
            };
            let (rows, columns) = match self.padded {
                true => map.extent(),
                false => (height, width),
            };
            if (rows, columns) == (height, width) {
                out.extend(self.map_outputs(map, per_cell));
                continue;
            }
            // The map as it is, unpadded; its outputs written back on the padded cells.
            let inside = self.map_outputs(map.cropped(rows, columns), per_cell);
            let (logits, later) = inside.split_at(rows * columns);
            let mut padded = vec![0.0; cells * per_cell];
            let (padded_logits, padded_later) = padded.split_at_mut(cells);
            let stride = per_cell - 1;
            for y in 0..rows {
                let (from, to) = (y * columns, y * width);
                padded_logits[to..to + columns].copy_from_slice(&logits[from..from + columns]);
                padded_later[to * stride..(to + columns) * stride]
                    .copy_from_slice(&later[from * stride..(from + columns) * stride]);
            }
            out.extend(padded);
        }
        out
    }

    /// One observation's outputs, as [`PlainGridnet::actor_outputs`] lays them out, for its
    /// cells.
    fn map_outputs(&self, mut map: Map, per_cell: usize) -> Vec<f32> {
        let (height, width) = (map.height, map.width);
        let cells = height * width;
        for block in &self.encoder {
            map = pool_relu(&conv3x3(&map, block));
        }
        for (i, block) in self.decoder.iter().enumerate() {
            let last = i + 1 == self.decoder.len();
            if last {
                // The map's output rows read input rows up to `height / 2` only (columns
                // alike): cut the rest before the widest layer, not after.
                map = map.cropped(height / 2 + 1, width / 2 + 1);
            }
            map = conv_transpose3x3(&map, &block.0, &block.1, !last);
        }
        let at = |c: usize, cell: usize| {
            map.data[(c * map.height + cell / width) * map.width + cell % width]
        };
        let mut out = Vec::with_capacity(cells * per_cell);
        out.extend((0..cells).map(|cell| at(0, cell)));
        for cell in 0..cells {
            out.extend((1..per_cell).map(|c| at(c, cell)));
        }
        out
    }
}
