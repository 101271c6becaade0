//! The `jointppo` command: train (serial, asynchronous in one process, or distributed as a
//! trainer and samplers around Redis), resume, evaluate, replay MuJoCo rollouts, plot runs and
//! run whole experiments; export a checkpoint's policy for the play-only library; upgrade an
//! old file to the checksummed format.

#![warn(missing_docs)]

mod distributed;
mod envs;
mod experiment;
mod export;
mod plot;
mod rollout;
mod run_dir;
mod tensorboard;
mod train;
mod upgrade;

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "jointppo",
    version,
    about = "PPO with joint-action losses for compound actions"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train on the config's environment; writes metrics.jsonl, TensorBoard event files,
    /// checkpoints and final.safetensors.
    Train {
        /// TOML config (see configs/); without it, CleanRL's default continuous PPO.
        #[arg(long)]
        config: Option<PathBuf>,
        #[command(flatten)]
        shortcuts: Shortcuts,
        /// Override a config key, e.g. --set loss.kind=mix-ratio --set ppo.learning_rate=1e-3.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Output directory.
        #[arg(long, required_unless_present = "resume")]
        out: Option<PathBuf>,
        /// Continue the run in this directory from its last checkpoint.
        #[arg(long, conflicts_with_all = ["config", "overrides"])]
        resume: Option<PathBuf>,
        /// Save a checkpoint every this many updates.
        #[arg(long, default_value_t = 10)]
        checkpoint_every: u64,
        /// Stop (with a checkpoint) once the run has this many updates; `--resume` goes on.
        #[arg(long)]
        stop_after_updates: Option<u64>,
        /// Hide the progress bar.
        #[arg(long)]
        quiet: bool,
        /// Asynchronous PPO: sampler threads feed the trainer through an in-process store.
        #[arg(long = "async", conflicts_with_all = ["resume", "stop_after_updates"])]
        asynchronous: bool,
        /// Sampler threads with --async (sets async.samplers).
        #[arg(long, requires = "asynchronous", value_parser = clap::value_parser!(u64).range(1..))]
        samplers: Option<u64>,
    },
    /// The trainer of a distributed asynchronous run: pulls experience from a Redis store,
    /// trains, and publishes parameters there; checkpoints after every update.
    Trainer {
        #[command(flatten)]
        store: distributed::StoreArgs,
        #[arg(long, required_unless_present = "resume")]
        config: Option<PathBuf>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Output directory (metrics, checkpoints).
        #[arg(long)]
        out: PathBuf,
        /// Continue the run in --out from its checkpoint and the store's pending experience.
        #[arg(long, conflicts_with_all = ["config", "overrides"])]
        resume: bool,
        /// Delete what the store holds under --prefix (another run's parameters and
        /// experience) before starting; without it, such a store is refused.
        #[arg(long, conflicts_with = "resume")]
        fresh: bool,
        #[arg(long)]
        quiet: bool,
    },
    /// A sampler of a distributed asynchronous run: acts with the trainer's published
    /// parameters and pushes experience to the Redis store until the trainer ends the run.
    Sampler {
        #[command(flatten)]
        store: distributed::StoreArgs,
        /// The same config as the trainer's (it refuses a different one).
        #[arg(long)]
        config: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Name in the store (default HOST-PID); unique per sampler.
        #[arg(long)]
        id: Option<String>,
        /// Seed of its environments and action sampling (default from the process id).
        #[arg(long)]
        seed: Option<u64>,
        /// Seconds to wait for the trainer's first parameters (and for usable ones when the
        /// published parameters are corrupted or wrongly signed).
        #[arg(long, default_value_t = 60.0)]
        wait: f64,
    },
    /// Plot a metric of one or more runs (their metrics.jsonl) against environment steps.
    Plot {
        /// Run directories.
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Output PNG file.
        #[arg(short, long)]
        output: PathBuf,
        #[arg(long, default_value = "episodic_return_mean")]
        metric: String,
    },
    /// Replay an action sequence in a MuJoCo environment; write its observations, rewards,
    /// terminations and truncations as JSON.
    Rollout(rollout::Args),
    /// Run an experiment: a grid of trainings (envs x losses x a swept key x seeds) in
    /// parallel, resumable, then its table and figure.
    Experiment {
        /// The spec, e.g. configs/experiments/halfcheetah-losses.toml.
        #[arg(long)]
        spec: PathBuf,
        /// Where the runs go [default: runs/experiments/NAME].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Runs at once [default: the spec's `parallel`, else one per core].
        #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
        parallel: Option<u64>,
        /// Only rebuild the table and figure from the runs there are.
        #[arg(long)]
        report_only: bool,
        /// Also rewrite the experiment's section of this Markdown file (docs/experiments.md).
        #[arg(long)]
        doc: Option<PathBuf>,
    },
    /// The claims of several experiments (their specs' `[[report.claim]]`) in one table, from
    /// the runs on disk.
    Claims {
        /// An experiment's spec; give one per experiment, in the table's order.
        #[arg(long = "spec", required = true)]
        specs: Vec<PathBuf>,
        /// The folder holding each experiment's runs under its name (docs/results/experiments
        /// for the kept runs) [default: each spec's `out`, else runs/experiments].
        #[arg(long)]
        runs: Option<PathBuf>,
        /// Also rewrite the claims section of this Markdown file (docs/experiments.md).
        #[arg(long)]
        doc: Option<PathBuf>,
    },
    /// Write the policy file of a checkpoint: what acting needs, for the play-only library
    /// (jointppo-policy; `jp_policy_*` in C, `jointppo.Policy` in Java), without libtorch.
    Export(export::Args),
    /// Rewrite a format version 1 checkpoint or policy file (no checksum, so not loaded as it
    /// is) as version 2 with its checksum; only for files you trust.
    Upgrade(upgrade::Args),
    /// Play episodes with a checkpoint on its config's environment and print the mean return.
    Eval {
        #[arg(long)]
        checkpoint: PathBuf,
        #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..))]
        episodes: u64,
        /// Take the most likely action instead of sampling.
        #[arg(long)]
        greedy: bool,
        #[arg(long, default_value_t = 12345)]
        seed: u64,
    },
}

