//! The joint-action PPO policy losses of Song et al. (2023), as DESIGN.md section 1 defines them.
//!
//! Two implementations share one [`LossConfig`]: [`kernel`] is plain Rust (value, gradient with
//! respect to the new log-probabilities, and the clipping statistics) and is what the C ABI
//! exports; [`tensor`] builds the same loss on `tch` tensors for training. A test holds them equal.

pub mod kernel;
pub mod tensor;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Which joint-action loss to train with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LossKind {
    /// Clip the compound (joint) ratio `exp(sum_i d_i)`: standard PPO on the whole action.
    Compound,
    /// Clip every sub-action's own ratio, then reduce over sub-actions.
    SubAction,
    /// Clip the mixed ratio `w*r_joint + (1-w)*r_sub[i]` per sub-action.
    MixRatio,
    /// `w * L_compound + (1-w) * L_sub-action`.
    MixLoss,
}

impl LossKind {
    /// All kinds, in the order of their C ABI codes (`JP_LOSS_*`).
    pub const ALL: [LossKind; 4] = [
        LossKind::Compound,
        LossKind::SubAction,
        LossKind::MixRatio,
        LossKind::MixLoss,
    ];

    /// The name used in configs, metrics and the CLI.
    pub fn name(self) -> &'static str {
        match self {
            LossKind::Compound => "compound",
            LossKind::SubAction => "sub-action",
            LossKind::MixRatio => "mix-ratio",
            LossKind::MixLoss => "mix-loss",
        }
    }
}

/// How the sub-action terms of one sample are reduced.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Reduction {
    /// Mean over the sample's active sub-actions (the paper's reference code).
    #[default]
    Mean,
    /// Sum over the sample's active sub-actions (the paper's Eq. 12).
    Sum,
}

/// Everything that defines a policy loss.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LossConfig {
    /// Which joint-action loss.
    pub kind: LossKind,
    /// Weight of the compound term in mix-ratio and mix-loss, in `[0, 1]`.
    pub w: f32,
    /// PPO's clipping range `eps`, finite and > 0. From 1 on the lower bound never binds;
    /// a huge value (1e6) is PPO without clipping.
    pub clip_eps: f32,
    /// Dual-clip constant `c > 1`, or `None` for off.
    pub dual_clip: Option<f32>,
    /// How a sample's sub-action terms are combined.
    pub reduction: Reduction,
}

impl LossConfig {
    /// A plain configuration of `kind` with `eps = 0.2`, `w = 0.5`, no dual clip, mean reduction.
    pub fn new(kind: LossKind) -> Self {
        LossConfig {
            kind,
            w: 0.5,
            clip_eps: 0.2,
            dual_clip: None,
            reduction: Reduction::Mean,
        }
    }

    /// Checks the ranges of the configuration's numbers, naming a bad one by its field here
    /// (`w`, `clip_eps`, `dual_clip`: the names of the Rust and C APIs).
    pub fn validate(&self) -> Result<()> {
        self.check_ranges().map_err(|e| {
            let name = match e.field {
                LossField::W => "w",
                LossField::ClipEps => "clip_eps",
                LossField::DualClip => "dual_clip",
            };
            Error::arg(name, e.reason)
        })
    }

    /// The range checks themselves, for callers that name the fields their own way (a config
    /// file says `loss.clip_coef`).
    pub fn check_ranges(&self) -> std::result::Result<(), OutOfRange> {
        let bad = |field, reason: String| Err(OutOfRange { field, reason });
        if !(self.w.is_finite() && (0.0..=1.0).contains(&self.w)) {
            return bad(LossField::W, format!("{} is not in [0, 1]", self.w));
        }
        if !(self.clip_eps.is_finite() && self.clip_eps > 0.0) {
            return bad(
                LossField::ClipEps,
                format!("{} is not a finite number > 0", self.clip_eps),
            );
        }
        if let Some(c) = self.dual_clip {
            if !(c.is_finite() && c > 1.0 + self.clip_eps) {
                return bad(
                    LossField::DualClip,
                    format!("{c} must be off or finite and greater than 1 + the clipping range"),
                );
            }
        }
        Ok(())
    }
}

/// The numbers of a [`LossConfig`] that have a range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LossField {
    /// `w`, the compound term's weight.
    W,
    /// `clip_eps`, PPO's clipping range.
    ClipEps,
    /// `dual_clip`, the dual-clip constant.
    DualClip,
}

/// A [`LossConfig`] number outside its range, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct OutOfRange {
    /// The number out of range.
    pub field: LossField,
    /// Its range, and the value given.
    pub reason: String,
}

/// The fraction of samples and of active (sample, sub-action) elements whose gradient is not cut
/// by clipping, under one loss kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Unclipped {
    /// Fraction of samples whose gradient is not cut.
    pub sample_frac: f32,
    /// Fraction of active elements whose gradient is not cut.
    pub element_frac: f32,
}

/// Clipping statistics of one policy-loss evaluation.
///
/// A sample counts as unclipped when at least one of its loss terms passes gradient; an element
/// (sample `b`, sub-action `i`) when the term that carries it does: the joint term for compound,
/// its own term for sub-action and mix-ratio, either of the two for mix-loss.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ClipStats {
    /// Under the configured loss kind.
    pub unclipped: Unclipped,
    /// Under each kind of [`LossKind::ALL`], with the configured `w`, eps and dual clip.
    pub unclipped_by_kind: [Unclipped; 4],
    /// Fraction of the configured loss's terms whose ratio lies outside `[1-eps, 1+eps]`.
    pub clip_frac: f32,
    /// Per sub-action: fraction of the samples where it is active whose own ratio is outside.
    pub clip_frac_per_sub: Vec<f32>,
    /// Estimate of KL(old || new) of the compound action: mean of `(r-1) - ln r`, `r` the joint ratio.
    pub approx_kl: f32,
}
