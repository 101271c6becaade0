//! Plain-Rust policy loss: value, gradient with respect to `new_logp`, and [`ClipStats`].
//!
//! Arrays are row-major `[batch][n_sub]`. Arithmetic is in `f64`; results are returned as `f32`.

use super::{ClipStats, LossConfig, LossKind, Reduction, Unclipped};
use crate::error::{check_finite, check_len, Error, Result};

/// One batch of log-probabilities and advantages, borrowed from the caller.
#[derive(Clone, Copy, Debug)]
pub struct LossBatch<'a> {
    /// Samples in the batch (`B`).
    pub batch: usize,
    /// Sub-actions per sample (`K`).
    pub n_sub: usize,
    /// Log-probabilities of the taken sub-actions under the policy being trained.
    pub new_logp: &'a [f32],
    /// The same under the policy that sampled them.
    pub old_logp: &'a [f32],
    /// One advantage per sample.
    pub adv: &'a [f32],
    /// Whether each sub-action is active (`None`: all are); inactive ones have `d = 0`.
    pub active: Option<&'a [bool]>,
}

impl LossBatch<'_> {
    /// Checks sizes, lengths and finiteness, naming the offending argument.
    pub fn validate(&self) -> Result<()> {
        if self.batch == 0 {
            return Err(Error::arg("batch", "must be at least 1"));
        }
        if self.n_sub == 0 {
            return Err(Error::arg("n_sub", "must be at least 1"));
        }
        let n = self
            .batch
            .checked_mul(self.n_sub)
            .ok_or_else(|| Error::arg("batch * n_sub", "overflows the address space"))?;
        check_len("new_logp", self.new_logp, n)?;
        check_len("old_logp", self.old_logp, n)?;
        check_len("adv", self.adv, self.batch)?;
        if let Some(active) = self.active {
            check_len("active", active, n)?;
        }
        check_finite("new_logp", self.new_logp)?;
        check_finite("old_logp", self.old_logp)?;
        check_finite("adv", self.adv)
    }

    fn is_active(&self, b: usize, i: usize) -> bool {
        self.active.is_none_or(|a| a[b * self.n_sub + i])
    }
}

/// The clipped surrogate of one term.
#[derive(Clone, Copy, Debug)]
struct Term {
    /// `s(r, A)`, with the dual clip applied when configured.
    value: f64,
    /// Whether the gradient passes (`d s / d r = A`), per the paper's piecewise form.
    passes: bool,
    /// Whether `r` lies outside `[1-eps, 1+eps]`.
    outside: bool,
}

/// `a * r`, exactly 0 when the weight `a` is (an advantage of 0, a `w` of 0): a ratio that
/// overflowed to infinity must not turn a term that carries no weight into NaN.
fn times(a: f64, r: f64) -> f64 {
    if a == 0.0 {
        0.0
    } else {
        a * r
    }
}

fn term(cfg: &LossConfig, r: f64, a: f64) -> Term {
    let eps = cfg.clip_eps as f64;
    let clipped = r.clamp(1.0 - eps, 1.0 + eps);
    let mut value = times(a, r).min(clipped * a);
    let mut passes = !((a > 0.0 && r >= 1.0 + eps) || (a < 0.0 && r <= 1.0 - eps));
    if let Some(c) = cfg.dual_clip {
        let c = c as f64;
        if a < 0.0 {
            value = value.max(c * a);
            passes &= r < c;
        }
    }
    Term {
        value,
        passes,
        outside: (r - 1.0).abs() > eps,
    }
}

/// Counters behind [`Unclipped`].
#[derive(Default, Clone, Copy)]
struct Counts {
    samples: usize,
    samples_passing: usize,
    elements: usize,
    elements_passing: usize,
}

impl Counts {
    fn fractions(&self) -> Unclipped {
        let frac = |num: usize, den: usize| {
            if den == 0 {
                1.0
            } else {
                num as f32 / den as f32
            }
        };
        Unclipped {
            sample_frac: frac(self.samples_passing, self.samples),
            element_frac: frac(self.elements_passing, self.elements),
        }
    }
}