/// Shorthands of `train` for common config keys (applied before `--set`).
#[derive(clap::Args, Clone, Debug, Default, PartialEq)]
struct Shortcuts {
    /// Environment id (env.id): coupled-reach, code-lock, or any of Gymnasium's 21 MuJoCo ids (HalfCheetah-v5, Reacher-v4, ...)
    #[arg(long)]
    env: Option<String>,
    /// Loss kind (loss.kind): compound, sub-action, mix-ratio, mix-loss.
    #[arg(long)]
    loss: Option<String>,
    /// Weight of the compound term (loss.w).
    #[arg(long)]
    w: Option<f32>,
    /// Total environment steps (total_timesteps).
    #[arg(long)]
    steps: Option<u64>,
    /// Minutes of training wall time (minutes): the run ends at the first update after them,
    /// or at total_timesteps if sooner; the learning-rate anneal and loss.w follow the time.
    #[arg(long, allow_hyphen_values = true)]
    minutes: Option<f64>,
    #[arg(long)]
    seed: Option<u64>,
}

impl Shortcuts {
    fn overrides(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let Some(env) = &self.env {
            // A new environment starts from its own defaults, not the config's env options.
            out.push(format!("env={{ id = {env:?} }}"));
        }
        out.extend(self.loss.as_ref().map(|l| format!("loss.kind={l:?}")));
        out.extend(self.w.map(|w| format!("loss.w={w}")));
        out.extend(self.steps.map(|n| format!("total_timesteps={n}")));
        // TOML spells NaN `nan`; the config refuses it, and every other non-positive budget.
        out.extend(self.minutes.map(|m| match m.is_nan() {
            true => "minutes=nan".to_string(),
            false => format!("minutes={m}"),
        }));
        out.extend(self.seed.map(|s| format!("seed={s}")));
        out
    }
}

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::Train {
            config,
            shortcuts,
            overrides,
            out,
            resume,
            checkpoint_every,
            stop_after_updates,
            quiet,
            asynchronous,
            samplers,
        } => {
            if resume.is_some() && shortcuts != Shortcuts::default() {
                anyhow::bail!("--resume continues a run as it was configured: drop --env/--loss/--w/--steps/--minutes/--seed");
            }
            let overrides: Vec<String> =
                shortcuts.overrides().into_iter().chain(overrides).collect();
            if asynchronous {
                let mut overrides = overrides;
                if let Some(n) = samplers {
                    overrides.push(format!("async.samplers={n}"));
                }
                let out = out.expect("clap requires --out");
                return distributed::train_async(config.as_deref(), &overrides, &out, quiet);
            }
            let options = train::Options {
                checkpoint_every: checkpoint_every.max(1),
                stop_after_updates,
                quiet,
            };
            match resume {
                Some(dir) => train::resume(&dir, &options),
                None => train::start(
                    config.as_deref(),
                    &overrides,
                    &out.expect("clap requires --out"),
                    &options,
                ),
            }
        }
        Command::Trainer {
            store,
            config,
            overrides,
            out,
            resume,
            fresh,
            quiet,
        } => distributed::trainer(
            &store,
            config.as_deref(),
            &overrides,
            &out,
            distributed::Start { resume, fresh },
            quiet,
        ),
        Command::Sampler {
            store,
            config,
            overrides,
            id,
            seed,
            wait,
        } => distributed::sampler(&store, &config, &overrides, id, seed, wait),
        Command::Plot {
            runs,
            output,
            metric,
        } => plot::plot(&runs, &metric, &output),
        Command::Eval {
            checkpoint,
            episodes,
            greedy,
            seed,
        } => train::eval(&checkpoint, episodes, greedy, seed),
        Command::Rollout(args) => rollout::run(&args),
        Command::Claims { specs, runs, doc } => {
            experiment::claims(&specs, runs.as_deref(), doc.as_deref())
        }
        Command::Export(args) => export::run(&args),
        Command::Upgrade(args) => upgrade::run(&args),
        Command::Experiment {
            spec,
            out,
            parallel,
            report_only,
            doc,
        } => experiment::run(&experiment::Options {
            spec,
            out,
            parallel: parallel.map(|p| p as usize),
            report_only,
            doc,
        }),
    }
}
