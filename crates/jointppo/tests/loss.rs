//! The joint-action losses: hand-computed values, finite differences, the exact zeros of the
//! piecewise gradient, the reductions between kinds, and the tensor implementation against the
//! plain kernel.

use jointppo::loss::kernel::{policy_loss, LossBatch};
use jointppo::loss::tensor::{self, LossTensors};
use jointppo::loss::{LossConfig, LossKind, Reduction};
use jointppo_policy::rng::Rng;
use tch::{Kind, Tensor};

fn cfg(kind: LossKind, w: f32) -> LossConfig {
    LossConfig {
        w,
        ..LossConfig::new(kind)
    }
}

fn batch<'a>(
    b: usize,
    k: usize,
    new: &'a [f32],
    old: &'a [f32],
    adv: &'a [f32],
    active: Option<&'a [bool]>,
) -> LossBatch<'a> {
    LossBatch {
        batch: b,
        n_sub: k,
        new_logp: new,
        old_logp: old,
        adv,
        active,
    }
}

fn eval(c: &LossConfig, b: &LossBatch) -> (f32, Vec<f32>) {
    let mut g = vec![0.0; b.batch * b.n_sub];
    let (loss, _) = policy_loss(c, b, Some(&mut g)).unwrap();
    (loss, g)
}

