//! `jp_policy_loss` through its C signature: every error path returns its code and a message
//! and leaves the outputs untouched; values, gradients and statistics match the Rust learner's
//! loss (the `tch` one, with autograd) and the kernel, on random inputs, for all four kinds.

use std::ffi::CStr;
use std::ptr;

use jointppo::loss::kernel::{self, LossBatch};
use jointppo::loss::tensor::{self, LossTensors};
use jointppo_capi::*;
use jointppo_policy::rng::Rng;

/// The arguments of one call, owned; `run` passes pointers to them, after `edit` has had its way.
struct Call {
    cfg: LossConfig,
    batch: usize,
    n_sub: usize,
    new_logp: Vec<f32>,
    old_logp: Vec<f32>,
    adv: Vec<f32>,
    active: Option<Vec<u8>>,
    loss: f32,
    grad: Vec<f32>,
    stats: LossStats,
}

/// The raw arguments, as C would pass them.
struct Args {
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
}

const SENTINEL: f32 = -12345.0;
const SENTINEL_STATS: LossStats = LossStats {
    unclipped_sample_frac: SENTINEL,
    unclipped_element_frac: SENTINEL,
    clip_frac: SENTINEL,
    approx_kl: SENTINEL,
};

fn config(kind: i32) -> LossConfig {
    LossConfig {
        kind,
        w: 0.5,
        clip_eps: 0.2,
        dual_clip: 0.0,
        reduce_sum: 0,
    }
}

impl Call {
    /// Random log-probabilities whose ratios land both inside and outside the clip range.
    fn random(cfg: LossConfig, batch: usize, n_sub: usize, seed: u64) -> Self {
        let mut rng = Rng::new(seed);
        let n = batch * n_sub;
        let old_logp: Vec<f32> = (0..n).map(|_| -0.1 - 2.0 * rng.uniform() as f32).collect();
        let new_logp = old_logp
            .iter()
            .map(|o| o + 0.6 * (rng.uniform() as f32 - 0.5))
            .collect();
        let adv = (0..batch)
            .map(|_| 2.0 * rng.uniform() as f32 - 1.0)
            .collect();
        let active = (0..n).map(|_| (rng.uniform() < 0.8) as u8).collect();
        Call {
            cfg,
            batch,
            n_sub,
            new_logp,
            old_logp,
            adv,
            active: Some(active),
            loss: SENTINEL,
            grad: vec![SENTINEL; n],
            stats: SENTINEL_STATS,
        }
    }

    fn run(&mut self) -> i32 {
        self.run_edited(|_| {})
    }

    fn run_edited(&mut self, edit: impl FnOnce(&mut Args)) -> i32 {
        let mut a = Args {
            cfg: &self.cfg,
            batch: self.batch,
            n_sub: self.n_sub,
            new_logp: self.new_logp.as_ptr(),
            old_logp: self.old_logp.as_ptr(),
            adv: self.adv.as_ptr(),
            active: self.active.as_ref().map_or(ptr::null(), |a| a.as_ptr()),
            loss_out: &mut self.loss,
            grad_new_logp: self.grad.as_mut_ptr(),
            stats_out: &mut self.stats,
        };
        edit(&mut a);
        // SAFETY: the pointers are to the owned arrays, of the lengths given, unless a test
        // edited them, and then the call must refuse them before reading any memory.
        unsafe {
            jp_policy_loss(
                a.cfg,
                a.batch,
                a.n_sub,
                a.new_logp,
                a.old_logp,
                a.adv,
                a.active,
                a.loss_out,
                a.grad_new_logp,
                a.stats_out,
            )
        }
    }

    fn assert_outputs_untouched(&self, case: &str) {
        assert_eq!(
            self.loss.to_bits(),
            SENTINEL.to_bits(),
            "{case}: loss_out written"
        );
        assert!(
            self.grad.iter().all(|g| g.to_bits() == SENTINEL.to_bits()),
            "{case}: grad written"
        );
        assert_eq!(self.stats, SENTINEL_STATS, "{case}: stats written");
    }
}

fn last_error() -> String {
    // SAFETY: jp_last_error never returns NULL, and the text lives until the next call.
    unsafe { CStr::from_ptr(jp_last_error()) }
        .to_string_lossy()
        .into_owned()
}

/// How an error case spoils a valid call: in its data, or in the raw arguments.
enum Spoil {
    Data(fn(&mut Call)),
    Args(fn(&mut Args)),
}

