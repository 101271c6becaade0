//! Asynchronous training from the CLI: `train --async` (sampler threads and the trainer in this
//! process), and `trainer` / `sampler` as separate processes around a Redis store.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use jointppo::asynchronous::in_process::train_in_process;
use jointppo::asynchronous::redis_store::{RedisStore, StoreOptions};
use jointppo::asynchronous::sampler::{EnvBatch, Sampler};
use jointppo::asynchronous::store::ExperienceStore;
use jointppo::asynchronous::trainer::{AsyncUpdate, Trainer, RUN_KEY};
use jointppo::{Agent, Config};
use serde_json::json;

use crate::run_dir::{self, draw_curve, new_run_dir, Metrics, CHECKPOINT, FINAL, METRICS};
use crate::tensorboard::EventWriter;
use crate::train::{load_config, metrics_line, progress_bar};

/// The serial metrics plus the asynchronous ones (policy lag, segments, drops, throughput).
fn async_metrics_line(agent: &Agent, update: &AsyncUpdate, elapsed: f64) -> serde_json::Value {
    let mut line = metrics_line(agent, update.samples_per_s, elapsed);
    let extra = json!({
        "policy_lag_min": update.lag_min,
        "policy_lag_mean": update.lag_mean,
        "policy_lag_max": update.lag_max,
        "segments_trained": update.segments,
        "segments_received": update.received,
        "segments_received_total": update.accounting.received,
        "segments_trained_total": update.accounting.trained,
        "segments_dropped": update.accounting.dropped,
        "samples_per_s_by_sampler": update.samples_per_s_by_sampler,
    });
    if let (Some(l), Some(e)) = (line.as_object_mut(), extra.as_object()) {
        l.extend(e.clone());
    }
    line
}

/// Writes each update's metrics line and notes, and moves the progress bar.
struct UpdateLog {
    metrics: Metrics,
    events: EventWriter,
    bar: indicatif::ProgressBar,
}

impl UpdateLog {
    fn new(out: &Path, agent: &Agent, events: EventWriter, quiet: bool) -> Result<Self> {
        let bar = progress_bar(
            agent.config().total_timesteps,
            agent.stats().global_step,
            quiet,
        );
        Ok(UpdateLog {
            metrics: Metrics::open(out)?,
            events,
            bar,
        })
    }

    /// The trainer's `on_update` (`Trainer::step`): called before the update is checkpointed.
    fn record(&mut self, trainer: &Trainer, update: &AsyncUpdate) -> jointppo::Result<()> {
        self.write(trainer.agent(), update)
            .map_err(|e| jointppo::Error::State(format!("writing metrics: {e:#}")))
    }

    fn write(&mut self, agent: &Agent, update: &AsyncUpdate) -> Result<()> {
        let line = async_metrics_line(agent, update, agent.seconds_at_update());
        self.metrics.append(&line)?;
        self.events.write(&line)?;
        self.warn(&update.notes);
        self.bar.set_position(agent.stats().global_step);
        self.bar.set_message(format!(
            "return {:.3} lag {:.1}",
            agent.stats().episodic_return_mean,
            update.lag_mean
        ));
        Ok(())
    }

    fn warn(&self, notes: &[String]) {
        for note in notes {
            self.bar.suspend(|| eprintln!("warning: {note}"));
        }
    }
}

fn finish_run(trainer: &Trainer, out: &Path) -> Result<()> {
    trainer.save(&out.join(FINAL), &[])?;
    trainer.save(&out.join(CHECKPOINT), &[])?;
    let curve = draw_curve(out);
    let (s, acc) = (trainer.agent().stats(), trainer.accounting());
    let mut stdout = std::io::stdout();
    let _ = writeln!(
        stdout,
        "trained {} steps in {} updates: final episodic return {:.3}; segments received {}, trained {}, dropped {:?}",
        s.global_step, s.updates, s.episodic_return_mean, acc.received, acc.trained, acc.dropped
    );
    let _ = writeln!(
        stdout,
        "wrote {}, {} and {}",
        curve.display(),
        out.join(METRICS).display(),
        out.join(FINAL).display()
    );
    Ok(())
}

fn cli_envs(cfg: &Config, seed: u64) -> Result<Box<dyn EnvBatch>> {
    Ok(Box::new(crate::envs::make(cfg, cfg.num_envs, seed)?))
}

/// `jointppo train --async`: sampler threads and the trainer in this process.
pub fn train_async(
    config: Option<&Path>,
    overrides: &[String],
    out: &Path,
    quiet: bool,
) -> Result<()> {
    let cfg = load_config(config, overrides)?;
    crate::envs::env_config(&cfg)?;
    new_run_dir(out, &cfg)?;
    let mut log = UpdateLog::new(
        out,
        &Agent::new(cfg.clone())?,
        EventWriter::create(out)?,
        quiet,
    )?;
    let make = |i: usize| {
        cli_envs(&cfg, cfg.seed.wrapping_add(1 + i as u64))
            .map_err(|e| jointppo::Error::State(format!("{e:#}")))
    };
    let trainer = train_in_process(cfg.clone(), &make, &mut |t, u| log.record(t, u))?;
    log.bar.finish_and_clear();
    finish_run(&trainer, out)
}

