//! `jointppo experiment --spec FILE.toml`: trains every run of a spec's grid, as child
//! processes up to the cores, evaluates each finished run, then writes the experiment's report
//! and figures (`OUT/NAME.md`, `OUT/NAME.png`, and `OUT/NAME-profile.png` for more than one
//! task). Interrupt it and run it again: finished runs are skipped, interrupted ones resume
//! from their last checkpoint.

mod aggregate;
mod claims;
mod comparison;
mod figure;
mod report;
mod runs;
mod significance;
mod spec;
mod stats;
mod tables;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use serde_json::json;

use crate::train::evaluate;
use spec::{RunSpec, Runner, Spec};

/// Written into a run's directory when it is trained and evaluated.
const RESULT: &str = "result.json";
/// The arguments a run was started with, so a changed spec is not mixed with old runs.
const RUN_ARGS: &str = "run.json";

pub struct Options {
    pub spec: PathBuf,
    /// Where the runs go (default `runs/experiments/NAME`).
    pub out: Option<PathBuf>,
    pub parallel: Option<usize>,
    /// Only rebuild the report and figures from the runs there are.
    pub report_only: bool,
    /// A Markdown file whose section for this experiment is rewritten (the figures are copied
    /// next to it, into `experiments/`).
    pub doc: Option<PathBuf>,
}

pub fn run(options: &Options) -> Result<()> {
    let (spec, spec_dir) = Spec::read(&options.spec)?;
    let out = options.out.clone().unwrap_or_else(|| spec.runs_dir());
    let runs = spec.runs(&out);
    let started = Instant::now();
    if !options.report_only {
        let parallel = options
            .parallel
            .or(spec.parallel)
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        execute(&spec, &spec_dir, &runs, parallel)?;
    }
    let command = format!(
        "jointppo experiment --spec {}{}{}",
        options.spec.display(),
        options
            .out
            .as_ref()
            .map_or(String::new(), |o| format!(" --out {}", o.display())),
        options
            .doc
            .as_ref()
            .map_or(String::new(), |d| format!(" --doc {}", d.display()))
    );
    report::write(
        &spec,
        &runs,
        &out,
        options.doc.as_deref(),
        &command,
        started.elapsed().as_secs_f64(),
    )
}

/// Writes the claims of the experiments of `specs` in one table (stdout, and its section of
/// `doc`), from their runs under `runs` (each under its experiment's name), else where each
/// spec puts them.
pub fn claims(specs: &[PathBuf], runs: Option<&Path>, doc: Option<&Path>) -> Result<()> {
    let grids = specs
        .iter()
        .map(|path| {
            let (spec, _) = Spec::read(path)?;
            let out = match runs {
                Some(runs) => runs.join(&spec.name),
                None => spec.runs_dir(),
            };
            let grid = spec.runs(&out);
            Ok((spec, grid))
        })
        .collect::<Result<Vec<_>>>()?;
    let experiments = grids
        .iter()
        .map(|(spec, grid)| Ok((spec, grid.iter().map(runs::load).collect::<Result<_>>()?)))
        .collect::<Result<Vec<_>>>()?;
    let mut command = String::from("jointppo claims");
    for path in specs {
        command.push_str(&format!(" --spec {}", path.display()));
    }
    if let Some(runs) = runs {
        command.push_str(&format!(" --runs {}", runs.display()));
    }
    let body = format!("`{command}`\n\n{}", claims::summary(&experiments));
    print!("{body}");
    if let Some(doc) = doc {
        report::replace_section(doc, "claims", &body)?;
    }
    Ok(())
}

/// What one run's directory holds.
#[derive(Debug, PartialEq)]
enum State {
    Done,
    /// Trained; the evaluation is missing.
    Trained,
    /// A checkpoint to resume from.
    Interrupted,
    Fresh,
}

fn state_of(dir: &Path) -> State {
    if dir.join(RESULT).exists() {
        State::Done
    } else if dir.join("final.safetensors").exists() {
        State::Trained
    } else if dir.join("checkpoint.safetensors").exists() {
        State::Interrupted
    } else {
        State::Fresh
    }
}