/// Evaluates the loss of `cfg` on `batch`: returns the loss to minimise and the statistics, and
/// writes `d loss / d new_logp` into `grad` when given (it must hold `batch * n_sub` values).
///
/// Nothing is written when an argument is invalid.
pub fn policy_loss(
    cfg: &LossConfig,
    batch: &LossBatch,
    grad: Option<&mut [f32]>,
) -> Result<(f32, ClipStats)> {
    cfg.validate()?;
    batch.validate()?;
    if let Some(g) = grad.as_deref() {
        check_len("grad_new_logp", g, batch.batch * batch.n_sub)?;
    }
    let (k, n_b) = (batch.n_sub, batch.batch);
    let w = cfg.w as f64;
    // Weights of the compound and per-sub-action terms in the configured loss.
    let (w_joint, w_sub, mix_ratio) = match cfg.kind {
        LossKind::Compound => (1.0, 0.0, false),
        LossKind::SubAction => (0.0, 1.0, false),
        LossKind::MixRatio => (0.0, 1.0, true),
        LossKind::MixLoss => (w, 1.0 - w, false),
    };
    let mut grad_acc = vec![0.0f64; n_b * k];
    let mut loss = 0.0f64;
    let mut kl = 0.0f64;
    let mut counts = [Counts::default(); 4];
    let (mut terms, mut terms_outside) = (0usize, 0usize);
    let mut sub_active = vec![0usize; k];
    let mut sub_outside = vec![0usize; k];
    let mut d = vec![0.0f64; k];
    let mut r_sub = vec![0.0f64; k];

    for b in 0..n_b {
        let a = batch.adv[b] as f64;
        let mut n_act = 0usize;
        for i in 0..k {
            let j = b * k + i;
            d[i] = if batch.is_active(b, i) {
                n_act += 1;
                batch.new_logp[j] as f64 - batch.old_logp[j] as f64
            } else {
                0.0
            };
            r_sub[i] = d[i].exp();
        }
        let big_d: f64 = d.iter().sum();
        let r_joint = big_d.exp();
        kl += (r_joint - 1.0) - big_d;
        let joint = term(cfg, r_joint, a);
        let scale = match cfg.reduction {
            Reduction::Mean => 1.0 / n_act.max(1) as f64,
            Reduction::Sum => 1.0,
        };
        // The compound term: gradient A * r_joint to every active sub-action.
        if w_joint > 0.0 {
            loss -= w_joint * joint.value;
            terms += 1;
            terms_outside += joint.outside as usize;
            if joint.passes {
                for i in (0..k).filter(|&i| batch.is_active(b, i)) {
                    grad_acc[b * k + i] -= times(w_joint * a, r_joint);
                }
            }
        }
        let mut any = [false; 4];
        any[0] = joint.passes && n_act > 0;
        for i in (0..k).filter(|&i| batch.is_active(b, i)) {
            sub_active[i] += 1;
            sub_outside[i] += ((r_sub[i] - 1.0).abs() > cfg.clip_eps as f64) as usize;
            let own = term(cfg, r_sub[i], a);
            let mixed = term(cfg, times(w, r_joint) + times(1.0 - w, r_sub[i]), a);
            let mix_loss = (w > 0.0 && joint.passes) || (w < 1.0 && own.passes);
            let passing = [joint.passes, own.passes, mixed.passes, mix_loss];
            for (c, p) in counts.iter_mut().zip(passing) {
                c.elements += 1;
                c.elements_passing += p as usize;
            }
            for (flag, p) in any.iter_mut().zip(passing).skip(1) {
                *flag |= p;
            }
            if w_sub > 0.0 {
                let t = if mix_ratio { mixed } else { own };
                loss -= w_sub * scale * t.value;
                terms += 1;
                terms_outside += t.outside as usize;
                if t.passes {
                    let g = w_sub * scale;
                    if mix_ratio {
                        for jj in (0..k).filter(|&jj| batch.is_active(b, jj)) {
                            grad_acc[b * k + jj] -= times(g * w * a, r_joint);
                        }
                        grad_acc[b * k + i] -= times(g * (1.0 - w) * a, r_sub[i]);
                    } else {
                        grad_acc[b * k + i] -= times(g * a, r_sub[i]);
                    }
                }
            }
        }
        if n_act > 0 {
            for (c, flag) in counts.iter_mut().zip(any) {
                c.samples += 1;
                c.samples_passing += flag as usize;
            }
        }
    }

    let inv_b = 1.0 / n_b as f64;
    // Log-ratios far from 0 (|d| of about 89 and more) give ratios that f32 cannot hold: the
    // call fails, naming the sample, rather than return infinities.
    let overflow = |what: &str, b: usize| {
        Error::arg(
            "new_logp",
            format!(
                "{what} is not finite in f32: exp(new_logp - old_logp) overflows at sample {b} \
                 (the new and old log-probabilities are too far apart)"
            ),
        )
    };
    let finite32 = |x: f64| (x as f32).is_finite();
    if let Some(j) = grad_acc.iter().position(|&g| !finite32(g * inv_b)) {
        return Err(overflow("the gradient", j / k));
    }
    if !finite32(kl * inv_b) || !finite32(loss * inv_b) {
        let b = (0..n_b)
            .find(|&b| {
                let d: f64 = (0..k)
                    .filter(|&i| batch.is_active(b, i))
                    .map(|i| batch.new_logp[b * k + i] as f64 - batch.old_logp[b * k + i] as f64)
                    .sum();
                !finite32(d.exp())
            })
            .unwrap_or(0);
        return Err(overflow("the approximate KL or the loss", b));
    }
    if let Some(g) = grad {
        for (out, acc) in g.iter_mut().zip(&grad_acc) {
            *out = (acc * inv_b) as f32;
        }
    }
    let by_kind = counts.map(|c| c.fractions());
    let kind_index = LossKind::ALL
        .iter()
        .position(|&x| x == cfg.kind)
        .unwrap_or(0);
    let stats = ClipStats {
        unclipped: by_kind[kind_index],
        unclipped_by_kind: by_kind,
        clip_frac: if terms == 0 {
            0.0
        } else {
            terms_outside as f32 / terms as f32
        },
        clip_frac_per_sub: sub_outside
            .iter()
            .zip(&sub_active)
            .map(|(&o, &n)| if n == 0 { 0.0 } else { o as f32 / n as f32 })
            .collect(),
        approx_kl: (kl * inv_b) as f32,
    };
    Ok(((loss * inv_b) as f32, stats))
}
