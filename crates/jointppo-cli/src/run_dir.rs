//! A run directory's files, shared by serial and asynchronous training and by the TensorBoard
//! writer: the checkpoints, metrics.jsonl (one JSON line per update), the resolved config, the
//! run's id and the learning curve.
//!
//! The run id (`run_id.txt`, also in every checkpoint's metadata) ties checkpoints to their
//! directory: a resume refuses a checkpoint of another run. metrics.jsonl is only appended to
//! while a run goes; a resume rewrites it (to a temporary file, then renamed) without the lines
//! after its checkpoint, and without a line torn by a kill.

use std::fs::OpenOptions;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use jointppo::Config;

pub const CHECKPOINT: &str = "checkpoint.safetensors";
pub const FINAL: &str = "final.safetensors";
pub const METRICS: &str = "metrics.jsonl";
pub const CURVE: &str = "curve.png";
pub const CONFIG: &str = "config.toml";
pub const RUN_ID: &str = "run_id.txt";
/// The checkpoint metadata key holding the run id.
pub const RUN_ID_KEY: &str = "run_id";

/// Creates the output directory of a new run, refusing one that holds a run already, writes
/// the resolved config there and returns the new run's id. A directory whose run failed
/// before its first checkpoint holds nothing to resume: it is started again.
pub fn new_run_dir(out: &Path, cfg: &Config) -> Result<String> {
    if out.join(METRICS).exists() {
        if out.join(CHECKPOINT).exists() {
            bail!(
                "{} already holds a run (metrics.jsonl); use --resume {0} or another --out",
                out.display()
            );
        }
        eprintln!(
            "note: {} holds a run that ended before its first checkpoint; starting it again",
            out.display()
        );
        let path = out.join(METRICS);
        std::fs::remove_file(&path).with_context(|| format!("cannot remove {}", path.display()))?;
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let path = out.join(CONFIG);
    std::fs::write(&path, toml_of(cfg)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    let id = format!("{:016x}", jointppo::rng::random_u64());
    let path = out.join(RUN_ID);
    std::fs::write(&path, format!("{id}\n"))
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(id)
}

/// The run id of the directory `dir` (None for a directory made before run ids existed).
pub fn run_id(dir: &Path) -> Result<Option<String>> {
    let path = dir.join(RUN_ID);
    match std::fs::read_to_string(&path) {
        Ok(text) => Ok(Some(text.trim().to_string())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
    }
}

/// Checks that the checkpoint `path` (with its `metadata`) belongs to the run in `dir`.
pub fn check_run_id(
    dir: &Path,
    path: &Path,
    metadata: &std::collections::HashMap<String, String>,
) -> Result<()> {
    let Some(dir_id) = run_id(dir)? else {
        return Ok(());
    };
    match metadata.get(RUN_ID_KEY) {
        Some(id) if *id == dir_id => Ok(()),
        other => bail!(
            "{} belongs to another run ({}) than {} ({dir_id}); resume a run from its own directory",
            path.display(),
            other.map_or("no run id", String::as_str),
            dir.display()
        ),
    }
}

/// The config as TOML, with the keys left unset (`None`) left out: TOML has no null.
fn toml_of(cfg: &Config) -> Result<String> {
    fn drop_nulls(value: &mut serde_json::Value) {
        match value {
            serde_json::Value::Object(map) => {
                map.retain(|_, v| !v.is_null());
                map.values_mut().for_each(drop_nulls);
            }
            serde_json::Value::Array(items) => items.iter_mut().for_each(drop_nulls),
            _ => {}
        }
    }
    let mut value = serde_json::to_value(cfg)?;
    drop_nulls(&mut value);
    let text = toml::to_string(&value).context("the config is not representable as TOML")?;
    Ok(format!("# The resolved config of this run.\n{text}"))
}

/// Appends to a run's metrics.jsonl.
pub fn open_metrics(out: &Path) -> Result<std::fs::File> {
    OpenOptions::new()
        .create(true)
        .append(true)
        .open(out.join(METRICS))
        .with_context(|| format!("cannot open {}", out.join(METRICS).display()))
}

/// Drops metric lines written after the checkpoint being resumed (and any line a kill tore),
/// so each update appears once; the file is replaced whole, never left half written.
pub fn truncate_metrics(dir: &Path, updates: u64) -> Result<()> {
    let path = dir.join(METRICS);
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let kept: String = text
        .lines()
        .filter(|l| {
            serde_json::from_str::<serde_json::Value>(l)
                .ok()
                .and_then(|v| v["update"].as_u64())
                .is_some_and(|u| u <= updates)
        })
        .map(|l| format!("{l}\n"))
        .collect();
    jointppo::checkpoint::replace_file(&path, kept.as_bytes())
        .with_context(|| format!("cannot rewrite {}", path.display()))
}

/// Draws DIR/curve.png; a failure is reported, not fatal (the run is saved already).
pub fn draw_curve(out: &Path) -> PathBuf {
    let curve = out.join(CURVE);
    if let Err(e) = crate::plot::plot(&[out.to_path_buf()], "episodic_return_mean", &curve) {
        eprintln!("warning: no {}: {e:#}", curve.display());
    }
    curve
}