/// The clipped surrogate, written out independently of the library.
fn s(r: f64, a: f64, eps: f64) -> f64 {
    (r * a).min(r.clamp(1.0 - eps, 1.0 + eps) * a)
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn hand_computed_values_for_each_kind() {
    // Two samples, two sub-actions. Sample 0: d = (0.1, 0.2), A = 1; sample 1: d = (-0.3, 0.05), A = -2.
    let old = [0.0f32; 4];
    let new = [0.1f32, 0.2, -0.3, 0.05];
    let adv = [1.0f32, -2.0];
    let b = batch(2, 2, &new, &old, &adv, None);
    let eps = 0.2;
    let (d0, d1) = ([0.1f64, 0.2], [-0.3f64, 0.05]);
    let rj = [(d0[0] + d0[1]).exp(), (d1[0] + d1[1]).exp()];
    let compound = -(s(rj[0], 1.0, eps) + s(rj[1], -2.0, eps)) / 2.0;
    let sub = -((s(d0[0].exp(), 1.0, eps) + s(d0[1].exp(), 1.0, eps)) / 2.0
        + (s(d1[0].exp(), -2.0, eps) + s(d1[1].exp(), -2.0, eps)) / 2.0)
        / 2.0;
    let w = 0.5;
    let mix = |r: f64, d: f64, a: f64| s(w * r + (1.0 - w) * d.exp(), a, eps);
    let mix_ratio = -((mix(rj[0], d0[0], 1.0) + mix(rj[0], d0[1], 1.0)) / 2.0
        + (mix(rj[1], d1[0], -2.0) + mix(rj[1], d1[1], -2.0)) / 2.0)
        / 2.0;
    let expected = [compound, sub, mix_ratio, w * compound + (1.0 - w) * sub];
    for (kind, want) in LossKind::ALL.iter().zip(expected) {
        let (got, _) = eval(&cfg(*kind, 0.5), &b);
        assert!(close(got as f64, want, 1e-6), "{kind:?}: {got} vs {want}");
    }
    // Sample 0's joint ratio exp(0.3) = 1.35 > 1.2 with A > 0: the compound gradient is cut there.
    let (_, g) = eval(&cfg(LossKind::Compound, 0.5), &b);
    assert_eq!(&g[..2], &[0.0, 0.0]);
    // Sample 1: r = exp(-0.25) = 0.78 < 0.8 with A < 0: also cut.
    assert_eq!(&g[2..], &[0.0, 0.0]);
    // The sub-action loss keeps sample 0's gradient (both own ratios inside the range).
    let (_, g) = eval(&cfg(LossKind::SubAction, 0.5), &b);
    let want0 = -(1.0 / 2.0) * (1.0 / 2.0) * 1.0 * 0.1f64.exp();
    assert!(close(g[0] as f64, want0, 1e-6), "{} vs {want0}", g[0]);
}

#[test]
fn sum_reduction_and_inactive_sub_actions() {
    let old = [0.0f32; 6];
    let new = [0.1f32, -0.1, 0.05, 0.3, 9.0, -9.0];
    let adv = [0.5f32, -1.0];
    let active = [true, true, true, true, false, false];
    let b = batch(2, 3, &new, &old, &adv, Some(&active));
    let eps = 0.2;
    let mut c = cfg(LossKind::SubAction, 0.5);
    c.reduction = Reduction::Sum;
    let (got, g) = eval(&c, &b);
    let want =
        -((s(0.1f64.exp(), 0.5, eps) + s((-0.1f64).exp(), 0.5, eps) + s(0.05f64.exp(), 0.5, eps))
            + s(0.3f64.exp(), -1.0, eps))
            / 2.0;
    assert!(close(got as f64, want, 1e-6), "{got} vs {want}");
    assert_eq!(&g[4..], &[0.0, 0.0], "inactive sub-actions get no gradient");
    // Inactive sub-actions do not enter the joint ratio: sample 1's joint ratio is exp(0.3).
    let (got, _) = eval(&cfg(LossKind::Compound, 0.5), &b);
    let want = -(s(0.05f64.exp(), 0.5, eps) + s(0.3f64.exp(), -1.0, eps)) / 2.0;
    assert!(close(got as f64, want, 1e-6), "{got} vs {want}");
}

fn random_inputs(
    rng: &mut Rng,
    b: usize,
    k: usize,
    spread: f64,
) -> (Vec<f32>, Vec<f32>, Vec<f32>, Vec<bool>) {
    let old: Vec<f32> = (0..b * k).map(|_| (rng.normal() - 1.0) as f32).collect();
    let new: Vec<f32> = old
        .iter()
        .map(|o| o + (spread * rng.normal()) as f32)
        .collect();
    let adv: Vec<f32> = (0..b).map(|_| rng.normal() as f32).collect();
    let active: Vec<bool> = (0..b * k).map(|_| rng.uniform() < 0.8).collect();
    (new, old, adv, active)
}

fn all_configs() -> Vec<LossConfig> {
    let mut out = Vec::new();
    for kind in LossKind::ALL {
        for reduction in [Reduction::Mean, Reduction::Sum] {
            for dual_clip in [None, Some(3.0)] {
                for w in [0.0, 0.3, 1.0] {
                    out.push(LossConfig {
                        kind,
                        w,
                        clip_eps: 0.2,
                        dual_clip,
                        reduction,
                    });
                }
            }
        }
    }
    out
}

#[test]
fn gradient_matches_finite_differences() {
    let mut rng = Rng::new(7);
    let (b, k) = (8, 3);
    for c in all_configs() {
        // Central differences in f64 on the loss written out here; `None` near a kink.
        let loss_at = |new: &[f64], old: &[f32], adv: &[f32], active: &[bool]| -> Option<f64> {
            let eps = 0.2f64;
            let mut total = 0.0;
            for s_ in 0..b {
                let idx: Vec<usize> = (0..k).filter(|&i| active[s_ * k + i]).collect();
                let d: Vec<f64> = idx
                    .iter()
                    .map(|&i| new[s_ * k + i] - old[s_ * k + i] as f64)
                    .collect();
                let rj = d.iter().sum::<f64>().exp();
                let a = adv[s_] as f64;
                let surrogate = |r: f64| -> Option<f64> {
                    let kinks = [1.0 - eps, 1.0 + eps, 3.0];
                    if kinks.iter().any(|q| (r - q).abs() < 1e-2) {
                        return None;
                    }
                    let v = s(r, a, eps);
                    Some(if c.dual_clip.is_some() && a < 0.0 {
                        v.max(3.0 * a)
                    } else {
                        v
                    })
                };
                let scale = match c.reduction {
                    Reduction::Mean => 1.0 / idx.len().max(1) as f64,
                    Reduction::Sum => 1.0,
                };
                let w = c.w as f64;
                let mut sub = 0.0;
                let mut mixed = 0.0;
                for di in &d {
                    sub += scale * surrogate(di.exp())?;
                    mixed += scale * surrogate(w * rj + (1.0 - w) * di.exp())?;
                }
                total += match c.kind {
                    LossKind::Compound => surrogate(rj)?,
                    LossKind::SubAction => sub,
                    LossKind::MixRatio => mixed,
                    LossKind::MixLoss => w * surrogate(rj)? + (1.0 - w) * sub,
                };
            }
            Some(-total / b as f64)
        };
        // Inputs whose every term is away from a kink, so the difference quotient is exact.
        let (new, old, adv, active) = loop {
            let (new, old, adv, active) = random_inputs(&mut rng, b, k, 0.15);
            let base: Vec<f64> = new.iter().map(|&x| x as f64).collect();
            if loss_at(&base, &old, &adv, &active).is_some() {
                break (new, old, adv, active);
            }
        };
        let (_, g) = eval(&c, &batch(b, k, &new, &old, &adv, Some(&active)));
        let base: Vec<f64> = new.iter().map(|&x| x as f64).collect();
        let h = 1e-6;
        for j in 0..b * k {
            let mut plus = base.clone();
            plus[j] += h;
            let mut minus = base.clone();
            minus[j] -= h;
            let lp = loss_at(&plus, &old, &adv, &active).expect("away from kinks");
            let lm = loss_at(&minus, &old, &adv, &active).expect("away from kinks");
            let fd = (lp - lm) / (2.0 * h);
            assert!(
                close(g[j] as f64, fd, 1e-4),
                "{c:?} element {j}: analytic {} vs numeric {fd}",
                g[j]
            );
        }
    }
}

#[test]
fn gradient_is_exactly_zero_where_clipping_cuts() {
    let cases: [(f32, f32, bool); 8] = [
        // (ratio, advantage, gradient passes)
        (1.3, 1.0, false),
        (1.21, 1.0, false),
        (1.1, 1.0, true),
        (0.7, 1.0, true),
        (0.7, -1.0, false),
        (0.79, -1.0, false),
        (0.9, -1.0, true),
        (1.5, -1.0, true),
    ];
    for kind in LossKind::ALL {
        for &(r, a, passes) in &cases {
            let new = [r.ln()];
            let (old, adv) = ([0.0f32], [a]);
            let (_, g) = eval(&cfg(kind, 0.5), &batch(1, 1, &new, &old, &adv, None));
            if passes {
                assert!(g[0] != 0.0, "{kind:?} r={r} A={a}: expected a gradient");
            } else {
                assert_eq!(g[0], 0.0, "{kind:?} r={r} A={a}: expected exactly zero");
            }
        }
    }
    // Dual clip c = 3: for A < 0 the gradient is also cut once r >= c, and the loss is -c*A.
    let c = LossConfig {
        dual_clip: Some(3.0),
        ..LossConfig::new(LossKind::Compound)
    };
    for (r, passes) in [(2.5f32, true), (3.5, false)] {
        let new = [r.ln()];
        let (loss, g) = eval(&c, &batch(1, 1, &new, &[0.0], &[-1.0], None));
        assert_eq!(g[0] != 0.0, passes, "r={r}");
        if !passes {
            assert!((loss - 3.0).abs() < 1e-6, "dual-clipped loss {loss}");
        }
    }
}

#[test]
fn one_sub_action_is_standard_ppo_clip_for_every_kind() {
    let mut rng = Rng::new(3);
    let (new, old, adv, _) = random_inputs(&mut rng, 64, 1, 0.3);
    let lb = batch(64, 1, &new, &old, &adv, None);
    let (ref_loss, ref_grad) = eval(&cfg(LossKind::Compound, 0.5), &lb);
    let ppo: f64 = (0..64)
        .map(|i| -s(((new[i] - old[i]) as f64).exp(), adv[i] as f64, 0.2))
        .sum::<f64>()
        / 64.0;
    assert!(close(ref_loss as f64, ppo, 1e-6));
    for kind in LossKind::ALL {
        for reduction in [Reduction::Mean, Reduction::Sum] {
            let c = LossConfig {
                reduction,
                ..cfg(kind, 0.37)
            };
            let (loss, grad) = eval(&c, &lb);
            assert!(close(loss as f64, ref_loss as f64, 1e-6), "{kind:?}");
            for (a, b) in grad.iter().zip(&ref_grad) {
                assert!(close(*a as f64, *b as f64, 1e-6), "{kind:?}: {a} vs {b}");
            }
        }
    }
}

#[test]
fn mixtures_reduce_to_compound_at_w1_and_sub_action_at_w0() {
    let mut rng = Rng::new(11);
    let (new, old, adv, active) = random_inputs(&mut rng, 32, 5, 0.2);
    let lb = batch(32, 5, &new, &old, &adv, Some(&active));
    for (w, target) in [(1.0, LossKind::Compound), (0.0, LossKind::SubAction)] {
        let (want, want_g) = eval(&cfg(target, w), &lb);
        for kind in [LossKind::MixRatio, LossKind::MixLoss] {
            let (got, got_g) = eval(&cfg(kind, w), &lb);
            assert!(
                close(got as f64, want as f64, 1e-6),
                "{kind:?} w={w}: {got} vs {want}"
            );
            for (a, b) in got_g.iter().zip(&want_g) {
                assert!(
                    close(*a as f64, *b as f64, 1e-5),
                    "{kind:?} w={w}: {a} vs {b}"
                );
            }
        }
    }
}

#[test]
fn tensor_loss_equals_kernel_in_value_and_gradient() {
    let mut rng = Rng::new(5);
    let (b, k) = (48, 3);
    for c in all_configs() {
        let (new, old, adv, active) = random_inputs(&mut rng, b, k, 0.3);
        let (k_loss, k_grad) = eval(&c, &batch(b, k, &new, &old, &adv, Some(&active)));
        let new_t = Tensor::from_slice(&new)
            .view([b as i64, k as i64])
            .set_requires_grad(true);
        let old_t = Tensor::from_slice(&old).view([b as i64, k as i64]);
        let adv_t = Tensor::from_slice(&adv);
        let act: Vec<f32> = active.iter().map(|&a| a as u8 as f32).collect();
        let act_t = Tensor::from_slice(&act).view([b as i64, k as i64]);
        let loss = tensor::policy_loss(
            &c,
            &LossTensors {
                new_logp: &new_t,
                old_logp: &old_t,
                adv: &adv_t,
                active: Some(&act_t),
            },
        );
        loss.backward();
        let t_loss = loss.double_value(&[]);
        let t_grad =
            Vec::<f32>::try_from(new_t.grad().to_kind(Kind::Float).flatten(0, -1)).unwrap();
        assert!(
            (t_loss - k_loss as f64).abs() < 1e-5,
            "{c:?}: {t_loss} vs {k_loss}"
        );
        for (j, (a, b)) in t_grad.iter().zip(&k_grad).enumerate() {
            assert!(
                (a - b).abs() < 1e-5,
                "{c:?} element {j}: tensor {a} vs kernel {b}"
            );
            assert_eq!(
                *a == 0.0,
                *b == 0.0,
                "{c:?} element {j}: zero pattern differs"
            );
        }
    }
}

#[test]
fn statistics_count_unclipped_samples_and_elements() {
    // Sample 0: own ratios (1.1, 1.1) inside, joint 1.21 outside with A > 0.
    // Sample 1: own ratios (1.3, 1.0): one outside; joint 1.3 outside, A > 0.
    let new = [1.1f32.ln(), 1.1f32.ln(), 1.3f32.ln(), 0.0];
    let old = [0.0f32; 4];
    let adv = [1.0f32, 1.0];
    let b = batch(2, 2, &new, &old, &adv, None);
    let (_, stats) = policy_loss(&cfg(LossKind::SubAction, 0.5), &b, None).unwrap();
    let [compound, sub, _, mix_loss] = stats.unclipped_by_kind;
    assert_eq!((compound.sample_frac, compound.element_frac), (0.0, 0.0));
    assert_eq!((sub.sample_frac, sub.element_frac), (1.0, 0.75));
    assert_eq!((mix_loss.sample_frac, mix_loss.element_frac), (1.0, 0.75));
    assert_eq!(stats.unclipped, sub);
    assert_eq!(stats.clip_frac_per_sub, vec![0.5, 0.0]);
    assert!((stats.clip_frac - 0.25).abs() < 1e-6);
    let kl = ((1.21f64 - 1.0 - 1.21f64.ln()) + (1.3 - 1.0 - 1.3f64.ln())) / 2.0;
    assert!((stats.approx_kl as f64 - kl).abs() < 1e-6);
}

#[test]
fn bad_inputs_are_rejected_by_name() {
    let ok = [0.0f32; 4];
    let adv = [1.0f32, 1.0];
    let c = cfg(LossKind::Compound, 0.5);
    let err = |b: LossBatch, c: &LossConfig| policy_loss(c, &b, None).unwrap_err().to_string();
    assert!(err(batch(2, 2, &ok[..3], &ok, &adv, None), &c).contains("new_logp"));
    assert!(err(batch(2, 2, &ok, &ok, &adv[..1], None), &c).contains("adv"));
    let nan = [0.0, f32::NAN, 0.0, 0.0];
    assert!(err(batch(2, 2, &ok, &nan, &adv, None), &c).contains("old_logp"));
    assert!(err(batch(0, 2, &[], &[], &[], None), &c).contains("batch"));
    assert!(err(batch(usize::MAX, 2, &ok, &ok, &adv, None), &c).contains("overflow"));
    assert!(err(
        batch(2, 2, &ok, &ok, &adv, None),
        &cfg(LossKind::MixRatio, 1.5)
    )
    .contains("`w`"));
    let bad_dual = LossConfig {
        dual_clip: Some(1.1),
        ..c
    };
    assert!(err(batch(2, 2, &ok, &ok, &adv, None), &bad_dual).contains("dual_clip"));
    let mut g = vec![7.0f32; 3];
    assert!(policy_loss(&c, &batch(2, 2, &ok, &ok, &adv, None), Some(&mut g)).is_err());
    assert_eq!(g, vec![7.0; 3], "outputs untouched on error");
}
