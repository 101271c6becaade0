//! Environment stepping speed, printed as JSON lines (`scripts/bench-mujoco` runs this beside
//! Gymnasium and writes docs/benchmarks.md):
//!
//! - `single`: one environment on one thread with uniformly random actions (reset when an
//!   episode ends), beside the raw physics on the same model: the same actions applied with
//!   `mj_step` x frame skip and `mj_resetData` where ours reset, which is the most any
//!   environment on this model can do. Both run without reset noise, so they simulate the very
//!   same states, in alternating chunks of 50 steps, so they see the same disturbances from
//!   whatever else the machine runs.
//! - `vec`: the vectorised environment with 1, 2, 4 and 8 environments, on one thread and on
//!   one per core, with the cores it got (process CPU time over wall time).
//!
//! Each figure is the median of `--rounds` runs. Single-thread figures are per second of this
//! thread's CPU time, so that other programs on a shared machine do not count against either
//! side; the vectorised ones are per second of wall time, which is what the threads save.
//!
//! `cargo run --release -p jointppo-mujoco --example bench_step -- [--steps N] [--rounds R]
//! [--envs ID,ID...] [--vec-env ID | --no-vec]`

mod bench_support;

use std::error::Error;

use jointppo_mujoco::{EnvSpec, Options, VecEnv, ENV_IDS};
use mujoco_rs::prelude::{MjData, MjModel};

use bench_support::{cpu_seconds, random_actions, thread_cpu_seconds};

struct Args {
    /// Environment steps per measurement.
    steps: usize,
    rounds: usize,
    /// The environments of the single-thread measurement (default: all).
    envs: Vec<String>,
    /// The environment of the vectorised measurement (`None`: no vectorised measurement).
    vec_env: Option<String>,
}

fn parse_args() -> Result<Args, Box<dyn Error>> {
    let mut args = Args {
        steps: 20_000,
        rounds: 5,
        envs: ENV_IDS.iter().map(|id| id.to_string()).collect(),
        vec_env: Some("HalfCheetah-v4".into()),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--steps" => args.steps = value()?.parse()?,
            "--rounds" => args.rounds = value()?.parse()?,
            "--envs" => args.envs = value()?.split(',').map(str::to_string).collect(),
            "--vec-env" => args.vec_env = Some(value()?),
            "--no-vec" => args.vec_env = None,
            _ => return Err(format!("unknown argument {flag}").into()),
        }
    }
    Ok(args)
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// Steps per second of ours and of the bare physics, stepped in alternating chunks of
/// [`CHUNK`] steps, so that both see the same disturbances from the rest of the machine.
fn ours_and_raw(
    spec: &EnvSpec,
    model: &MjModel,
    actions: &[f64],
) -> Result<(f64, f64, usize), Box<dyn Error>> {
    let mut env = spec.make(1)?;
    let mut data = MjData::new(model);
    let (dim, frame_skip) = (env.action_dim(), env.frame_skip());
    let (mut ours_s, mut raw_s, mut episodes) = (0.0, 0.0, 0);
    let mut ended = Vec::with_capacity(CHUNK);
    env.reset_f64();
    for chunk in actions.chunks(CHUNK * dim) {
        ended.clear();
        let start = thread_cpu_seconds();
        for action in chunk.chunks_exact(dim) {
            let step = env.try_step(action)?;
            let done = step.terminated || step.truncated;
            if done {
                env.reset_f64();
            }
            ended.push(done);
        }
        ours_s += thread_cpu_seconds() - start;
        let start = thread_cpu_seconds();
        for (action, &done) in chunk.chunks_exact(dim).zip(&ended) {
            data.ctrl_mut().copy_from_slice(action);
            for _ in 0..frame_skip {
                data.step();
            }
            if done {
                data.reset();
            }
        }
        raw_s += thread_cpu_seconds() - start;
        episodes += ended.iter().filter(|&&e| e).count();
    }
    let steps = (actions.len() / dim) as f64;
    Ok((steps / ours_s, steps / raw_s, episodes))
}

/// Steps per measured stretch of [`ours_and_raw`].
const CHUNK: usize = 50;

fn single(id: &str, args: &Args) -> Result<(), Box<dyn Error>> {
    let no_noise = Options {
        reset_noise_scale: Some(0.0),
        ..Options::default()
    };
    let spec = EnvSpec::new(id, &no_noise)?;
    let env = spec.make(1)?;
    let model = MjModel::from_xml(spec.model_path())?;
    let actions = random_actions(&env.action_bounds(), args.steps, 7);
    let (mut ours, mut raw, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    let mut episodes = 0;
    for _ in 0..args.rounds {
        let (ours_sps, raw_sps, n) = ours_and_raw(&spec, &model, &actions)?;
        ours.push(ours_sps);
        raw.push(raw_sps);
        ratios.push(ours_sps / raw_sps);
        episodes = n;
    }
    println!(
        "{}",
        serde_json::json!({
            "bench": "single", "env": id, "steps": args.steps, "episodes": episodes,
            "frame_skip": env.frame_skip(), "ours_sps": median(ours),
            "raw_sps": median(raw), "ours_over_raw": median(ratios),
        })
    );
    Ok(())
}

/// The vectorised environment with 1, 2, 4 and 8 environments, each on one thread and on one
/// per core, so that what the threads buy is measured in the same run.
fn vectorised(args: &Args, id: &str) -> Result<(), Box<dyn Error>> {
    let spec = EnvSpec::new(id, &Options::default())?;
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    for n in [1, 2, 4, 8] {
        let mut thread_counts = vec![1, cores.min(n)];
        thread_counts.dedup();
        for threads in thread_counts {
            let mut envs = VecEnv::from_spec(&spec, n, 1, threads)?;
            let bounds = envs.action_bounds().to_vec();
            let steps = (args.steps / n).max(1);
            let actions: Vec<f32> = random_actions(&bounds, steps * n, 7)
                .into_iter()
                .map(|a| a as f32)
                .collect();
            let (mut sps, mut cores_used) = (Vec::new(), Vec::new());
            for _ in 0..args.rounds {
                envs.reset();
                let (start, cpu) = (
                    std::time::Instant::now(),
                    cpu_seconds(libc::CLOCK_PROCESS_CPUTIME_ID),
                );
                for row in actions.chunks_exact(n * bounds.len()) {
                    envs.step(row)?;
                }
                let wall = start.elapsed().as_secs_f64();
                sps.push((steps * n) as f64 / wall);
                cores_used.push((cpu_seconds(libc::CLOCK_PROCESS_CPUTIME_ID) - cpu) / wall);
            }
            println!(
                "{}",
                serde_json::json!({
                    "bench": "vec", "env": id, "envs": n, "threads": threads,
                    "steps_per_env": steps, "sps": median(sps),
                    "cores_used": median(cores_used),
                })
            );
        }
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = parse_args()?;
    for id in &args.envs {
        single(id, &args)?;
    }
    match &args.vec_env {
        Some(id) => vectorised(&args, id),
        None => Ok(()),
    }
}
