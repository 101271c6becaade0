//! TensorBoard event files beside metrics.jsonl, so `tensorboard --logdir DIR` shows a run
//! live.
//!
//! Each metrics line becomes one `tensorflow.Event` whose step is the line's `global_step` and
//! whose summary holds every number in the line as a scalar (`simple_value`, so f32; the step
//! itself is exact). Nested values get one tag per element: `clipping/clip_frac_per_sub/0`,
//! `clipping/unclipped_by_kind/compound/sample_frac`. Nulls (NaN metrics) and strings
//! (`loss_kind`) are skipped. Tags are grouped by what they measure, after CleanRL:
//!
//! - `losses/`: policy_loss, value_loss, entropy, approx_kl, clip_frac, explained_variance,
//!   grad_norm;
//! - `clipping/`: the joint-action clipping measures, clip_frac_per_sub and unclipped_*;
//! - `async/`: the asynchronous trainer's policy_lag_*, segments_* and
//!   samples_per_s_by_sampler;
//! - `charts/`: everything else (episodic_return_mean, lr, sps, ...), so a new metric shows up
//!   without a change here.
//!
//! The file is TFRecord framing around hand-encoded protobuf (the few fields needed), with its
//! own CRC-32C, rather than a TensorFlow or protobuf dependency for about a hundred lines.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use serde_json::Value;

use crate::run_dir::METRICS;

/// How TensorBoard recognises event files (it reads every file whose name contains "tfevents").
const PREFIX: &str = "events.out.tfevents.";

/// Appends one event per metrics line to the run's event file.
pub struct EventWriter {
    file: BufWriter<File>,
    /// For messages: a full disk must say which file it stopped.
    path: PathBuf,
}

impl EventWriter {
    /// A new event file in `dir`, for a new run.
    pub fn create(dir: &Path) -> Result<Self> {
        let now = unix_time();
        let host = std::fs::read_to_string("/etc/hostname")
            .map(|h| h.trim().to_string())
            .ok()
            .filter(|h| !h.is_empty())
            .unwrap_or_else(|| "localhost".into());
        let path = dir.join(format!(
            "{PREFIX}{}.{host}.{}.0",
            now as u64,
            std::process::id()
        ));
        Self::open(path, now)
    }

    /// An event file at `path`, begun with its file_version event.
    fn open(path: PathBuf, now: f64) -> Result<Self> {
        let file =
            File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        let mut writer = EventWriter {
            file: BufWriter::new(file),
            path,
        };
        // TensorBoard takes the first event's file_version to pick the file format.
        let mut event = Vec::new();
        put_tag(&mut event, 1, 1);
        event.extend(now.to_le_bytes());
        put_bytes(&mut event, 3, b"brain.Event:2");
        writer.record(&event)?;
        Ok(writer)
    }

    /// For a resumed run: replaces the run's event files with one rebuilt from its
    /// metrics.jsonl (already cut back to the checkpoint), so no step appears twice. The
    /// rebuilt events carry the rebuild's wall time: metrics.jsonl keeps none.
    pub fn rebuild(dir: &Path) -> Result<Self> {
        let entries =
            std::fs::read_dir(dir).with_context(|| format!("cannot read {}", dir.display()))?;
        for entry in entries {
            let path = entry?.path();
            if path
                .file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(PREFIX))
            {
                std::fs::remove_file(&path)
                    .with_context(|| format!("cannot remove {}", path.display()))?;
            }
        }
        let mut writer = Self::create(dir)?;
        let text = match std::fs::read_to_string(dir.join(METRICS)) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => {
                return Err(e).context(format!("cannot read {}", dir.join(METRICS).display()))
            }
        };
        // Lines that do not parse are skipped, as truncate_metrics drops them.
        for line in text.lines().filter_map(|l| serde_json::from_str(l).ok()) {
            writer.write(&line)?;
        }
        Ok(writer)
    }

    /// Writes the scalars of one metrics line and flushes, so a live TensorBoard sees it.
    pub fn write(&mut self, line: &Value) -> Result<()> {
        let step = line["global_step"]
            .as_u64()
            .context("a metrics line without global_step")?;
        let mut summary = Vec::new();
        for (tag, x) in scalars(line) {
            let mut value = Vec::new();
            put_bytes(&mut value, 1, tag.as_bytes());
            put_tag(&mut value, 2, 5);
            value.extend(x.to_le_bytes());
            put_bytes(&mut summary, 1, &value);
        }
        let mut event = Vec::new();
        put_tag(&mut event, 1, 1);
        event.extend(unix_time().to_le_bytes());
        put_tag(&mut event, 2, 0);
        put_varint(&mut event, step);
        put_bytes(&mut event, 5, &summary);
        self.record(&event)
    }

    /// One TFRecord: length, its masked CRC, the data, the data's masked CRC; flushed at once,
    /// so a live TensorBoard sees it.
    fn record(&mut self, data: &[u8]) -> Result<()> {
        let len = (data.len() as u64).to_le_bytes();
        let mut write = || -> std::io::Result<()> {
            self.file.write_all(&len)?;
            self.file.write_all(&masked_crc(&len).to_le_bytes())?;
            self.file.write_all(data)?;
            self.file.write_all(&masked_crc(data).to_le_bytes())?;
            self.file.flush()
        };
        write().with_context(|| format!("cannot write {}", self.path.display()))
    }
}