/// Where a distributed run's store is and how it is reached (trainer and sampler alike).
#[derive(clap::Args, Debug)]
pub struct StoreArgs {
    /// The store's URL (its form is in the help text, which rustdoc would read as links).
    #[arg(
        long,
        help = "The store: redis://[[USER]:PASSWORD@]HOST:PORT/DB, or rediss://... for TLS"
    )]
    store: String,
    /// Key prefix in the store (one run per prefix).
    #[arg(long, default_value = "jointppo")]
    prefix: String,
    /// A file holding a shared secret: samplers sign their segments and the trainer its
    /// parameters with it (HMAC-SHA256); unsigned or wrongly signed ones are refused.
    #[arg(long, value_name = "FILE")]
    key_file: Option<PathBuf>,
    /// Seconds to wait for a connection and for each reply of the store.
    #[arg(long, default_value_t = 10.0, value_parser = positive_seconds)]
    store_timeout: f64,
}

fn positive_seconds(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 3600.0 => Ok(v),
        _ => Err(format!("`{s}` is not a number of seconds in (0, 3600]")),
    }
}

impl StoreArgs {
    fn connect(&self, consumer: &str) -> Result<RedisStore> {
        let key = match &self.key_file {
            Some(path) => {
                let bytes = std::fs::read(path)
                    .with_context(|| format!("reading the key file {}", path.display()))?;
                let key = bytes.trim_ascii().to_vec();
                anyhow::ensure!(!key.is_empty(), "the key file {} is empty", path.display());
                Some(key)
            }
            None => None,
        };
        let options = StoreOptions {
            timeout: Duration::from_secs_f64(self.store_timeout),
            key,
        };
        Ok(RedisStore::connect(
            &self.store,
            &self.prefix,
            consumer,
            options,
        )?)
    }
}

/// How a trainer starts: a new run (on a store holding none, or clearing it with `fresh`) or
/// resuming the run in its output directory.
pub struct Start {
    pub resume: bool,
    pub fresh: bool,
}

/// `jointppo trainer --store URL`: the trainer of a distributed run; `resume` continues the run
/// in `out` from its checkpoint and the store's pending experience.
pub fn trainer(
    store: &StoreArgs,
    config: Option<&Path>,
    overrides: &[String],
    out: &Path,
    start: Start,
    quiet: bool,
) -> Result<()> {
    let checkpoint = out.join(CHECKPOINT);
    // A checkpoint is checked against its directory before the store is touched.
    let resumed = (start.resume)
        .then(|| run_dir::resume_checkpoint(out, RUN_KEY))
        .transpose()?;
    let redis: Arc<dyn ExperienceStore> = Arc::new(store.connect("trainer")?);
    let mut trainer = if let Some((agent, meta)) = resumed {
        Trainer::resume(agent, &meta, &checkpoint, redis.clone())
            .with_context(|| format!("resuming the trainer from {}", checkpoint.display()))?
    } else {
        let cfg = load_config(
            Some(config.context("--config is needed to start a run")?),
            overrides,
        )?;
        // Refuse a store holding another run before the run directory is created.
        Trainer::check_store(redis.as_ref(), start.fresh)?;
        let run = new_run_dir(out, &cfg)?;
        Trainer::fresh(
            Agent::new(cfg)?,
            redis.clone(),
            Some(checkpoint),
            start.fresh,
            run,
        )?
    };
    let events = if start.resume {
        EventWriter::rebuild(out)?
    } else {
        EventWriter::create(out)?
    };
    let mut log = UpdateLog::new(out, trainer.agent(), events, quiet)?;
    while !trainer.finished() {
        trainer.step(&mut |t, u| log.record(t, u))?;
    }
    log.warn(&trainer.finish(Duration::from_secs(30))?);
    log.bar.finish_and_clear();
    finish_run(&trainer, out)
}

/// `jointppo sampler --store URL`: one sampler of a distributed run; exits when the trainer
/// ends the run.
pub fn sampler(
    store: &StoreArgs,
    config: &Path,
    overrides: &[String],
    id: Option<String>,
    seed: Option<u64>,
    wait_s: f64,
) -> Result<()> {
    let cfg = load_config(Some(config), overrides)?;
    let id = id.unwrap_or_else(|| format!("{}-{}", hostname(), std::process::id()));
    let redis = store.connect(&id)?;
    let seed = seed.unwrap_or_else(|| std::process::id() as u64 ^ cfg.seed);
    let mut sampler = Sampler::new(id.clone(), cfg.clone(), cli_envs(&cfg, seed)?, seed)?;
    let pushed = sampler.run(&redis, Duration::from_secs_f64(wait_s))?;
    println!("sampler {id}: pushed {pushed} segments; the trainer ended the run");
    Ok(())
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "sampler".into())
}
