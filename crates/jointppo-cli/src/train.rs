//! The training and evaluation loops of the CLI: `act -> env step -> observe`.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use jointppo::envs::EnvBatch;
use jointppo::evaluate::episode_returns;
use jointppo::stats::MetricsLine;
use jointppo::{Agent, Config};

use crate::envs::{self, env_config, Envs};
use crate::run_dir::{self, new_run_dir, Metrics, CHECKPOINT, FINAL, METRICS};
use crate::tensorboard::EventWriter;

pub struct Options {
    pub checkpoint_every: u64,
    pub stop_after_updates: Option<u64>,
    pub quiet: bool,
}

/// Environments and observations of a run; the environment stream is derived from the seed.
struct Run {
    agent: Agent,
    envs: Envs,
    obs: Vec<f32>,
    out: PathBuf,
    /// The run's id (see `run_dir`), stored in its checkpoints.
    run_id: Option<String>,
    /// TensorBoard's copy of metrics.jsonl.
    events: EventWriter,
}

/// The config `train` uses without `--config`: CleanRL's default continuous-control PPO.
const DEFAULT_CONFIG: &str = include_str!("../../../configs/cleanrl-continuous.toml");

/// Reads and validates a config file (the built-in default without one) with `key=value`
/// overrides.
pub fn load_config(config: Option<&Path>, overrides: &[String]) -> Result<Config> {
    let (text, name) = match config {
        Some(path) => (
            std::fs::read_to_string(path)
                .with_context(|| format!("cannot read config {}", path.display()))?,
            path.display().to_string(),
        ),
        None => (
            DEFAULT_CONFIG.to_string(),
            "the default config (configs/cleanrl-continuous.toml)".to_string(),
        ),
    };
    Config::parse_with_overrides(&text, overrides)
        .map_err(anyhow::Error::from)
        .and_then(envs::resolve)
        .with_context(|| format!("in {name}"))
}

pub fn start(
    config: Option<&Path>,
    overrides: &[String],
    out: &Path,
    options: &Options,
) -> Result<()> {
    let cfg = load_config(config, overrides)?;
    let run_id = new_run_dir(out, &cfg)?;
    let mut envs = envs::make(&cfg, cfg.num_envs, cfg.seed)?;
    let obs = envs.reset();
    let agent = Agent::new(cfg)?;
    run(
        Run {
            agent,
            envs,
            obs,
            out: out.to_path_buf(),
            run_id: Some(run_id),
            events: EventWriter::create(out)?,
        },
        options,
    )
}

pub fn resume(dir: &Path, options: &Options) -> Result<()> {
    let path = dir.join(CHECKPOINT);
    let (agent, meta) = run_dir::resume_checkpoint(dir, run_dir::RUN_ID_KEY)?;
    let mut envs = envs::make(agent.config(), agent.config().num_envs, agent.config().seed)?;
    let env_state: serde_json::Value = meta
        .get("env_state")
        .and_then(|s| serde_json::from_str(s).ok())
        .with_context(|| format!("{} has no environment state to resume from", path.display()))?;
    envs.restore(&env_state)?;
    let obs: Vec<f32> = meta
        .get("obs")
        .and_then(|s| serde_json::from_str(s).ok())
        .with_context(|| format!("{} has no current observations", path.display()))?;
    run(
        Run {
            agent,
            envs,
            obs,
            out: dir.to_path_buf(),
            run_id: run_dir::run_id(dir)?,
            events: EventWriter::rebuild(dir)?,
        },
        options,
    )
}

fn save(run: &Run, path: &Path) -> Result<()> {
    let mut extra = HashMap::new();
    extra.insert("env_state".to_string(), run.envs.state().to_string());
    extra.insert("obs".to_string(), serde_json::to_string(&run.obs)?);
    if let Some(id) = &run.run_id {
        extra.insert(run_dir::RUN_ID_KEY.to_string(), id.clone());
    }
    run.agent.save_with(path, &extra)?;
    Ok(())
}

/// The metrics line of the agent's latest update (the core's `MetricsLine`), as JSON.
pub fn metrics_line(agent: &Agent, sps: f64, elapsed: f64) -> serde_json::Value {
    let line = MetricsLine::new(agent.stats(), agent.config().loss.kind, sps, elapsed);
    serde_json::to_value(line).expect("statistics serialise to JSON")
}

/// A progress bar over environment steps (hidden with `quiet`).
pub fn progress_bar(total: u64, position: u64, quiet: bool) -> ProgressBar {
    let bar = ProgressBar::new(total);
    if quiet {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} steps {per_sec} {msg}",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    bar.set_position(position);
    bar
}

