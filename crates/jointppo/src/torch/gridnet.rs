//! The gridnet in libtorch, for training (the architecture is documented at
//! `NetworkConfig::Gridnet`): the encoder, the decoder but its last layer, and that layer,
//! [`CellHead`], which gives every cell's outputs for acting and, for training, only what the
//! heads read: every cell's entity logit and the chosen cell's logits of the later heads.

use tch::nn;
use tch::{Kind, Tensor};

use jointppo_policy::gridnet::gridnet_shapes;

use super::init::orthogonal_4d;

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

/// The encoder, from `[B, C*H*W]` to `[B, channels.last(), H', W']` (each block halves the
/// height and width, rounding up); the decoder but its last layer; and that layer.
pub fn gridnet(
    p: &nn::Path,
    [c, h, w]: [usize; 3],
    channels: &[usize],
    per_cell: usize,
    actor_gain: f64,
) -> (nn::Sequential, nn::Sequential, CellHead) {
    let (down, up) = gridnet_shapes(c, channels, per_cell);
    let shape = [-1, c as i64, h as i64, w as i64];
    // Channels-last strides (an NHWC copy seen as NCHW): libtorch's convolutions keep them and
    // its max pool then runs its vectorised kernel. Forward and backward of the encoder, the
    // decoder and every cell's outputs took 0.91x the time of the contiguous layout (batch 384,
    // one thread, five interleaved rounds; session 11).
    let mut encoder = nn::seq().add_fn(move |x| {
        x.view(shape)
            .permute([0, 2, 3, 1])
            .contiguous()
            .permute([0, 3, 1, 2])
    });
    for (i, &(inputs, outputs)) in down.iter().enumerate() {
        let cfg = nn::ConvConfig {
            padding: 1,
            bs_init: nn::Init::Const(0.0),
            ..Default::default()
        };
        let conv = nn::conv2d(p / "encoder" / i, inputs as i64, outputs as i64, 3, cfg);
        orthogonal_4d(&conv.ws, 2f64.sqrt());
        encoder = encoder
            .add(conv)
            .add_fn(|x| x.max_pool2d(3, 2, 1, 1, false).relu());
    }
    let mut decoder = nn::seq();
    let mut last = None;
    for (i, &(inputs, outputs)) in up.iter().enumerate() {
        let deconv = nn::conv_transpose2d(
            p / "decoder" / i,
            inputs as i64,
            outputs as i64,
            3,
            deconv_config(),
        );
        if i + 1 == up.len() {
            orthogonal_4d(&deconv.ws, actor_gain);
            last = Some(deconv);
        } else {
            orthogonal_4d(&deconv.ws, 2f64.sqrt());
            decoder = decoder.add(deconv).add_fn(|x| x.relu());
        }
    }
    let last = last.expect("validated: at least one block");
    let head = CellHead {
        ws: last.ws,
        bs: last.bs.expect("the decoder's layers have biases"),
        height: h as i64,
        width: w as i64,
    };
    (encoder, decoder, head)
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
