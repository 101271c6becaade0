//! The learner's side of the physics ratio (docs/benchmarks.md): one PPO update's minibatch
//! forwards and backwards in plain Rust (`jointppo::mlp_grad`) against the raw physics of the
//! rollout it learns from, and against this core's own multiply-add peak, all in one process
//! in alternating stretches, so that each sees the machine's speed of the moment.
//!
//! The settings are CleanRL's: a rollout is 2048 steps, and its update 10 epochs of 32
//! minibatches of 64 rows through 64-64 tanh actor and critic MLPs. They fix the update's
//! products: per row, every layer's multiply-adds once forward and twice backward (the weight
//! gradient, and the input gradient of every layer but the first). The raw physics is `mj_step`
//! x frame skip with uniform random actions, reset where the environment's episodes end, as in
//! `bench_step`. `update_over_physics` is what the forwards and backwards alone add to a run
//! per unit of physics; `products_at_peak_over_physics` is the least the products could add, at
//! 100% of the measured peak. A run at 1.5x the physics has 0.5 for all that is not physics.
//!
//! `cargo run --release -p jointppo-mujoco --example bench_minibatch -- [--env ID]
//! [--updates N]` (HalfCheetah-v4 and 20 by default; each update pairs with a rollout's physics).

mod bench_support;

use std::error::Error;
use std::rc::Rc;

use bench_support::{random_actions, thread_cpu_seconds};
use jointppo::mlp_grad::{OutputGrads, Tape};
use jointppo::torch::tensors::to_vec;
use jointppo::torch::TorchPolicy;
use jointppo_mujoco::{EnvSpec, Options};
use jointppo_policy::network::{Activation, NetworkConfig};
use jointppo_policy::rng::Rng;
use mujoco_rs::prelude::{MjData, MjModel};

/// CleanRL's rollout length, and the minibatches of one update (10 epochs of 32) and their rows.
const ROLLOUT: usize = 2048;
const MINIBATCHES: usize = 320;
const ROWS: usize = 64;
/// Peak-loop iterations per measured stretch.
const PEAK_ITERS: usize = 2_000_000;

fn main() -> Result<(), Box<dyn Error>> {
    let (id, updates) = parse_args()?;
    let no_noise = Options {
        reset_noise_scale: Some(0.0),
        ..Options::default()
    };
    let spec = EnvSpec::new(&id, &no_noise)?;
    let (obs_dim, space) = (spec.obs_dim(), spec.action_space());
    let actions = space.n_outputs();
    let network = NetworkConfig::Mlp {
        hidden: vec![64, 64],
        activation: Activation::Tanh,
    };
    let policy = TorchPolicy::new(obs_dim, space, &network, 1);
    let layout = policy
        .plain_backward()
        .ok_or("the plain backward is off (JOINTPPO_BACKWARD=libtorch?)")?;
    let named = policy.named_parameters();
    let params: Vec<f32> = named.iter().flat_map(|(_, p)| to_vec(p)).collect();
    let sizes = named.iter().map(|(name, p)| (name.as_str(), p.numel()));
    let macs_per_row = multiply_adds_per_row(sizes);

    let mut rng = Rng::new(7);
    let mut draw = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.normal() as f32).collect() };
    let obs = draw(ROWS * obs_dim);
    let (d_outputs, d_values, d_log_std) = (draw(ROWS * actions), draw(ROWS), draw(actions));
    let mut grad = vec![0f32; params.len()];
    let mut tape = Tape::default();
    let mut minibatch = || {
        layout.forward_batch(&params, &obs, &mut tape);
        let d = OutputGrads {
            outputs: &d_outputs,
            values: &d_values,
            log_std: &d_log_std,
        };
        layout.backward(&params, &obs, &mut tape, d, &mut grad);
        std::hint::black_box(&grad);
    };
    minibatch();

    let mut physics = RawPhysics::new(&spec, ROLLOUT * updates)?;
    let (mut update_s, mut physics_s, mut peak_s) = (0.0, 0.0, 0.0);
    for _ in 0..updates {
        let start = thread_cpu_seconds();
        (0..MINIBATCHES).for_each(|_| minibatch());
        update_s += thread_cpu_seconds() - start;
        let start = thread_cpu_seconds();
        physics.steps(ROLLOUT);
        physics_s += thread_cpu_seconds() - start;
        let start = thread_cpu_seconds();
        std::hint::black_box(peak::multiply_adds(PEAK_ITERS));
        peak_s += thread_cpu_seconds() - start;
    }
    let n = updates as f64;
    let peak_flops = 2.0 * (PEAK_ITERS * peak::per_iter()) as f64 * n / peak_s;
    let update_flop = 2.0 * (macs_per_row * ROWS * MINIBATCHES) as f64;
    let (update_s, physics_s) = (update_s / n, physics_s / n);
    println!(
        "{}",
        serde_json::json!({
            "bench": "minibatch", "env": id, "updates": updates,
            "peak_gflops": peak_flops / 1e9, "peak_lanes": peak::lanes(),
            "minibatch_us": update_s / MINIBATCHES as f64 * 1e6,
            "gflops": update_flop / update_s / 1e9,
            "share_of_peak": update_flop / update_s / peak_flops,
            "update_s": update_s, "rollout_physics_s": physics_s,
            "update_over_physics": update_s / physics_s,
            "products_at_peak_over_physics": update_flop / peak_flops / physics_s,
        })
    );
    Ok(())
}

