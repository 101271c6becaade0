//! Action distributions: masked sampling never picks an illegal entry, autoregressive entity
//! masks and conditional heads, logits per entity, entropies over legal entries only,
//! Gaussian densities.

use jointppo::torch::distributions::{
    categorical_entropy, categorical_log_prob, gaussian_entropy, gaussian_log_prob, head_logits,
};
use jointppo::torch::tensors::{bool_2d, tensor_2d};
use jointppo_policy::distributions::{categorical_log_prob_rows, categorical_sample};
use jointppo_policy::rng::Rng;
use jointppo_policy::space::{DiscreteSpace, HeadCondition};
use tch::{Kind, Tensor};

fn space() -> DiscreteSpace {
    DiscreteSpace {
        heads: vec![5, 3, 4],
        autoregressive: true,
        per_entity_logits: false,
        active_when: vec![HeadCondition {
            head: 2,
            if_head: 1,
            values: vec![0, 2],
        }],
    }
}

#[test]
fn masked_sampling_never_picks_an_illegal_entry() {
    let sp = space();
    let (n_logits, mask_len) = (sp.n_logits(), sp.mask_len());
    assert_eq!(mask_len, 5 * (1 + 7));
    let mut rng = Rng::new(1);
    let batch = 64;
    for round in 0..50 {
        // Random logits (some strongly favouring what the masks forbid) and random masks.
        let logits: Vec<f32> = (0..batch * n_logits)
            .map(|_| (rng.normal() * 5.0) as f32)
            .collect();
        let masks: Vec<bool> = (0..batch * mask_len).map(|_| rng.uniform() < 0.5).collect();
        let s = categorical_sample(&sp, &logits, &masks, Some(&mut rng)).unwrap();
        for b in 0..batch {
            let m = &masks[b * mask_len..(b + 1) * mask_len];
            let a = &s.actions[b * 3..b * 3 + 3];
            let act = &s.active[b * 3..b * 3 + 3];
            if !m[..5].iter().any(|&x| x) {
                assert!(
                    !act[0],
                    "round {round}: no legal entity, head 0 must be inactive"
                );
                continue;
            }
            assert!(
                act[0] && m[a[0] as usize],
                "round {round}: illegal entity {}",
                a[0]
            );
            let entity = &m[5 + a[0] as usize * 7..5 + (a[0] as usize + 1) * 7];
            if act[1] {
                assert!(
                    entity[a[1] as usize],
                    "illegal operation {} for entity {}",
                    a[1], a[0]
                );
            } else {
                assert!(
                    !entity[..3].iter().any(|&x| x),
                    "head 1 inactive although it had legal entries"
                );
            }
            if act[2] {
                assert!(
                    act[1] && [0, 2].contains(&a[1]),
                    "head 2 active without its condition"
                );
                assert!(entity[3 + a[2] as usize], "illegal argument");
            }
            // The recorded head masks are head 0's mask and the chosen entity's masks.
            let hm = &s.head_masks[b * n_logits..(b + 1) * n_logits];
            assert_eq!(&hm[..5], &m[..5]);
            assert_eq!(&hm[5..], entity);
        }
    }
}

#[test]
fn greedy_choice_is_the_best_legal_entry() {
    let sp = DiscreteSpace {
        heads: vec![4],
        autoregressive: false,
        per_entity_logits: false,
        active_when: vec![],
    };
    let logits = [9.0f32, 1.0, 3.0, 2.0];
    let masks = [false, true, true, false];
    let s = categorical_sample(&sp, &logits, &masks, None).unwrap();
    assert_eq!(s.actions, vec![2]);
}

#[test]
fn sampling_frequencies_follow_the_masked_softmax() {
    let sp = DiscreteSpace {
        heads: vec![3],
        autoregressive: false,
        per_entity_logits: false,
        active_when: vec![],
    };
    let logits = [0.0f32, (2.0f32).ln(), 100.0];
    let masks = [true, true, false];
    let mut rng = Rng::new(9);
    let n = 30_000;
    let logits_b: Vec<f32> = logits.iter().cycle().take(3 * n).copied().collect();
    let masks_b: Vec<bool> = masks.iter().cycle().take(3 * n).copied().collect();
    let s = categorical_sample(&sp, &logits_b, &masks_b, Some(&mut rng)).unwrap();
    let ones = s.actions.iter().filter(|&&a| a == 1).count() as f64 / n as f64;
    assert!(
        (ones - 2.0 / 3.0).abs() < 0.02,
        "frequency of entry 1: {ones}"
    );
}

#[test]
fn log_prob_and_entropy_use_legal_entries_only() {
    let sp = DiscreteSpace {
        heads: vec![3, 2],
        autoregressive: false,
        per_entity_logits: false,
        active_when: vec![],
    };
    let logits = tensor_2d(&[1.0, 2.0, 3.0, 0.5, -0.5], 5);
    let masks = bool_2d(&[true, true, false, true, true], 5);
    let actions = Tensor::from_slice(&[1i64, 0]).view([1, 2]);
    let active = tensor_2d(&[1.0, 1.0], 2);
    let lp = Vec::<f32>::try_from(
        categorical_log_prob(&sp, &logits, &masks, &actions, &active).flatten(0, -1),
    )
    .unwrap();
    let z0 = (1.0f64.exp() + 2.0f64.exp()).ln();
    let z1 = (0.5f64.exp() + (-0.5f64).exp()).ln();
    assert!((lp[0] as f64 - (2.0 - z0)).abs() < 1e-5);
    assert!((lp[1] as f64 - (0.5 - z1)).abs() < 1e-5);
    let h = categorical_entropy(&sp, &logits, &masks, &active).double_value(&[0]);
    let ent = |ps: &[f64]| -ps.iter().map(|p| p * p.ln()).sum::<f64>();
    let p0 = [1.0f64.exp() / z0.exp(), 2.0f64.exp() / z0.exp()];
    let p1 = [0.5f64.exp() / z1.exp(), (-0.5f64).exp() / z1.exp()];
    assert!((h - (ent(&p0) + ent(&p1))).abs() < 1e-5, "entropy {h}");
    // An inactive head contributes neither log-probability nor entropy.
    let active = tensor_2d(&[1.0, 0.0], 2);
    let h = categorical_entropy(&sp, &logits, &masks, &active).double_value(&[0]);
    assert!((h - ent(&p0)).abs() < 1e-5);
}

