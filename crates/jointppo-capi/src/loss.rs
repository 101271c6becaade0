//! The joint-action policy loss for callers with their own networks and autograd: the loss of
//! DESIGN.md section 1, its gradient with respect to the new log-probabilities, and the
//! clipping statistics, computed by the same kernel the Rust learner is tested against.

use jointppo::error::check_finite;
use jointppo::loss::kernel::{self, LossBatch};
use jointppo::loss::ClipStats;
use jointppo::{LossKind, Reduction};
use jointppo_bridge::c::args;
use jointppo_bridge::c::error::{guard, Error, Result, JP_ERR_INVALID_CONFIG};

/// `JpLossConfig.kind`: clip the compound ratio `exp(sum_i d_i)` (standard PPO on the whole
/// action).
pub const JP_LOSS_COMPOUND: i32 = 0;
/// `JpLossConfig.kind`: clip each sub-action's own ratio `exp(d_i)`, reduce over sub-actions.
pub const JP_LOSS_SUB_ACTION: i32 = 1;
/// `JpLossConfig.kind`: clip the mixed ratio `w * r_joint + (1 - w) * r_sub[i]`.
pub const JP_LOSS_MIX_RATIO: i32 = 2;
/// `JpLossConfig.kind`: `w * L_compound + (1 - w) * L_sub_action`.
pub const JP_LOSS_MIX_LOSS: i32 = 3;

/// Which policy loss to compute, and its constants.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LossConfig {
    /// One of `JP_LOSS_*`; any other value is `JP_ERR_INVALID_CONFIG`.
    pub kind: i32,
    /// Weight of the compound term for the mix kinds, in `[0, 1]` (the paper uses 0.5); checked
    /// for every kind.
    pub w: f32,
    /// PPO's clipping range eps, finite and > 0 (0.2 is usual; from 1 on the lower bound never
    /// binds, and a huge value such as 1e6 turns clipping off).
    pub clip_eps: f32,
    /// Dual clip `c`: 0 = off; otherwise for negative advantages the surrogate is at least
    /// `c * A`. Must then be greater than `1 + clip_eps` (the reference code uses 4).
    pub dual_clip: f32,
    /// 0 = mean over a sample's active sub-actions (the reference code), 1 = sum (Eq. 12).
    pub reduce_sum: i32,
}

/// Clipping statistics of one loss evaluation, over the configured kind.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LossStats {
    /// Fraction of samples with at least one term whose gradient is not cut by clipping.
    pub unclipped_sample_frac: f32,
    /// Fraction of active (sample, sub-action) elements whose gradient is not cut.
    pub unclipped_element_frac: f32,
    /// Fraction of the loss's terms whose ratio lies outside `[1 - eps, 1 + eps]`.
    pub clip_frac: f32,
    /// Estimate of KL(old || new) of the compound action: mean of `(r - 1) - ln r`.
    pub approx_kl: f32,
}

impl LossConfig {
    /// The core's configuration, every field checked.
    fn to_core(self) -> Result<jointppo::LossConfig> {
        let invalid = |reason: String| Error::new(JP_ERR_INVALID_CONFIG, format!("cfg: {reason}"));
        let kind = usize::try_from(self.kind)
            .ok()
            .and_then(|k| LossKind::ALL.get(k).copied())
            .ok_or_else(|| {
                invalid(format!(
                    "`kind` is {}, not one of JP_LOSS_* (0 to 3)",
                    self.kind
                ))
            })?;
        let reduction = match self.reduce_sum {
            0 => Reduction::Mean,
            1 => Reduction::Sum,
            v => return Err(invalid(format!("`reduce_sum` is {v} (must be 0 or 1)"))),
        };
        let cfg = jointppo::LossConfig {
            kind,
            w: self.w,
            clip_eps: self.clip_eps,
            dual_clip: (self.dual_clip != 0.0).then_some(self.dual_clip),
            reduction,
        };
        cfg.validate().map_err(|e| invalid(e.to_string()))?;
        Ok(cfg)
    }
}

impl From<&ClipStats> for LossStats {
    fn from(s: &ClipStats) -> Self {
        LossStats {
            unclipped_sample_frac: s.unclipped.sample_frac,
            unclipped_element_frac: s.unclipped.element_frac,
            clip_frac: s.clip_frac,
            approx_kl: s.approx_kl,
        }
    }
}

