//! The gridnet in libtorch, for training (the architecture is documented at
//! `NetworkConfig::Gridnet`): the encoder, the decoder but its last layer, the critic, and
//! the last layer, [`CellHead`], which gives every cell's outputs for acting and, for
//! training, only what the heads read: every cell's entity logit and the chosen cell's logits
//! of the later heads. A padded batch (maps of several sizes) is read in groups of one map
//! size, each cropped to its map, so that every sample gives what its map unpadded would at
//! the cost of its own size.

use std::collections::BTreeMap;

use tch::nn::{self, Module};
use tch::{Kind, Tensor};

use jointppo_policy::gridnet::gridnet_shapes;
use jointppo_policy::network::GRIDNET_CRITIC_HIDDEN;

use super::init::{linear, orthogonal_4d};

/// The gridnet's last layer: a 3x3 transposed convolution at stride 2 (padding 1, output
/// padding 1) to `per_cell` channels, cropped to the map's cells and laid on the canvas.
#[derive(Debug)]
struct CellHead {
    /// `[in, per_cell, 3, 3]`.
    ws: Tensor,
    /// `[per_cell]`.
    bs: Tensor,
}

fn deconv_config() -> nn::ConvTransposeConfig {
    nn::ConvTransposeConfig {
        stride: 2,
        padding: 1,
        output_padding: 1,
        bs_init: nn::Init::Const(0.0),
        ..Default::default()
    }
}

/// The gridnet: its encoder, its decoder but the last layer, that layer and the critic.
#[derive(Debug)]
pub struct Gridnet {
    /// `[-1, C, H, W]`, the observations' shape.
    shape: [i64; 4],
    encoder: Vec<nn::Conv2D>,
    decoder: Vec<nn::ConvTranspose2D>,
    cells: CellHead,
    /// The critic's MLP, on the encoder's features averaged over the map.
    critic: nn::Sequential,
    /// Observations are zero-padded maps, each read at its own size ([`MapSizes`]).
    padded: bool,
}

/// A padded batch's samples grouped by their own map's size, each group read as that map
/// unpadded (the network's cost is each map's own, not the canvas's).
struct MapSizes {
    /// Each size, `[rows, columns]`, and its samples' indices (`[n]` int64).
    groups: Vec<([i64; 2], Tensor)>,
    /// Where each sample of the batch is in the groups' concatenation.
    order: Tensor,
}

impl MapSizes {
    /// The groups of `x` (`[B, C, H, W]`), each sample's size its rows and columns up to its
    /// last nonzero cell (at least one), or `None` where every sample fills the canvas.
    fn of(x: &Tensor) -> Option<MapSizes> {
        let size = x.size();
        // A sum, not `ne(0).any`: a tenth of the time on a CPU.
        let occupied = x
            .abs()
            .sum_dim_intlist([1i64].as_slice(), false, Kind::Float)
            .gt(0.0);
        let last = |any: Tensor, n: i64| {
            let place = Tensor::arange_start(1, n + 1, (Kind::Int64, x.device()));
            let last = (any.to_kind(Kind::Int64) * place)
                .amax([1i64].as_slice(), false)
                .clamp_min(1);
            Vec::<i64>::try_from(&last).expect("an int64 vector")
        };
        let rows = last(occupied.any_dim(2, false), size[2]);
        let columns = last(occupied.any_dim(1, false), size[3]);
        if rows.iter().all(|&r| r == size[2]) && columns.iter().all(|&c| c == size[3]) {
            return None;
        }
        let mut by_size: BTreeMap<[i64; 2], Vec<i64>> = BTreeMap::new();
        for (i, size) in rows.into_iter().zip(columns).enumerate() {
            by_size.entry(size.into()).or_default().push(i as i64);
        }
        let concatenated: Vec<i64> = by_size.values().flatten().copied().collect();
        let order = Tensor::from_slice(&concatenated)
            .to_device(x.device())
            .argsort(0, false);
        let groups = by_size
            .into_iter()
            .map(|(size, rows)| (size, Tensor::from_slice(&rows).to_device(x.device())))
            .collect();
        Some(MapSizes { groups, order })
    }