/// `mj_step` x frame skip on the environment's model, replaying uniform random actions and
/// resetting where the environment's own episodes ended on them (worked out before timing).
struct RawPhysics {
    data: MjData<Rc<MjModel>>,
    frame_skip: usize,
    dim: usize,
    actions: Vec<f64>,
    ended: Vec<bool>,
    at: usize,
}

impl RawPhysics {
    fn new(spec: &EnvSpec, steps: usize) -> Result<Self, Box<dyn Error>> {
        let mut env = spec.make(1)?;
        let bounds = spec.action_bounds();
        let actions = random_actions(&bounds, steps, 3);
        env.reset_f64();
        let mut ended = Vec::with_capacity(steps);
        for action in actions.chunks_exact(bounds.len()) {
            let step = env.try_step(action)?;
            let done = step.terminated || step.truncated;
            if done {
                env.reset_f64();
            }
            ended.push(done);
        }
        let model = MjModel::from_xml(spec.model_path())?;
        Ok(RawPhysics {
            data: MjData::new(Rc::new(model)),
            frame_skip: env.frame_skip(),
            dim: bounds.len(),
            actions,
            ended,
            at: 0,
        })
    }

    /// The next `n` steps.
    fn steps(&mut self, n: usize) {
        for t in self.at..self.at + n {
            let action = &self.actions[t * self.dim..(t + 1) * self.dim];
            self.data.ctrl_mut().copy_from_slice(action);
            for _ in 0..self.frame_skip {
                self.data.step();
            }
            if self.ended[t] {
                self.data.reset();
            }
        }
        self.at += n;
    }
}

/// Multiply-adds of one minibatch row, forward and backward: each weight once forward, once
/// for its gradient, and once for its layer's input gradient except in the first layers (the
/// observations need none).
fn multiply_adds_per_row<'a>(sizes: impl Iterator<Item = (&'a str, usize)>) -> usize {
    sizes
        .filter(|(name, _)| name.ends_with(".weight"))
        .map(|(name, n)| n * if name.ends_with(".0.weight") { 2 } else { 3 })
        .sum()
}

fn parse_args() -> Result<(String, usize), Box<dyn Error>> {
    let (mut id, mut updates) = ("HalfCheetah-v4".to_string(), 20);
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let value = args.next().ok_or(format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--env" => id = value,
            "--updates" => {
                updates = value.parse().ok().filter(|&n| n > 0).ok_or(format!(
                    "--updates takes a whole number from 1, not {value:?}"
                ))?
            }
            _ => return Err(format!("unknown flag {flag} (--env, --updates)").into()),
        }
    }
    Ok((id, updates))
}

/// The core's multiply-add peak: independent chains of fused multiply-adds in the widest
/// vectors the CPU has, enough of them to hide each one's latency.
mod peak {
    /// Independent chains: more than a multiply-add's latency times the units that run them,
    /// fewer than the sixteen vector registers.
    const CHAINS: usize = 12;

    /// Multiply-adds per iteration of [`multiply_adds`], counted in lanes.
    pub fn per_iter() -> usize {
        CHAINS * lanes()
    }

    /// Lanes per vector the loop runs in (1 without AVX2 and FMA: a scalar loop, no peak).
    pub fn lanes() -> usize {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx512f") {
                return 16;
            }
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                return 8;
            }
        }
        1
    }

    /// `iters` iterations of [`per_iter`] multiply-adds; returns a sum so none is dropped.
    pub fn multiply_adds(iters: usize) -> f32 {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: each runs only where `lanes` found its features.
            match lanes() {
                16 => return unsafe { x86::avx512(iters) },
                8 => return unsafe { x86::avx2(iters) },
                _ => {}
            }
        }
        let mut acc = [0f32; CHAINS];
        for _ in 0..iters {
            acc.iter_mut().for_each(|a| *a = a.mul_add(0.999, 0.001));
        }
        acc.iter().sum()
    }

    #[cfg(target_arch = "x86_64")]
    mod x86 {
        use super::CHAINS;
        use std::arch::x86_64::*;

        /// # Safety
        /// The CPU has AVX-512F.
        #[target_feature(enable = "avx512f")]
        pub unsafe fn avx512(iters: usize) -> f32 {
            let (x, y) = (_mm512_set1_ps(0.999), _mm512_set1_ps(0.001));
            let mut acc = [_mm512_setzero_ps(); CHAINS];
            for _ in 0..iters {
                acc.iter_mut().for_each(|a| *a = _mm512_fmadd_ps(*a, x, y));
            }
            acc.iter().map(|&a| _mm512_reduce_add_ps(a)).sum()
        }

        /// # Safety
        /// The CPU has AVX2 and FMA.
        #[target_feature(enable = "avx2,fma")]
        pub unsafe fn avx2(iters: usize) -> f32 {
            let (x, y) = (_mm256_set1_ps(0.999), _mm256_set1_ps(0.001));
            let mut acc = [_mm256_setzero_ps(); CHAINS];
            for _ in 0..iters {
                acc.iter_mut().for_each(|a| *a = _mm256_fmadd_ps(*a, x, y));
            }
            let mut lanes = [0f32; 8];
            let sum = acc
                .iter()
                .fold(_mm256_setzero_ps(), |s, &a| _mm256_add_ps(s, a));
            _mm256_storeu_ps(lanes.as_mut_ptr(), sum);
            lanes.iter().sum()
        }
    }
}