fn unix_time() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The tagged scalars of a metrics line (see the module doc for the tags).
fn scalars(line: &Value) -> Vec<(String, f32)> {
    fn flatten(tag: String, value: &Value, out: &mut Vec<(String, f32)>) {
        match value {
            Value::Number(n) => out.extend(n.as_f64().map(|x| (tag, x as f32))),
            Value::Array(items) => {
                for (i, v) in items.iter().enumerate() {
                    flatten(format!("{tag}/{i}"), v, out);
                }
            }
            Value::Object(fields) => {
                for (k, v) in fields {
                    flatten(format!("{tag}/{k}"), v, out);
                }
            }
            Value::Null | Value::Bool(_) | Value::String(_) => {}
        }
    }
    let mut out = Vec::new();
    if let Value::Object(fields) = line {
        for (key, value) in fields {
            flatten(format!("{}/{key}", group(key)), value, &mut out);
        }
    }
    out
}

fn group(key: &str) -> &'static str {
    match key {
        "policy_loss" | "value_loss" | "entropy" | "approx_kl" | "clip_frac"
        | "explained_variance" | "grad_norm" => "losses",
        "clip_frac_per_sub" => "clipping",
        k if k.starts_with("unclipped_") => "clipping",
        "samples_per_s_by_sampler" => "async",
        k if k.starts_with("policy_lag_") || k.starts_with("segments_") => "async",
        _ => "charts",
    }
}

fn put_varint(buf: &mut Vec<u8>, mut x: u64) {
    while x >= 0x80 {
        buf.push(x as u8 | 0x80);
        x >>= 7;
    }
    buf.push(x as u8);
}

/// A protobuf field key: field number and wire type (0 varint, 1 64-bit, 2 bytes, 5 32-bit).
fn put_tag(buf: &mut Vec<u8>, field: u64, wire_type: u64) {
    put_varint(buf, field << 3 | wire_type);
}

/// A length-delimited field: a string or an embedded message.
fn put_bytes(buf: &mut Vec<u8>, field: u64, bytes: &[u8]) {
    put_tag(buf, field, 2);
    put_varint(buf, bytes.len() as u64);
    buf.extend_from_slice(bytes);
}

/// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78), one table lookup per byte.
fn crc32c(data: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut table = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 == 1 {
                    (c >> 1) ^ 0x82F6_3B78
                } else {
                    c >> 1
                };
                k += 1;
            }
            table[i] = c;
            i += 1;
        }
        table
    };
    !data.iter().fold(!0u32, |c, &b| {
        TABLE[((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8)
    })
}

/// TFRecord's masked CRC: rotated and offset, so a CRC stored in the data checks differently.
fn masked_crc(data: &[u8]) -> u32 {
    crc32c(data).rotate_right(15).wrapping_add(0xa282_ead8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_has_the_standard_check_value() {
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(b""), 0);
    }

    #[test]
    fn every_number_gets_a_grouped_tag_and_nulls_none() {
        let line = serde_json::json!({
            "global_step": 512,
            "loss_kind": "mix-ratio",
            "explained_variance": null,
            "policy_loss": -0.25,
            "clip_frac_per_sub": [0.5, null],
            "unclipped_by_kind": {"compound": {"sample_frac": 1.0}},
            "policy_lag_mean": 1.5,
        });
        let mut want: Vec<(String, f32)> = vec![
            ("charts/global_step".into(), 512.0),
            ("clipping/clip_frac_per_sub/0".into(), 0.5),
            ("async/policy_lag_mean".into(), 1.5),
            ("losses/policy_loss".into(), -0.25),
            (
                "clipping/unclipped_by_kind/compound/sample_frac".into(),
                1.0,
            ),
        ];
        let mut got = scalars(&line);
        got.sort_by(|a, b| a.0.cmp(&b.0));
        want.sort_by(|a, b| a.0.cmp(&b.0));
        assert_eq!(got, want);
    }

    #[test]
    fn a_failed_write_names_the_file() {
        let err = EventWriter::open("/dev/full".into(), unix_time())
            .err()
            .expect("a write to /dev/full fails");
        let message = format!("{err:#}");
        assert!(
            message.contains("cannot write /dev/full") && message.contains("No space left"),
            "{message}"
        );
    }

    #[test]
    fn masked_crc_matches_tensorflow() {
        assert_eq!(masked_crc(b""), 0xa282_ead8);
        // Every TensorFlow event file starts with the 24-byte file_version record: its length
        // header and masked CRC are the bytes 18 00 00 00 00 00 00 00 a3 7f 4b 22.
        assert_eq!(masked_crc(&24u64.to_le_bytes()), 0x224b_7fa3);
    }
}