#[test]
fn every_error_path_returns_its_code_and_message_and_writes_nothing() {
    use Spoil::{Args as A, Data as D};
    let cases: [(&str, i32, &str, Spoil); 29] = [
        (
            "cfg NULL",
            JP_ERR_NULL_POINTER,
            "`cfg`",
            A(|a| a.cfg = ptr::null()),
        ),
        (
            "new_logp NULL",
            JP_ERR_NULL_POINTER,
            "`new_logp`",
            A(|a| a.new_logp = ptr::null()),
        ),
        (
            "old_logp NULL",
            JP_ERR_NULL_POINTER,
            "`old_logp`",
            A(|a| a.old_logp = ptr::null()),
        ),
        (
            "adv NULL",
            JP_ERR_NULL_POINTER,
            "`adv`",
            A(|a| a.adv = ptr::null()),
        ),
        (
            "loss_out NULL",
            JP_ERR_NULL_POINTER,
            "`loss_out`",
            A(|a| a.loss_out = ptr::null_mut()),
        ),
        ("batch 0", JP_ERR_ZERO_SIZE, "`batch`", A(|a| a.batch = 0)),
        ("n_sub 0", JP_ERR_ZERO_SIZE, "`n_sub`", A(|a| a.n_sub = 0)),
        (
            "batch * n_sub overflows",
            JP_ERR_SIZE_OVERFLOW,
            "`batch * n_sub`",
            A(|a| a.batch = usize::MAX),
        ),
        (
            "too many bytes",
            JP_ERR_SIZE_OVERFLOW,
            "`new_logp`",
            A(|a| (a.batch, a.n_sub) = (usize::MAX / 2, 1)),
        ),
        (
            "NaN in new_logp",
            JP_ERR_NON_FINITE,
            "`new_logp`",
            D(|c| c.new_logp[3] = f32::NAN),
        ),
        (
            "inf in old_logp",
            JP_ERR_NON_FINITE,
            "`old_logp`",
            D(|c| c.old_logp[0] = f32::INFINITY),
        ),
        (
            "-inf in adv",
            JP_ERR_NON_FINITE,
            "`adv`",
            D(|c| c.adv[1] = f32::NEG_INFINITY),
        ),
        (
            "NaN in adv",
            JP_ERR_NON_FINITE,
            "`adv`",
            D(|c| c.adv[0] = f32::NAN),
        ),
        (
            "kind -1",
            JP_ERR_INVALID_CONFIG,
            "`kind`",
            D(|c| c.cfg.kind = -1),
        ),
        (
            "kind 4",
            JP_ERR_INVALID_CONFIG,
            "`kind`",
            D(|c| c.cfg.kind = 4),
        ),
        ("w < 0", JP_ERR_INVALID_CONFIG, "`w`", D(|c| c.cfg.w = -0.1)),
        ("w > 1", JP_ERR_INVALID_CONFIG, "`w`", D(|c| c.cfg.w = 1.5)),
        (
            "w NaN",
            JP_ERR_INVALID_CONFIG,
            "`w`",
            D(|c| c.cfg.w = f32::NAN),
        ),
        (
            "clip_eps 0",
            JP_ERR_INVALID_CONFIG,
            "`clip_eps`",
            D(|c| c.cfg.clip_eps = 0.0),
        ),
        (
            "clip_eps < 0",
            JP_ERR_INVALID_CONFIG,
            "`clip_eps`",
            D(|c| c.cfg.clip_eps = -0.2),
        ),
        (
            "clip_eps inf",
            JP_ERR_INVALID_CONFIG,
            "`clip_eps`",
            D(|c| c.cfg.clip_eps = f32::INFINITY),
        ),
        (
            "dual_clip 0.5",
            JP_ERR_INVALID_CONFIG,
            "`dual_clip`",
            D(|c| c.cfg.dual_clip = 0.5),
        ),
        (
            "dual_clip 1",
            JP_ERR_INVALID_CONFIG,
            "`dual_clip`",
            D(|c| c.cfg.dual_clip = 1.0),
        ),
        (
            "dual_clip 1 + eps",
            JP_ERR_INVALID_CONFIG,
            "`dual_clip`",
            D(|c| c.cfg.dual_clip = 1.2),
        ),
        (
            "dual_clip < 0",
            JP_ERR_INVALID_CONFIG,
            "`dual_clip`",
            D(|c| c.cfg.dual_clip = -4.0),
        ),
        (
            "reduce_sum 2",
            JP_ERR_INVALID_CONFIG,
            "`reduce_sum`",
            D(|c| c.cfg.reduce_sum = 2),
        ),
        (
            "active byte 2",
            JP_ERR_INVALID_ARGUMENT,
            "`active`",
            D(|c| c.active.as_mut().unwrap()[5] = 2),
        ),
        (
            "grad overlaps new_logp",
            JP_ERR_INVALID_ARGUMENT,
            "overlaps the input `new_logp`",
            A(|a| a.grad_new_logp = a.new_logp.cast_mut()),
        ),
        (
            "misaligned new_logp",
            JP_ERR_INVALID_ARGUMENT,
            "`new_logp`: is not aligned",
            A(|a| a.new_logp = a.new_logp.cast::<u8>().wrapping_add(1).cast()),
        ),
    ];
    for (case, code, fragment, spoil) in cases {
        let mut call = Call::random(config(JP_LOSS_MIX_RATIO), 4, 3, 1);
        let rc = match spoil {
            Spoil::Data(f) => {
                f(&mut call);
                call.run()
            }
            Spoil::Args(f) => call.run_edited(f),
        };
        let message = last_error();
        assert_eq!(rc, code, "{case}: code (message: {message})");
        assert!(message.starts_with("jp_policy_loss: "), "{case}: {message}");
        assert!(
            message.contains(fragment),
            "{case}: {message:?} lacks {fragment:?}"
        );
        call.assert_outputs_untouched(case);
    }
}