#[test]
fn gaussian_density_and_entropy() {
    let mean = tensor_2d(&[0.5, -1.0], 2);
    let log_std = Tensor::from_slice(&[0.0f32, (2.0f32).ln()]);
    let x = tensor_2d(&[1.0, 1.0], 2);
    let lp = Vec::<f32>::try_from(gaussian_log_prob(&mean, &log_std, &x).flatten(0, -1)).unwrap();
    let density = |x: f64, m: f64, s: f64| {
        -0.5 * ((x - m) / s).powi(2) - s.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
    };
    assert!((lp[0] as f64 - density(1.0, 0.5, 1.0)).abs() < 1e-5);
    assert!((lp[1] as f64 - density(1.0, -1.0, 2.0)).abs() < 1e-5);
    let h = gaussian_entropy(&log_std, 3);
    assert_eq!(h.size(), vec![3]);
    let want = 2.0 * 0.5 * (1.0 + (2.0 * std::f64::consts::PI).ln()) + 2.0f64.ln();
    assert!((h.double_value(&[1]) - want).abs() < 1e-5);
    assert_eq!(h.kind(), Kind::Float);
}

#[test]
fn wrong_mask_length_is_an_error() {
    let sp = space();
    let mut rng = Rng::new(0);
    let err = categorical_sample(&sp, &[0.0; 12], &[true; 3], Some(&mut rng)).unwrap_err();
    assert!(err.to_string().contains("masks"), "{err}");
}

/// With `per_entity_logits` the later heads follow the chosen entity's own logits: an entity
/// whose logits all but force one operation gets that operation, another entity the other, and
/// the log-probabilities of acting (rows) and of training (tensors, through `head_logits`)
/// agree.
#[test]
fn per_entity_logits_are_read_for_the_chosen_entity() {
    let sp = DiscreteSpace {
        per_entity_logits: true,
        ..space()
    };
    let (n_outputs, n_logits, mask_len) = (sp.n_outputs(), sp.n_logits(), sp.mask_len());
    assert_eq!(n_outputs, 5 + 5 * 7);
    let mut rng = Rng::new(3);
    let batch = 200;
    let mut logits: Vec<f32> = (0..batch * n_outputs)
        .map(|_| rng.normal() as f32)
        .collect();
    // Entity e strongly prefers operation e % 3.
    for row in logits.chunks_exact_mut(n_outputs) {
        for e in 0..5 {
            row[5 + e * 7 + e % 3] += 30.0;
        }
    }
    let masks = vec![true; batch * mask_len];
    let s = categorical_sample(&sp, &logits, &masks, Some(&mut rng)).unwrap();
    let mut entities = [0; 5];
    for b in 0..batch {
        let (entity, op) = (s.actions[b * 3] as usize, s.actions[b * 3 + 1] as usize);
        assert_eq!(
            op,
            entity % 3,
            "row {b}: entity {entity} took operation {op}"
        );
        entities[entity] += 1;
    }
    assert!(
        entities.iter().all(|&n| n > 10),
        "entities chosen {entities:?}"
    );

    let rows = categorical_log_prob_rows(&sp, &logits, &s);
    let out = tensor_2d(&logits, n_outputs);
    let idx = Tensor::from_slice(&s.actions).view([batch as i64, 3]);
    let masks_t = bool_2d(&s.head_masks, n_logits);
    let active = bool_2d(&s.active, 3).to_kind(Kind::Float);
    let heads = head_logits(&sp, &out, &idx);
    assert_eq!(heads.size(), [batch as i64, n_logits as i64]);
    let tensors = categorical_log_prob(&sp, &heads, &masks_t, &idx, &active);
    let tensors: Vec<f32> = Vec::try_from(tensors.flatten(0, -1)).unwrap();
    for (i, (a, b)) in rows.iter().zip(&tensors).enumerate() {
        assert!(
            (a - b).abs() < 1e-5,
            "log-prob {i}: rows {a} vs tensors {b}"
        );
    }
    // The gradient of the chosen entity's log-probability reaches only its own logits.
    let out = out.set_requires_grad(true);
    let heads = head_logits(&sp, &out, &idx);
    categorical_log_prob(&sp, &heads, &masks_t, &idx, &active)
        .sum(Kind::Float)
        .backward();
    let grad: Vec<f32> = Vec::try_from(out.grad().flatten(0, -1)).unwrap();
    for b in 0..batch {
        let entity = s.actions[b * 3] as usize;
        for e in (0..5).filter(|&e| e != entity) {
            let other = &grad[b * n_outputs + 5 + e * 7..][..7];
            assert!(
                other.iter().all(|&g| g == 0.0),
                "row {b}: entity {e} got a gradient"
            );
        }
    }
}