/// Runs the runs that are not done, `parallel` at a time; reports every failure at the end.
fn execute(spec: &Spec, spec_dir: &Path, runs: &[RunSpec], parallel: usize) -> Result<()> {
    let todo: Vec<&RunSpec> = runs
        .iter()
        .filter(|r| state_of(&r.dir) != State::Done)
        .collect();
    eprintln!(
        "experiment {}: {} runs, {} done, {} to go, {} at a time",
        spec.name,
        runs.len(),
        runs.len() - todo.len(),
        todo.len(),
        parallel.min(todo.len().max(1))
    );
    let next = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..parallel.min(todo.len()) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(run) = todo.get(i) else { break };
                let t = Instant::now();
                match one_run(spec, spec_dir, run) {
                    Ok(false) => eprintln!(
                        "  skipped {}: another `jointppo experiment` is running it",
                        run.dir.display()
                    ),
                    Ok(true) => eprintln!(
                        "  done {} ({:.0} s) [{}/{}]",
                        run.dir.display(),
                        t.elapsed().as_secs_f64(),
                        i + 1,
                        todo.len()
                    ),
                    Err(e) => {
                        eprintln!("  FAILED {}: {e:#}", run.dir.display());
                        failures
                            .lock()
                            .unwrap_or_else(|p| p.into_inner())
                            .push(format!("{}: {e:#}", run.dir.display()));
                    }
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap_or_else(|p| p.into_inner());
    if !failures.is_empty() {
        bail!(
            "{} of {} runs failed (run the command again to retry them):\n  {}",
            failures.len(),
            todo.len(),
            failures.join("\n  ")
        );
    }
    Ok(())
}

/// The options that define a run (not how it is resumed).
fn run_args(spec: &Spec, spec_dir: &Path, run: &RunSpec) -> Vec<String> {
    let mut args = Vec::new();
    let mut sets: Vec<String> = spec.set.clone();
    sets.extend(spec.env_set.get(&run.env).into_iter().flatten().cloned());
    if let (Some(sweep), Some(i)) = (&spec.sweep, run.sweep_index) {
        sets.extend(sweep.overrides(i));
    }
    match spec.runner {
        Runner::Jointppo => {
            if let Some(base) = &spec.base {
                args.extend(["--config".into(), spec_dir.join(base).display().to_string()]);
            }
            args.extend(["--env".into(), run.env.clone()]);
        }
        Runner::Microrts => {
            args.extend(["--map".into(), run.env.clone()]);
            args.extend(spec.args.iter().cloned());
        }
    }
    args.extend([
        "--loss".into(),
        run.loss.name().into(),
        "--seed".into(),
        run.seed.to_string(),
        "--steps".into(),
        spec.steps.to_string(),
    ]);
    for s in sets {
        args.extend(["--set".into(), s]);
    }
    args
}

/// Trains (or resumes) one run in a child process, then evaluates it; `false` when another
/// runner holds the run (two invocations on one spec share the work instead of colliding).
fn one_run(spec: &Spec, spec_dir: &Path, run: &RunSpec) -> Result<bool> {
    let parent = run.dir.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent)
        .with_context(|| format!("cannot create {}", parent.display()))?;
    let lock_path = run.dir.with_extension("lock");
    let lock = std::fs::File::create(&lock_path)
        .with_context(|| format!("cannot create {}", lock_path.display()))?;
    // Released by the OS when this process ends, however it ends.
    match lock.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => return Ok(false),
        Err(std::fs::TryLockError::Error(e)) => {
            return Err(e).with_context(|| format!("cannot lock {}", lock_path.display()))
        }
    }
    let args = run_args(spec, spec_dir, run);
    let recorded = run.dir.join(RUN_ARGS);
    let mut state = state_of(&run.dir);
    if state == State::Done {
        // Another runner finished it since this one looked.
        return Ok(true);
    }
    if state != State::Fresh {
        let before: Vec<String> = std::fs::read(&recorded)
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
            .unwrap_or_default();
        if before != args {
            bail!(
                "{} holds a run made with other options ({}); remove it or give another --out",
                run.dir.display(),
                recorded.display()
            );
        }
    } else if run.dir.exists() {
        // A run that died before its first checkpoint: nothing in it to keep.
        std::fs::remove_dir_all(&run.dir)
            .with_context(|| format!("cannot clear {}", run.dir.display()))?;
    }
    if state == State::Fresh {
        std::fs::create_dir_all(&run.dir)
            .with_context(|| format!("cannot create {}", run.dir.display()))?;
        std::fs::write(&recorded, serde_json::to_vec_pretty(&args)?)?;
    }
    if matches!(state, State::Fresh | State::Interrupted) {
        train(spec, run, &args, state == State::Interrupted)?;
        state = State::Trained;
    }
    debug_assert_eq!(state, State::Trained);
    let evaluation = if spec.runner == Runner::Jointppo && spec.eval.episodes > 0 {
        let e = evaluate(
            &run.dir.join("final.safetensors"),
            spec.eval.episodes,
            spec.eval.greedy,
            10_000 + run.seed,
        )?;
        json!({"episodes": e.returns.len(), "mean": e.mean, "std": e.std,
               "ci95": e.ci95, "returns": e.returns, "greedy": spec.eval.greedy})
    } else {
        serde_json::Value::Null
    };
    let result = json!({
        "env": run.env,
        "loss": run.loss.name(),
        "sweep": run.sweep_index.map(|i| spec.sweep_label(i)),
        "seed": run.seed,
        "eval": evaluation,
    });
    let tmp = run.dir.join(format!("{RESULT}.tmp"));
    std::fs::write(&tmp, serde_json::to_vec_pretty(&result)?)?;
    std::fs::rename(&tmp, run.dir.join(RESULT))?;
    Ok(true)
}