    /// Each group's samples of `x` (`[B, C, H, W]`) cropped to their size, through `read`
    /// (with the size and the samples' indices), whose results (`[n, ...]` each) are put back
    /// in the batch's order.
    fn map<const N: usize>(
        &self,
        x: &Tensor,
        mut read: impl FnMut(&Tensor, [i64; 2], &Tensor) -> [Tensor; N],
    ) -> [Tensor; N] {
        let mut parts: [Vec<Tensor>; N] = std::array::from_fn(|_| Vec::new());
        for (size @ [rows, columns], samples) in &self.groups {
            let crop = x
                .index_select(0, samples)
                .narrow(2, 0, *rows)
                .narrow(3, 0, *columns);
            for (part, out) in parts.iter_mut().zip(read(&crop, *size, samples)) {
                part.push(out);
            }
        }
        parts.map(|p| Tensor::cat(&p, 0).index_select(0, &self.order))
    }
}

impl Gridnet {
    /// The layers under `p` for observations `[c, h, w]`, `channels` per encoder block and
    /// `per_cell` outputs per cell, the last layer's weights at `actor_gain`.
    pub fn new(
        p: &nn::Path,
        [c, h, w]: [usize; 3],
        channels: &[usize],
        per_cell: usize,
        actor_gain: f64,
        padded: bool,
    ) -> Self {
        let (down, up) = gridnet_shapes(c, channels, per_cell);
        let encoder = down
            .iter()
            .enumerate()
            .map(|(i, &(inputs, outputs))| {
                let cfg = nn::ConvConfig {
                    padding: 1,
                    bs_init: nn::Init::Const(0.0),
                    ..Default::default()
                };
                let conv = nn::conv2d(p / "encoder" / i, inputs as i64, outputs as i64, 3, cfg);
                orthogonal_4d(&conv.ws, 2f64.sqrt());
                conv
            })
            .collect();
        let mut decoder: Vec<_> = up
            .iter()
            .enumerate()
            .map(|(i, &(inputs, outputs))| {
                let deconv = nn::conv_transpose2d(
                    p / "decoder" / i,
                    inputs as i64,
                    outputs as i64,
                    3,
                    deconv_config(),
                );
                let gain = if i + 1 == up.len() {
                    actor_gain
                } else {
                    2f64.sqrt()
                };
                orthogonal_4d(&deconv.ws, gain);
                deconv
            })
            .collect();
        let last = decoder.pop().expect("validated: at least one block");
        let cells = CellHead {
            ws: last.ws,
            bs: last.bs.expect("the decoder's layers have biases"),
        };
        let features = *channels.last().expect("validated: at least one block");
        let critic = nn::seq()
            .add(linear(
                p / "critic" / 0,
                features,
                GRIDNET_CRITIC_HIDDEN,
                2f64.sqrt(),
            ))
            .add_fn(|x| x.relu())
            .add(linear(p / "critic" / 1, GRIDNET_CRITIC_HIDDEN, 1, 1.0));
        Gridnet {
            shape: [-1, c as i64, h as i64, w as i64],
            encoder,
            decoder,
            cells,
            critic,
            padded,
        }
    }

    /// Every canvas cell's outputs `[B, cells * per_cell]` (see [`CellHead::all`]; on a
    /// padded batch zero past each map) and the values `[B]`, for observations `[B, C*H*W]`.
    pub fn forward(&self, obs: &Tensor) -> (Tensor, Tensor) {
        let x = obs.view(self.shape);
        let read = |x: &Tensor, map| {
            let encoded = self.encode(x);
            let values = self.values(&encoded);
            (self.cells.all(&self.decode(encoded), map), values)
        };
        let Some(sizes) = self.map_sizes(&x) else {
            return read(&x, self.canvas());
        };
        // Each group's outputs written straight into the batch's: they are the widest tensor
        // of acting, and a concatenation would copy them twice more.
        let per_cell = self.cells.per_cell();
        let [h, w] = self.canvas();
        let mut outputs = Tensor::zeros([x.size()[0], h * w * per_cell], (x.kind(), x.device()));
        let [values] = sizes.map(&x, |crop, map, samples| {
            let (group, values) = read(crop, map);
            let columns = CellHead::canvas_positions(map, self.canvas(), per_cell, x.device());
            let _ = outputs.index_put_(
                &[Some(samples.unsqueeze(1)), Some(columns.unsqueeze(0))],
                &group,
                false,
            );
            [values]
        });
        (outputs, values)
    }

