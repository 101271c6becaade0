//! A run directory's files, shared by serial and asynchronous training and by the TensorBoard
//! writer: the checkpoints, metrics.jsonl (one JSON line per update), the resolved config and
//! the learning curve.

use std::fs::OpenOptions;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use jointppo::Config;

pub const CHECKPOINT: &str = "checkpoint.safetensors";
pub const FINAL: &str = "final.safetensors";
pub const METRICS: &str = "metrics.jsonl";
pub const CURVE: &str = "curve.png";
pub const CONFIG: &str = "config.toml";

/// Creates the output directory of a new run, refusing one that holds a run already, and
/// writes the resolved config there.
pub fn new_run_dir(out: &Path, cfg: &Config) -> Result<()> {
    if out.join(METRICS).exists() {
        bail!(
            "{} already holds a run (metrics.jsonl); use --resume {0} or another --out",
            out.display()
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let path = out.join(CONFIG);
    std::fs::write(&path, toml_of(cfg)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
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

/// Drops metric lines written after the checkpoint being resumed, so each update appears once.
pub fn truncate_metrics(dir: &Path, updates: u64) -> Result<()> {
    let path = dir.join(METRICS);
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(());
    };
    let kept: Vec<&str> = text
        .lines()
        .filter(|l| {
            serde_json::from_str::<serde_json::Value>(l)
                .ok()
                .and_then(|v| v["update"].as_u64())
                .is_some_and(|u| u <= updates)
        })
        .collect();
    std::fs::write(
        &path,
        kept.iter().map(|l| format!("{l}\n")).collect::<String>(),
    )
    .with_context(|| format!("cannot rewrite {}", path.display()))?;
    Ok(())
}

/// Draws DIR/curve.png; a failure is reported, not fatal (the run is saved already).
pub fn draw_curve(out: &Path) -> PathBuf {
    let curve = out.join(CURVE);
    if let Err(e) = crate::plot::plot(&[out.to_path_buf()], "episodic_return_mean", &curve) {
        eprintln!("warning: no {}: {e:#}", curve.display());
    }
    curve
}
