//! What the binary's test files share: running `jointppo`, scratch directories, and a short
//! smoke-config training run.
#![allow(dead_code)] // each test file uses its own part

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the binary under test; `JOINTPPO_BIN` runs the tests against another build (e.g. one
/// without a fix, to see its test fail).
pub fn jointppo(args: &[&str]) -> Output {
    let path = std::env::var("JOINTPPO_BIN").unwrap_or(env!("CARGO_BIN_EXE_jointppo").into());
    Command::new(path)
        .args(args)
        .output()
        .expect("the binary runs")
}

pub fn configs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs")
}

/// An empty scratch directory of this test process, `name` telling the tests apart.
pub fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("jointppo-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Stdout and stderr together, for assertion messages.
pub fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// 12 updates of the smoke config, under a second.
pub const SMALL: [&str; 8] = [
    "--set",
    "total_timesteps=3072",
    "--set",
    "num_envs=4",
    "--set",
    "num_steps=64",
    "--set",
    "ppo.num_minibatches=4",
];

/// `jointppo train` on the smoke config, SMALL, into `out`, with `extra` options.
pub fn train_small(out: &Path, extra: &[&str]) -> Output {
    let config = configs().join("smoke.toml");
    let mut args = vec![
        "train",
        "--quiet",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(SMALL);
    args.extend(extra);
    jointppo(&args)
}

/// The lines of a run's metrics.jsonl.
pub fn metric_lines(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}
