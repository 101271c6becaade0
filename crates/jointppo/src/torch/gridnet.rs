//! The gridnet in libtorch, for training (the architecture is documented at
//! `NetworkConfig::Gridnet`): the encoder, the decoder but its last layer, the critic, and
//! the last layer, [`CellHead`], which gives every cell's outputs for acting and, for
//! training, only what the heads read: every cell's entity logit and the chosen cell's logits
//! of the later heads. On a padded batch (maps of several sizes) every layer is masked to
//! each sample's own map, so that it gives what the map unpadded would.

use tch::nn::{self, Module};
use tch::{Kind, Tensor};

use jointppo_policy::gridnet::gridnet_shapes;
use jointppo_policy::network::GRIDNET_CRITIC_HIDDEN;

use super::init::{linear, orthogonal_4d};

/// The gridnet's last layer: a 3x3 transposed convolution at stride 2 (padding 1, output
/// padding 1) to `per_cell` channels, cropped to the map's `height x width` cells.
#[derive(Debug)]
pub struct CellHead {
    /// `[in, per_cell, 3, 3]`.
    ws: Tensor,
    /// `[per_cell]`.
    bs: Tensor,
    height: i64,
    width: i64,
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
    /// Observations are zero-padded maps, each read at its own [`Extents`].
    padded: bool,
}

/// Each sample's own map size, `[B]` rows and `[B]` columns, on a padded batch: what the
/// network reads of it, at the resolution of one layer.
struct Extents {
    rows: Tensor,
    columns: Tensor,
}

impl Extents {
    /// The rows and columns of `x` (`[B, C, H, W]`) up to each sample's last nonzero cell
    /// (at least one), or `None` where every sample fills the map (nothing to mask).
    fn of(x: &Tensor) -> Option<Extents> {
        let size = x.size();
        // A sum, not `ne(0).any`: a tenth of the time on a CPU.
        let occupied = x
            .abs()
            .sum_dim_intlist([1i64].as_slice(), false, Kind::Float)
            .gt(0.0);
        let last = |any: Tensor, n: i64| {
            let place = Tensor::arange_start(1, n + 1, (Kind::Int64, x.device()));
            (any.to_kind(Kind::Int64) * place)
                .amax([1i64].as_slice(), false)
                .clamp_min(1)
        };
        let rows = last(occupied.any_dim(2, false), size[2]);
        let columns = last(occupied.any_dim(1, false), size[3]);
        let full =
            rows.min().int64_value(&[]) == size[2] && columns.min().int64_value(&[]) == size[3];
        (!full).then_some(Extents { rows, columns })
    }

    /// After a max-pool at stride 2 (padding 1): half, rounded up.
    fn halved(&self) -> Extents {
        let half = |n: &Tensor| (n + 1).divide_scalar_mode(2, "floor");
        Extents {
            rows: half(&self.rows),
            columns: half(&self.columns),
        }
    }

    /// After a transposed convolution at stride 2: twice.
    fn doubled(&self) -> Extents {
        Extents {
            rows: &self.rows * 2,
            columns: &self.columns * 2,
        }
    }

    /// `[B, 1, h, w]` in `x`'s kind, for `x` of `h x w` cells: 1 on each sample's own cells,
    /// 0 beyond. Arithmetic with it keeps `x`'s channels-last strides, where `masked_fill`
    /// would not (and the max-pool after it would take its generic kernel, 8x slower).
    fn inside(&self, x: &Tensor) -> Tensor {
        let size = x.size();
        let within = |n: &Tensor, side: i64| {
            Tensor::arange(side, (Kind::Int64, x.device()))
                .unsqueeze(0)
                .lt_tensor(&n.unsqueeze(1))
        };
        let rows = within(&self.rows, size[2]).unsqueeze(2);
        let columns = within(&self.columns, size[3]).unsqueeze(1);
        rows.logical_and(&columns).unsqueeze(1).to_kind(x.kind())
    }

    /// `x` with zeros outside the extents: what an unpadded layer pads with (the
    /// convolutions' zero padding; past the decoder's cells, nothing). `x` must be finite.
    fn zero_outside(&self, x: &Tensor) -> Tensor {
        x * self.inside(x)
    }

    /// `x` with -inf outside the extents: what an unpadded max-pool pads with.
    fn neg_inf_outside(&self, x: &Tensor) -> Tensor {
        x + self.inside(x).log()
    }