/// Computes the joint-action policy loss to minimise on a batch of `batch` samples of `n_sub`
/// sub-actions, and its gradient. Arrays are row-major `[batch][n_sub]`; `adv` is `[batch]`.
///
/// With `d[b,i] = new_logp[b,i] - old_logp[b,i]` (0 where inactive), `r_sub = exp(d[b,i])`,
/// `r_joint = exp(sum_i d[b,i])` and the clipped surrogate
/// `s(r, A) = min(r*A, clip(r, 1-eps, 1+eps)*A)` (with a dual clip `c`, `max(s, c*A)` for
/// `A < 0`), the loss is, by kind (`mean_i` over active sub-actions, or the sum):
/// - `JP_LOSS_COMPOUND`: `-mean_b s(r_joint, A)`
/// - `JP_LOSS_SUB_ACTION`: `-mean_b mean_i s(r_sub, A)`
/// - `JP_LOSS_MIX_RATIO`: `-mean_b mean_i s(w*r_joint + (1-w)*r_sub, A)`
/// - `JP_LOSS_MIX_LOSS`: `w * compound + (1-w) * sub-action`
///
/// Arguments:
/// - `active`: NULL = all sub-actions active, else `batch * n_sub` bytes, each 0 or 1 (any
///   other value is `JP_ERR_INVALID_ARGUMENT`); an inactive sub-action has `d = 0` and is left
///   out of the reduction.
/// - `loss_out`: receives the loss.
/// - `grad_new_logp`: NULL = skip, else receives `d loss / d new_logp` (`batch * n_sub`); it
///   must not overlap an input array.
/// - `stats_out`: NULL = skip, else receives the clipping statistics.
///
/// Returns `JP_OK`, or a negative `JP_ERR_*` code with `jp_last_error()` naming the argument:
/// a NULL required pointer, `batch` or `n_sub` zero, `batch * n_sub` too large, NaN or an
/// infinity in an input, an invalid `*cfg`, or log-ratios so large (about 89 and more) that a
/// ratio, the loss or `approx_kl` exceeds f32 (`JP_ERR_INVALID_ARGUMENT`, naming the sample):
/// outputs are always finite. A sample with `A = 0` contributes exactly 0 to the gradient,
/// whatever its ratio. Nothing is written to the outputs on failure.
///
/// Thread-safe: it reads only its arguments, so any threads may call it at once.
///
/// # Safety
/// Every non-NULL pointer must point to as many readable (inputs) or writable (outputs) elements
/// as stated above, which no other thread writes during the call.
#[no_mangle]
pub unsafe extern "C" fn jp_policy_loss(
    cfg: *const LossConfig,
    batch: usize,
    n_sub: usize,
    new_logp: *const f32,
    old_logp: *const f32,
    adv: *const f32,
    active: *const u8,
    loss_out: *mut f32,
    grad_new_logp: *mut f32,
    stats_out: *mut LossStats,
) -> i32 {
    guard("jp_policy_loss", || {
        // SAFETY (all blocks below): the pointers come with the sizes the caller promised above.
        let cfg = unsafe { args::read("cfg", cfg) }?.to_core()?;
        let batch = args::nonzero("batch", batch)?;
        let n_sub = args::nonzero("n_sub", n_sub)?;
        let n = args::product("batch * n_sub", batch, n_sub)?;
        let new_logp = unsafe { args::slice("new_logp", new_logp, n) }?;
        let old_logp = unsafe { args::slice("old_logp", old_logp, n) }?;
        let adv = unsafe { args::slice("adv", adv, batch) }?;
        let active = unsafe { args::optional_flags("active", active, n) }?;
        args::out("loss_out", loss_out)?;
        if !stats_out.is_null() {
            args::out("stats_out", stats_out)?;
        }
        check_finite("new_logp", new_logp)?;
        check_finite("old_logp", old_logp)?;
        check_finite("adv", adv)?;
        let grad = if grad_new_logp.is_null() {
            None
        } else {
            let inputs = [
                ("new_logp", args::span(new_logp)),
                ("old_logp", args::span(old_logp)),
                ("adv", args::span(adv)),
                ("active", args::span(active.unwrap_or_default())),
            ];
            args::disjoint("grad_new_logp", grad_new_logp, n, &inputs)?;
            Some(unsafe { args::slice_mut("grad_new_logp", grad_new_logp, n) }?)
        };
        let loss_batch = LossBatch {
            batch,
            n_sub,
            new_logp,
            old_logp,
            adv,
            active,
        };
        let (loss, stats) = kernel::policy_loss(&cfg, &loss_batch, grad)?;
        // SAFETY: checked non-NULL and aligned; written only now that nothing can fail.
        unsafe {
            loss_out.write(loss);
            if !stats_out.is_null() {
                stats_out.write(LossStats::from(&stats));
            }
        }
        Ok(())
    })
}