/// The core's configuration that a C configuration stands for.
fn core_config(cfg: &LossConfig) -> jointppo::LossConfig {
    jointppo::LossConfig {
        kind: jointppo::LossKind::ALL[cfg.kind as usize],
        w: cfg.w,
        clip_eps: cfg.clip_eps,
        dual_clip: (cfg.dual_clip != 0.0).then_some(cfg.dual_clip),
        reduction: match cfg.reduce_sum {
            0 => jointppo::Reduction::Mean,
            _ => jointppo::Reduction::Sum,
        },
    }
}

/// The learner's loss (`tch`, autograd) of `call`'s inputs: the loss and its gradient.
fn learner_loss(call: &Call) -> (f32, Vec<f32>) {
    let shape = [call.batch as i64, call.n_sub as i64];
    let new_logp = tch::Tensor::from_slice(&call.new_logp)
        .view(shape)
        .set_requires_grad(true);
    let old_logp = tch::Tensor::from_slice(&call.old_logp).view(shape);
    let adv = tch::Tensor::from_slice(&call.adv);
    let active = call.active.as_ref().map(|a| {
        let floats: Vec<f32> = a.iter().map(|&x| x as f32).collect();
        tch::Tensor::from_slice(&floats).view(shape)
    });
    let loss = tensor::policy_loss(
        &core_config(&call.cfg),
        &LossTensors {
            new_logp: &new_logp,
            old_logp: &old_logp,
            adv: &adv,
            active: active.as_ref(),
        },
    );
    loss.backward();
    let grad = Vec::<f32>::try_from(new_logp.grad().flatten(0, -1)).unwrap();
    (loss.double_value(&[]) as f32, grad)
}

#[test]
fn values_gradients_and_stats_match_the_learner_and_the_kernel_for_all_kinds() {
    let mut seed = 10;
    for kind in [
        JP_LOSS_COMPOUND,
        JP_LOSS_SUB_ACTION,
        JP_LOSS_MIX_RATIO,
        JP_LOSS_MIX_LOSS,
    ] {
        for (dual_clip, reduce_sum, w, masked) in [
            (0.0, 0, 0.5, true),
            (3.0, 0, 0.3, false),
            (0.0, 1, 0.8, true),
            (3.0, 1, 0.5, true),
        ] {
            seed += 1;
            let cfg = LossConfig {
                kind,
                w,
                clip_eps: 0.2,
                dual_clip,
                reduce_sum,
            };
            let case = format!("{cfg:?} masked {masked}");
            let mut call = Call::random(cfg, 32, 5, seed);
            if !masked {
                call.active = None;
            }
            assert_eq!(call.run(), JP_OK, "{case}: {}", last_error());
            assert_eq!(last_error(), "");

            let active: Option<Vec<bool>> = call
                .active
                .as_ref()
                .map(|a| a.iter().map(|&x| x == 1).collect());
            let mut kernel_grad = vec![0.0; call.grad.len()];
            let (kernel_loss, kernel_stats) = kernel::policy_loss(
                &core_config(&cfg),
                &LossBatch {
                    batch: call.batch,
                    n_sub: call.n_sub,
                    new_logp: &call.new_logp,
                    old_logp: &call.old_logp,
                    adv: &call.adv,
                    active: active.as_deref(),
                },
                Some(&mut kernel_grad),
            )
            .unwrap();
            assert_eq!(call.loss.to_bits(), kernel_loss.to_bits(), "{case}");
            assert_eq!(call.grad, kernel_grad, "{case}");
            assert_eq!(call.stats, LossStats::from(&kernel_stats), "{case}");

            let (learner_loss, learner_grad) = learner_loss(&call);
            assert!(
                (call.loss - learner_loss).abs() <= 1e-5 * learner_loss.abs().max(1.0),
                "{case}: loss {} vs the learner's {learner_loss}",
                call.loss
            );
            for (i, (g, l)) in call.grad.iter().zip(&learner_grad).enumerate() {
                assert!(
                    (g - l).abs() <= 1e-5,
                    "{case}: grad[{i}] {g} vs the learner's {l}"
                );
            }
            // The inputs exercise clipping: some gradient is cut.
            assert!(call.stats.unclipped_element_frac < 1.0, "{case}");
        }
    }
}