    /// What the heads read for the chosen cells `entities` (`[B]` int64, canvas cells), see
    /// [`CellHead::chosen`], and the values `[B]`.
    pub fn forward_chosen(&self, obs: &Tensor, entities: &Tensor) -> (Tensor, Tensor) {
        let [outputs, values] = self.by_map_size(obs, |x, map, samples| {
            let encoded = self.encode(x);
            let values = self.values(&encoded);
            let entities =
                samples.map_or_else(|| entities.shallow_clone(), |s| entities.index_select(0, s));
            let features = self.decode(encoded);
            [
                self.cells.chosen(&features, &entities, map, self.canvas()),
                values,
            ]
        });
        (outputs, values)
    }

    /// The values `[B]` only.
    pub fn value(&self, obs: &Tensor) -> Tensor {
        let [values] = self.by_map_size(obs, |x, _, _| [self.values(&self.encode(x))]);
        values
    }

    /// The canvas, `[H, W]`: the observations' map.
    fn canvas(&self) -> [i64; 2] {
        [self.shape[2], self.shape[3]]
    }

    /// `read(maps, size, samples)` on the observations `[B, C*H*W]` as maps `[B, C, H, W]`:
    /// once on the whole batch (`samples` `None`), or on a padded batch once per map size,
    /// its samples cropped to it.
    fn by_map_size<const N: usize>(
        &self,
        obs: &Tensor,
        mut read: impl FnMut(&Tensor, [i64; 2], Option<&Tensor>) -> [Tensor; N],
    ) -> [Tensor; N] {
        let x = obs.view(self.shape);
        match self.map_sizes(&x) {
            None => read(&x, self.canvas(), None),
            Some(sizes) => sizes.map(&x, |crop, size, samples| read(crop, size, Some(samples))),
        }
    }

    /// A padded batch's map sizes (`None` unpadded, or where every map fills the canvas).
    fn map_sizes(&self, x: &Tensor) -> Option<MapSizes> {
        self.padded.then(|| MapSizes::of(x)).flatten()
    }

    /// The encoder's features of maps `[B, C, h, w]`.
    fn encode(&self, x: &Tensor) -> Tensor {
        // Channels-last strides (an NHWC copy seen as NCHW): libtorch's convolutions keep them and
        // its max pool then runs its vectorised kernel. Forward and backward of the encoder, the
        // decoder and every cell's outputs took 0.91x the time of the contiguous layout (batch 384,
        // one thread, five interleaved rounds; session 11).
        let mut x = x.permute([0, 2, 3, 1]).contiguous().permute([0, 3, 1, 2]);
        for conv in &self.encoder {
            x = conv.forward(&x).max_pool2d(3, 2, 1, 1, false).relu();
        }
        x
    }

    /// The decoder but its last layer on the encoder's features.
    fn decode(&self, encoded: Tensor) -> Tensor {
        self.decoder
            .iter()
            .fold(encoded, |x, deconv| deconv.forward(&x).relu())
    }

    /// The critic on the encoder's features averaged over the map.
    fn values(&self, encoded: &Tensor) -> Tensor {
        let pooled = encoded.mean_dim([2i64, 3].as_slice(), false, Kind::Float);
        self.critic.forward(&pooled).squeeze_dim(1)
    }
}

impl CellHead {
    /// The layer over `channels` output channels of the weights, cropped to the map's
    /// `[height, width]` and laid at the top-left corner of the `canvas`, zero beyond. Output
    /// row `oy` reads input rows up to `(oy + 1) / 2`, so the map's rows need only the first
    /// `height / 2 + 1` (columns alike): the rest of the input is cut before, not after.
    fn cells(
        &self,
        x: &Tensor,
        channels: i64,
        [height, width]: [i64; 2],
        canvas: [i64; 2],
    ) -> Tensor {
        let cfg = deconv_config();
        let size = x.size();
        let rows = (height / 2 + 1).min(size[2]);
        let columns = (width / 2 + 1).min(size[3]);
        let map = x
            .narrow(2, 0, rows)
            .narrow(3, 0, columns)
            .conv_transpose2d(
                &self.ws.narrow(1, 0, channels),
                Some(&self.bs.narrow(0, 0, channels)),
                [cfg.stride; 2],
                [cfg.padding; 2],
                [cfg.output_padding; 2],
                1,
                [1; 2],
            )
            .narrow(2, 0, height)
            .narrow(3, 0, width);
        if [height, width] == canvas {
            map
        } else {
            map.constant_pad_nd([0, canvas[1] - width, 0, canvas[0] - height])
        }
    }

