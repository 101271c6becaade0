//! Adam against PyTorch's update rule written out in f64, with global gradient-norm clipping,
//! through the parameters' own tensors (which the optimiser moves into one buffer).

use jointppo::optim::Adam;
use jointppo::torch::tensors::to_vec;
use tch::{Kind, Tensor};

#[test]
fn adam_follows_pytorchs_rule_with_clipping() {
    let a = Tensor::from_slice(&[0.5f32, -1.0, 2.0, 0.0, 0.25, -0.75])
        .view([2, 3])
        .set_requires_grad(true);
    let b = Tensor::from_slice(&[1.0f32, -2.0, 0.5, 3.0]).set_requires_grad(true);
    let (lr, eps, max_norm) = (0.01, 1e-5, 1.0);
    let mut adam = Adam::new(vec![a.shallow_clone(), b.shallow_clone()], eps);

    let mut p: Vec<f64> = [to_vec(&a), to_vec(&b)]
        .concat()
        .iter()
        .map(|&x| x as f64)
        .collect();
    let (mut m, mut v) = (vec![0.0; p.len()], vec![0.0; p.len()]);
    for step in 1..=4 {
        // loss = sum(a^2 * 3) + sum(b^3): gradients 6a and 3b^2, large enough to be clipped.
        adam.zero_grad();
        let loss = (a.square() * 3.0).sum(Kind::Float) + b.pow_tensor_scalar(3).sum(Kind::Float);
        loss.backward();
        let norm = adam.clipped_step(lr, max_norm).unwrap();

        let g: Vec<f64> = p
            .iter()
            .enumerate()
            .map(|(i, &x)| if i < 6 { 6.0 * x } else { 3.0 * x * x })
            .collect();
        let expected_norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!(
            (norm - expected_norm).abs() < 1e-4 * expected_norm,
            "step {step}: norm"
        );
        let scale = (max_norm / (expected_norm + 1e-6)).min(1.0);
        let (bc1, bc2) = (1.0 - 0.9f64.powi(step), 1.0 - 0.999f64.powi(step));
        for i in 0..p.len() {
            let gi = g[i] * scale;
            m[i] = 0.9 * m[i] + 0.1 * gi;
            v[i] = 0.999 * v[i] + 0.001 * gi * gi;
            p[i] -= lr / bc1 * m[i] / (v[i].sqrt() / bc2.sqrt() + eps);
        }
        let got: Vec<f32> = [to_vec(&a), to_vec(&b)].concat();
        for (i, (&have, &want)) in got.iter().zip(&p).enumerate() {
            assert!(
                (have as f64 - want).abs() < 1e-5,
                "step {step}: p[{i}] {have} vs {want}"
            );
        }
        let moments: Vec<f32> = adam.m.iter().flat_map(to_vec).collect();
        for (i, (&have, &want)) in moments.iter().zip(&m).enumerate() {
            assert!(
                (have as f64 - want).abs() < 1e-5,
                "step {step}: m[{i}] {have} vs {want}"
            );
        }
    }
    assert_eq!(adam.step, 4);
}