#[test]
fn the_gradient_and_the_stats_are_optional() {
    let mut full = Call::random(config(JP_LOSS_SUB_ACTION), 8, 3, 5);
    assert_eq!(full.run(), JP_OK);
    let mut bare = Call::random(config(JP_LOSS_SUB_ACTION), 8, 3, 5);
    let rc = bare.run_edited(|a| {
        a.grad_new_logp = ptr::null_mut();
        a.stats_out = ptr::null_mut();
    });
    assert_eq!(rc, JP_OK, "{}", last_error());
    assert_eq!(bare.loss.to_bits(), full.loss.to_bits());
    assert!(bare.grad.iter().all(|g| g.to_bits() == SENTINEL.to_bits()));
    assert_eq!(bare.stats, SENTINEL_STATS);
}

#[test]
fn the_last_error_is_per_thread_and_cleared_by_a_success() {
    let mut call = Call::random(config(JP_LOSS_COMPOUND), 2, 2, 3);
    assert_eq!(call.run_edited(|a| a.batch = 0), JP_ERR_ZERO_SIZE);
    let message = last_error();
    assert!(message.contains("`batch` is 0"), "{message}");
    let other_thread = std::thread::spawn(last_error).join().unwrap();
    assert_eq!(other_thread, "");
    assert_eq!(last_error(), message, "reading it does not clear it");
    assert_eq!(call.run(), JP_OK);
    assert_eq!(last_error(), "");
}

#[test]
fn abi_version_matches_the_header() {
    assert_eq!(jp_abi_version(), JP_ABI_VERSION);
}

/// Log-ratios whose ratios f32 cannot hold are refused (naming the sample), never returned as
/// infinities or NaN; an advantage of 0 gives a gradient of exactly 0 whatever the ratio.
#[test]
fn ratios_beyond_f32_are_refused_and_zero_advantages_give_zero_gradients() {
    for kind in [
        JP_LOSS_COMPOUND,
        JP_LOSS_SUB_ACTION,
        JP_LOSS_MIX_RATIO,
        JP_LOSS_MIX_LOSS,
    ] {
        for (d, adv) in [(95.0f32, 1.0f32), (95.0, -1.0), (800.0, 0.0)] {
            let mut call = Call::random(config(kind), 4, 2, 7);
            call.new_logp[3] = call.old_logp[3] + d;
            call.adv[1] = adv;
            let rc = call.run();
            assert_eq!(
                rc,
                JP_ERR_INVALID_ARGUMENT,
                "kind {kind}, d {d}: {}",
                last_error()
            );
            let msg = last_error();
            assert!(
                msg.contains("`new_logp`") && msg.contains("sample 1"),
                "{msg}"
            );
            call.assert_outputs_untouched("overflow");
        }
        // A large but representable ratio with A = 0: finite outputs, that sample's gradient 0.
        let mut call = Call::random(config(kind), 4, 2, 7);
        call.new_logp[3] = call.old_logp[3] + 60.0;
        call.adv[1] = 0.0;
        assert_eq!(call.run(), JP_OK, "{}", last_error());
        assert_eq!(&call.grad[2..4], &[0.0, 0.0]);
        assert!(call.loss.is_finite() && call.stats.approx_kl.is_finite());
    }
}