    /// Outputs per cell.
    fn per_cell(&self) -> i64 {
        self.bs.size()[0]
    }

    /// Every cell's outputs `[B, cells * per_cell]` from the decoder's `[B, in, H', W']` of
    /// maps of size `map`: the cells' entity logits (channel 0), then per cell its other
    /// channels.
    fn all(&self, x: &Tensor, map: [i64; 2]) -> Tensor {
        let per_cell = self.per_cell();
        let map = self.cells(x, per_cell, map, map);
        let batch = map.size()[0];
        Tensor::cat(
            &[
                map.select(1, 0).reshape([batch, -1]),
                map.narrow(1, 1, per_cell - 1)
                    .permute([0, 2, 3, 1])
                    .reshape([batch, -1]),
            ],
            1,
        )
    }

    /// Where [`CellHead::all`]'s outputs of a `map` go in the same layout of the `canvas`
    /// (the map at its top-left corner): `[cells * per_cell]` int64.
    fn canvas_positions(
        [h, w]: [i64; 2],
        [height, width]: [i64; 2],
        per_cell: i64,
        device: tch::Device,
    ) -> Tensor {
        let cell = |y: i64, x: i64| y * width + x;
        let cells = (0..h).flat_map(|y| (0..w).map(move |x| (y, x)));
        let entities = cells.clone().map(|(y, x)| cell(y, x));
        let later = cells.flat_map(|(y, x)| {
            (0..per_cell - 1).map(move |k| height * width + cell(y, x) * (per_cell - 1) + k)
        });
        let positions: Vec<i64> = entities.chain(later).collect();
        Tensor::from_slice(&positions).to_device(device)
    }

    /// The canvas cells' entity logits (zero past the map) and, of canvas cell `entities[b]`
    /// (`[B]` int64, inside the map), the other channels: `[B, cells + per_cell - 1]`. The
    /// chosen cell's outputs are its 3x3 transposed convolution written out: output cell
    /// `(oy, ox)` reads input cell `((oy + 1 - ky) / 2, (ox + 1 - kx) / 2)` through kernel
    /// entry `(ky, kx)` where both are whole and inside.
    fn chosen(&self, x: &Tensor, entities: &Tensor, map: [i64; 2], canvas: [i64; 2]) -> Tensor {
        let size = x.size();
        let (batch, inputs, h, w) = (size[0], size[1], size[2], size[3]);
        let per_cell = self.bs.size()[0];
        let entity_logits = self.cells(x, 1, map, canvas).reshape([batch, -1]);
        let (oy, ox) = (
            entities.divide_scalar_mode(canvas[1], "floor"),
            entities.remainder(canvas[1]),
        );
        let taps = Tensor::arange(3, (Kind::Int64, x.device()));
        // `[B, 3]` input rows (columns) of the three kernel rows (columns), and where they are.
        let source = |o: &Tensor, n: i64| {
            let shifted = o.unsqueeze(1) + 1 - &taps;
            let whole = shifted
                .remainder(2)
                .eq(0)
                .logical_and(&shifted.ge(0))
                .logical_and(&shifted.lt(2 * n));
            (
                shifted.divide_scalar_mode(2, "floor").clamp(0, n - 1),
                whole,
            )
        };
        let (iy, y_ok) = source(&oy, h);
        let (ix, x_ok) = source(&ox, w);
        // `[B, 9]` in kernel order (ky, kx).
        let index = (iy.unsqueeze(2) * w + ix.unsqueeze(1)).reshape([batch, 9]);
        let inside = y_ok
            .unsqueeze(2)
            .logical_and(&x_ok.unsqueeze(1))
            .reshape([batch, 1, 9])
            .to_kind(x.kind());
        let patches = x.reshape([batch, inputs, h * w]).gather(
            2,
            &index.unsqueeze(1).expand([batch, inputs, 9], false),
            false,
        ) * inside;
        // `[in, 9, per_cell - 1]`, matching the patches' `(in, tap)` order.
        let weights = self
            .ws
            .narrow(1, 1, per_cell - 1)
            .reshape([inputs, per_cell - 1, 9])
            .permute([0, 2, 1])
            .reshape([inputs * 9, per_cell - 1]);
        let later = patches.reshape([batch, inputs * 9]).matmul(&weights)
            + self.bs.narrow(0, 1, per_cell - 1);
        Tensor::cat(&[entity_logits, later], 1)
    }
}