fn run(mut run: Run, options: &Options) -> Result<()> {
    let total = run.agent.config().total_timesteps;
    let bar = progress_bar(total, run.agent.stats().global_step, options.quiet);
    let mut metrics = Metrics::open(&run.out)?;
    let started = Instant::now();
    let steps_at_start = run.agent.stats().global_step;
    let stopped_early = loop {
        // The observe that reaches the total trains on the last rollout.
        if run.agent.budget_spent() {
            break false;
        }
        let masks = run.envs.masks();
        let out = run.agent.act(&run.obs, &masks)?;
        let step = run.envs.step(&out.actions)?;
        let updated = run.agent.observe(
            &step.rewards,
            &step.terminated,
            &step.truncated,
            &step.obs,
            Some(&step.final_obs),
        )?;
        run.obs = step.obs;
        bar.set_position(run.agent.stats().global_step);
        if !updated {
            continue;
        }
        let updates = run.agent.stats().updates;
        let t = run.agent.seconds_at_update();
        let sps = (run.agent.stats().global_step - steps_at_start) as f64
            / started.elapsed().as_secs_f64().max(1e-9);
        let line = metrics_line(&run.agent, sps, t);
        metrics.append(&line)?;
        run.events.write(&line)?;
        bar.set_message(format!(
            "return {:.3}",
            run.agent.stats().episodic_return_mean
        ));
        let stop = options.stop_after_updates.is_some_and(|n| updates >= n);
        if stop || updates.is_multiple_of(options.checkpoint_every) {
            save(&run, &run.out.join(CHECKPOINT))?;
        }
        if stop {
            break true;
        }
    };
    bar.finish_and_clear();
    let t = run.agent.train_seconds();
    if stopped_early {
        println!(
            "stopped after update {} ({} steps); continue with: jointppo train --resume {}",
            run.agent.stats().updates,
            run.agent.stats().global_step,
            run.out.display()
        );
        return Ok(());
    }
    save(&run, &run.out.join(FINAL))?;
    save(&run, &run.out.join(CHECKPOINT))?;
    let curve = run_dir::draw_curve(&run.out);
    let s = run.agent.stats();
    let mut stdout = std::io::stdout();
    // Printing may fail (a closed pipe); the run itself is saved already.
    let _ = writeln!(
        stdout,
        "trained {} steps in {} updates ({:.1} s, {:.0} steps/s): final episodic return {:.3} over {} episodes",
        s.global_step,
        s.updates,
        t,
        (s.global_step - steps_at_start) as f64 / started.elapsed().as_secs_f64().max(1e-9),
        s.episodic_return_mean,
        s.episodes
    );
    let _ = writeln!(
        stdout,
        "wrote {}, {}, {} and {}",
        curve.display(),
        run.out.join(METRICS).display(),
        run.out.join(FINAL).display(),
        run.out.join(CHECKPOINT).display()
    );
    Ok(())
}

/// Returns of evaluation episodes, with their mean and spread.
pub struct Evaluation {
    pub env: String,
    pub returns: Vec<f64>,
    pub mean: f64,
    /// Sample standard deviation.
    pub std: f64,
    /// Half-width of the normal 95% interval of the mean (the paper's Table 3).
    pub ci95: f64,
}

/// Plays `episodes` episodes with the policy of `checkpoint` on envs seeded from `seed`.
pub fn evaluate(checkpoint: &Path, episodes: u64, greedy: bool, seed: u64) -> Result<Evaluation> {
    let mut agent = Agent::load(checkpoint)?;
    let env = env_config(agent.config())?.id.clone();
    let mut envs = envs::make(agent.config(), agent.config().num_envs, seed)?;
    let returns = episode_returns(&mut agent, &mut envs, episodes as usize, greedy)?;
    let n = returns.len() as f64;
    let mean = returns.iter().sum::<f64>() / n;
    let std = (returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
    Ok(Evaluation {
        env,
        ci95: 1.96 * std / n.sqrt(),
        returns,
        mean,
        std,
    })
}

pub fn eval(checkpoint: &Path, episodes: u64, greedy: bool, seed: u64) -> Result<()> {
    let e = evaluate(checkpoint, episodes, greedy, seed)?;
    println!(
        "{} episodes of {}: mean return {:.3} ± {:.3} (95% confidence interval; std {:.3})",
        e.returns.len(),
        e.env,
        e.mean,
        e.ci95,
        e.std
    );
    Ok(())
}
