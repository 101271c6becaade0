//! `jp_policy_loss` through the C ABI, with the gradient and the statistics requested, at the
//! two shapes of the design: a MuJoCo-like rollout minibatch (4096 x 8) and a single microRTS
//! step batch (64 x 6). Throughput is in (sample, sub-action) elements per second.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use jointppo_capi::{
    jp_policy_loss, LossConfig, LossStats, JP_LOSS_COMPOUND, JP_LOSS_MIX_LOSS, JP_LOSS_MIX_RATIO,
    JP_LOSS_SUB_ACTION, JP_OK,
};
use jointppo_policy::rng::Rng;

fn uniform(rng: &mut Rng, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    (0..n)
        .map(|_| lo + (hi - lo) * rng.uniform() as f32)
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("jp_policy_loss");
    for (batch, n_sub) in [(4096usize, 8usize), (64, 6)] {
        let n = batch * n_sub;
        let mut rng = Rng::new(7);
        let old = uniform(&mut rng, n, -2.0, -0.1);
        let new: Vec<f32> = old
            .iter()
            .map(|o| o + 0.3 * (rng.uniform() as f32 - 0.5))
            .collect();
        let adv = uniform(&mut rng, batch, -1.0, 1.0);
        let mut grad = vec![0.0f32; n];
        group.throughput(Throughput::Elements(n as u64));
        for (name, kind) in [
            ("compound", JP_LOSS_COMPOUND),
            ("sub-action", JP_LOSS_SUB_ACTION),
            ("mix-ratio", JP_LOSS_MIX_RATIO),
            ("mix-loss", JP_LOSS_MIX_LOSS),
        ] {
            let cfg = LossConfig {
                kind,
                w: 0.5,
                clip_eps: 0.2,
                dual_clip: 0.0,
                reduce_sum: 0,
            };
            let id = BenchmarkId::new(name, format!("{batch}x{n_sub}"));
            group.bench_function(id, |b| {
                b.iter(|| {
                    let (mut loss, mut stats) = (0.0f32, LossStats::default());
                    // SAFETY: every array has the length given.
                    let rc = unsafe {
                        jp_policy_loss(
                            &cfg,
                            batch,
                            n_sub,
                            new.as_ptr(),
                            old.as_ptr(),
                            adv.as_ptr(),
                            std::ptr::null(),
                            &mut loss,
                            grad.as_mut_ptr(),
                            &mut stats,
                        )
                    };
                    assert_eq!(rc, JP_OK);
                    loss
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