    /// Cells per sample, `[B, 1]`, as `kind`.
    fn cells(&self, kind: Kind) -> Tensor {
        (&self.rows * &self.columns).to_kind(kind).unsqueeze(1)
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
            height: h as i64,
            width: w as i64,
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

    /// The last layer, which reads the decoder's features of [`Gridnet::features`].
    pub fn cells(&self) -> &CellHead {
        &self.cells
    }

    /// The decoder's features before its last layer `[B, in, H', W']`, and the values `[B]`,
    /// for observations `[B, C*H*W]`.
    pub fn features(&self, obs: &Tensor) -> (Tensor, Tensor) {
        let (encoded, extents) = self.encode(obs);
        let values = self.values(&encoded, extents.as_ref());
        let mut x = encoded;
        let mut extents = extents;
        for deconv in &self.decoder {
            x = deconv.forward(&x).relu();
            if let Some(e) = &extents {
                let doubled = e.doubled();
                x = doubled.zero_outside(&x);
                extents = Some(doubled);
            }
        }
        (x, values)
    }

    /// The values `[B]` only.
    pub fn value(&self, obs: &Tensor) -> Tensor {
        let (encoded, extents) = self.encode(obs);
        self.values(&encoded, extents.as_ref())
    }

    /// The encoder's features, zero outside each padded sample's extent, and the extents.
    fn encode(&self, obs: &Tensor) -> (Tensor, Option<Extents>) {
        // Channels-last strides (an NHWC copy seen as NCHW): libtorch's convolutions keep them and
        // its max pool then runs its vectorised kernel. Forward and backward of the encoder, the
        // decoder and every cell's outputs took 0.91x the time of the contiguous layout (batch 384,
        // one thread, five interleaved rounds; session 11).
        let mut x = obs
            .view(self.shape)
            .permute([0, 2, 3, 1])
            .contiguous()
            .permute([0, 3, 1, 2]);
        let mut extents = if self.padded { Extents::of(&x) } else { None };
        for conv in &self.encoder {
            x = conv.forward(&x);
            if let Some(e) = &extents {
                x = e.neg_inf_outside(&x);
            }
            x = x.max_pool2d(3, 2, 1, 1, false).relu();
            if let Some(e) = &extents {
                let halved = e.halved();
                x = halved.zero_outside(&x);
                extents = Some(halved);
            }
        }
        (x, extents)
    }

    /// The critic on the encoder's features averaged over each sample's map.
    fn values(&self, encoded: &Tensor, extents: Option<&Extents>) -> Tensor {
        let pooled = match extents {
            None => encoded.mean_dim([2i64, 3].as_slice(), false, Kind::Float),
            Some(e) => {
                encoded.sum_dim_intlist([2i64, 3].as_slice(), false, Kind::Float)
                    / e.cells(Kind::Float)
            }
        };
        self.critic.forward(&pooled).squeeze_dim(1)
    }
}

impl CellHead {
    /// The layer over `channels` output channels of the weights, cropped to the map. Output
    /// row `oy` reads input rows up to `(oy + 1) / 2`, so the map's rows need only the first
    /// `H / 2 + 1` (columns alike): the rest of the input is cut before, not after.
    fn cells(&self, x: &Tensor, channels: i64) -> Tensor {
        let cfg = deconv_config();
        let size = x.size();
        let rows = (self.height / 2 + 1).min(size[2]);
        let columns = (self.width / 2 + 1).min(size[3]);
        x.narrow(2, 0, rows)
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
            .narrow(2, 0, self.height)
            .narrow(3, 0, self.width)
    }

    /// Every cell's outputs `[B, cells * per_cell]` from the decoder's `[B, in, H', W']`: the
    /// cells' entity logits (channel 0), then per cell its other channels.
    pub fn all(&self, x: &Tensor) -> Tensor {
        let per_cell = self.bs.size()[0];
        let map = self.cells(x, per_cell);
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

    /// The cells' entity logits and, of cell `entities[b]` (`[B]` int64), the other channels:
    /// `[B, cells + per_cell - 1]`. The chosen cell's outputs are its 3x3 transposed
    /// convolution written out: output cell `(oy, ox)` reads input cell `((oy + 1 - ky) / 2,
    /// (ox + 1 - kx) / 2)` through kernel entry `(ky, kx)` where both are whole and inside.
    pub fn chosen(&self, x: &Tensor, entities: &Tensor) -> Tensor {
        let size = x.size();
        let (batch, inputs, h, w) = (size[0], size[1], size[2], size[3]);
        let per_cell = self.bs.size()[0];
        let entity_logits = self.cells(x, 1).reshape([batch, -1]);
        let (oy, ox) = (
            entities.divide_scalar_mode(self.width, "floor"),
            entities.remainder(self.width),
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