fn train(spec: &Spec, run: &RunSpec, args: &[String], resume: bool) -> Result<()> {
    let log_path = run.dir.join("log.txt");
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .with_context(|| format!("cannot open {}", log_path.display()))?;
    let dir = run.dir.display().to_string();
    let mut command = match spec.runner {
        Runner::Jointppo => {
            let mut c = Command::new(std::env::current_exe()?);
            c.arg("train").arg("--quiet");
            if resume {
                c.args(["--resume", &dir]);
            } else {
                c.args(args).args(["--out", &dir]);
            }
            c
        }
        Runner::Microrts => {
            let java_run = Path::new("java/run");
            if !java_run.exists() {
                bail!("the microrts runner needs java/run: run the experiment from the repository root");
            }
            let mut c = Command::new(java_run);
            c.arg("Train").args(args).args(["--out", &dir]);
            if resume {
                c.args(["--resume", &format!("{dir}/checkpoint.safetensors")]);
            }
            c
        }
    };
    let status = command
        .stdout(log.try_clone()?)
        .stderr(log)
        .status()
        .with_context(|| format!("cannot start the run of {dir}"))?;
    if !status.success() {
        let tail = std::fs::read_to_string(&log_path).unwrap_or_default();
        let tail: Vec<&str> = tail.lines().filter(|l| !is_backtrace(l)).collect();
        bail!(
            "training exited with {status}; the end of {}:\n{}",
            log_path.display(),
            tail[tail.len().saturating_sub(6)..].join("\n")
        );
    }
    Ok(())
}

/// A line of a backtrace (Rust's `Stack backtrace:`, `  12: frame`, `at file:line`, or Java's
/// `\tat Class.method`): left out of a failed run's tail, whose message is above them.
fn is_backtrace(line: &str) -> bool {
    let t = line.trim_start();
    let frame_number = t
        .split_once(": ")
        .is_some_and(|(n, _)| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()));
    line.starts_with("Stack backtrace:")
        || (line.starts_with(char::is_whitespace) && (t.starts_with("at ") || frame_number))
}
