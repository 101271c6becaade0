//! A run directory's files, shared by serial and asynchronous training and by the TensorBoard
//! writer: the checkpoints, metrics.jsonl (one JSON line per update), the resolved config, the
//! run's id and the learning curve.
//!
//! The run id (`run_id.txt`, also in every checkpoint's metadata) ties checkpoints to their
//! directory: a resume refuses a checkpoint of another run, and one whose config.toml was
//! edited (a resume goes on with the checkpoint's config). metrics.jsonl is only appended to,
//! one whole line per write, while a run goes; a resume rewrites it (to a temporary file, then
//! renamed) without the lines after its checkpoint, and without a line torn by a kill.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use jointppo::{Agent, Config};
use serde_json::Value;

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
    let id = format!("{:016x}", jointppo_policy::rng::random_u64());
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

/// Loads the checkpoint of the run in `dir` to resume it, refusing one of another run (its run
/// id, under the metadata key `run_key`, is not the directory's) and a directory whose
/// config.toml was edited, then cuts metrics.jsonl back to the checkpoint.
pub fn resume_checkpoint(dir: &Path, run_key: &str) -> Result<(Agent, HashMap<String, String>)> {
    let path = dir.join(CHECKPOINT);
    if !path.exists() && dir.join(METRICS).exists() {
        bail!(
            "{} has no checkpoint: its run ended before the first one, so there is nothing to resume; start it again with the same --out",
            dir.display()
        );
    }
    let (agent, meta) = Agent::load_with(&path)?;
    check_run_id(dir, &path, meta.get(run_key))?;
    check_config(dir, &path, agent.config())?;
    truncate_metrics(dir, agent.stats().updates)?;
    Ok((agent, meta))
}

/// Checks that the checkpoint `path`, of the run `id`, belongs to the run in `dir`.
fn check_run_id(dir: &Path, path: &Path, id: Option<&String>) -> Result<()> {
    let Some(dir_id) = run_id(dir)? else {
        return Ok(());
    };
    match id {
        Some(id) if *id == dir_id => Ok(()),
        other => bail!(
            "{} belongs to another run ({}) than {} ({dir_id}); resume a run from its own directory",
            path.display(),
            other.map_or("no run id", String::as_str),
            dir.display()
        ),
    }
}

/// Refuses a config.toml in `dir` that is not the config `cfg` of the checkpoint `path`: a
/// resume goes on with the checkpoint's config, so an edit would be silently ignored.
fn check_config(dir: &Path, path: &Path, cfg: &Config) -> Result<()> {
    let file = dir.join(CONFIG);
    let text = match std::fs::read_to_string(&file) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", file.display())),
    };
    let why = format!(
        "a resume goes on with the config of {} (--resume takes no --config or --set): restore {} to it, or start a new run with the edited config",
        path.display(),
        file.display()
    );
    let edited = Config::parse_with_overrides(&text, &[])
        .with_context(|| format!("{} is not a config; {why}", file.display()))?;
    let (ours, theirs) = (
        leaves(&serde_json::to_value(cfg)?),
        leaves(&serde_json::to_value(&edited)?),
    );
    let keys: BTreeSet<&String> = ours.keys().chain(theirs.keys()).collect();
    let show = |v: Option<&Value>| v.map_or("unset".to_string(), Value::to_string);
    let differ: Vec<String> = keys
        .into_iter()
        .filter(|k| ours.get(*k) != theirs.get(*k))
        .map(|k| {
            format!(
                "{k} ({} in the checkpoint, {} in config.toml)",
                show(ours.get(k)),
                show(theirs.get(k))
            )
        })
        .collect();
    if differ.is_empty() {
        return Ok(());
    }
    bail!(
        "{} was edited: {}; {why}",
        file.display(),
        differ.join(", ")
    )
}

/// The values of a JSON document by dotted key (`ppo.learning_rate`), nulls left out.
fn leaves(value: &Value) -> BTreeMap<String, Value> {
    fn walk(key: String, value: &Value, out: &mut BTreeMap<String, Value>) {
        match value {
            Value::Object(fields) if !fields.is_empty() => {
                for (k, v) in fields {
                    let key = if key.is_empty() {
                        k.clone()
                    } else {
                        format!("{key}.{k}")
                    };
                    walk(key, v, out);
                }
            }
            Value::Null => {}
            other => {
                out.insert(key, other.clone());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(String::new(), value, &mut out);
    out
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

/// A run's metrics.jsonl, appended to.
pub struct Metrics {
    file: File,
    path: PathBuf,
}

impl Metrics {
    pub fn open(out: &Path) -> Result<Self> {
        let path = out.join(METRICS);
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        Ok(Metrics { file, path })
    }

    /// Appends `line` with its newline in one write, so a kill leaves no part of a line but a
    /// prefix of the last one (which a resume drops).
    pub fn append(&mut self, line: &Value) -> Result<()> {
        let text = format!("{line}\n");
        self.file
            .write_all(text.as_bytes())
            .and_then(|()| self.file.flush())
            .with_context(|| format!("cannot write {}", self.path.display()))
    }
}

/// Drops metric lines written after the checkpoint being resumed (and any line a kill tore),
/// so each update appears once; the file is replaced whole, never left half written.
fn truncate_metrics(dir: &Path, updates: u64) -> Result<()> {
    let path = dir.join(METRICS);
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let kept: String = text
        .lines()
        .filter(|l| {
            serde_json::from_str::<Value>(l)
                .ok()
                .and_then(|v| v["update"].as_u64())
                .is_some_and(|u| u <= updates)
        })
        .map(|l| format!("{l}\n"))
        .collect();
    jointppo_policy::container::replace_file(&path, kept.as_bytes())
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
