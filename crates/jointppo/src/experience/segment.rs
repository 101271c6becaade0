//! Experience segments: what a sampler pushes and the trainer pulls. A segment is `steps`
//! consecutive steps of one sampler's `n_envs` environments, time-major, with raw observations
//! and rewards (the trainer normalises with its own statistics) and the behaviour policy's
//! per-sub-action log-probabilities: the [`StepColumns`] a rollout holds too, under the same
//! names, and what a segment adds (final and next observations, episodes). On the wire it is
//! a safetensors blob (format [`SEGMENT_FORMAT`]); the receiver checks its shape against its
//! own config (steps and environments equal to its `async.segment_len` and `num_envs`) before
//! any length is computed from it, and every length with checked arithmetic.

use std::collections::HashMap;
use std::path::Path;

use super::columns::{StepColumns, Widths};
use crate::error::{Error, Result};
use jointppo_policy::container::{self, Array};

/// The container format of a segment on the wire.
pub const SEGMENT_FORMAT: &str = "jointppo-segment";

/// `steps` consecutive steps of one sampler's `n_envs` environments, time-major.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Segment {
    /// Which sampler produced it (unique per sampler process or thread).
    pub sampler: String,
    /// Random per sampler start, so that a sampler restarted under the same name starts a new
    /// sequence: (sampler, incarnation, seq) names a segment.
    pub incarnation: u64,
    /// Its number in that sampler's stream, from 0.
    pub seq: u64,
    /// The run it belongs to (the trainer's run id, from the parameters that acted).
    pub run: String,
    /// Version of the parameters that acted.
    pub version: u64,
    /// Fingerprint of the config it was produced under (see [`crate::asynchronous::fingerprint`]).
    pub fingerprint: String,
    /// Number of environments the sampler steps.
    pub n_envs: usize,
    /// Steps in the segment.
    pub steps: usize,
    /// What the steps recorded, `[steps, n_envs, width]`, observations and rewards raw.
    pub columns: StepColumns,
    /// The final observation of each truncated step, in (step, env) order.
    pub final_obs: Vec<f32>,
    /// `[n_envs, obs_dim]`: the observations after the last step.
    pub next_obs: Vec<f32>,
    /// Undiscounted returns and lengths of the episodes that ended in this segment.
    pub episode_returns: Vec<f32>,
    /// Lengths, in steps, of the same episodes.
    pub episode_lengths: Vec<f32>,
    /// The sampler's environment steps per second while it collected this segment.
    pub samples_per_s: f32,
}

/// Sizes a segment must agree with: the receiver's config.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Shape {
    /// `async.segment_len`.
    pub steps: usize,
    /// `num_envs`.
    pub n_envs: usize,
    /// The sizes of a row's columns.
    pub widths: Widths,
    /// Choices of each discrete head (empty for continuous actions): actions are checked to be
    /// one of them.
    pub heads: Vec<usize>,
}

impl Shape {
    /// The shape `cfg`'s segments have.
    pub fn of(cfg: &crate::config::Config) -> Result<Shape> {
        let (obs_dim, action) = cfg.spaces()?;
        let heads = match &action {
            jointppo_policy::space::ActionSpace::Discrete(d) => d.heads.clone(),
            jointppo_policy::space::ActionSpace::Continuous { .. } => Vec::new(),
        };
        Ok(Shape {
            steps: cfg.asynchronous.segment_len,
            n_envs: cfg.num_envs,
            widths: Widths {
                obs_dim,
                n_sub: action.n_sub(),
                n_logits: action.n_logits(),
            },
            heads,
        })
    }
}

/// The largest magnitude a segment's observations, actions and rewards may have: beyond it a
/// single forged segment would ruin the trainer's running statistics (their variances overflow).
pub const MAX_MAGNITUDE: f32 = 1e9;
/// The largest magnitude of a behaviour log-probability per sub-action: a sampled action's is
/// far inside it (e^-100 is below what sampling in `f32` produces), and beyond it the
/// importance ratios overflow.
pub const MAX_LOGP: f32 = 100.0;

/// `a * b`, or an error naming `what` when it overflows.
fn product(what: &str, a: usize, b: usize) -> Result<usize> {
    a.checked_mul(b)
        .ok_or_else(|| Error::arg(format!("segment.{what}"), "its length overflows"))
}

impl Segment {
    /// Environment steps it holds.
    pub fn samples(&self) -> usize {
        self.steps * self.n_envs
    }

    /// Checks the shape against the receiver's (`steps` and `n_envs` first, so that nothing is
    /// computed from a forged one), then every length (checked arithmetic), every value's
    /// finiteness and every discrete action's range.
    pub fn validate(&self, shape: &Shape) -> Result<()> {
        if (self.steps, self.n_envs) != (shape.steps, shape.n_envs) {
            return Err(Error::arg(
                "segment",
                format!(
                    "has {} steps of {} environments; this run's segments have async.segment_len = {} steps of num_envs = {}",
                    self.steps, self.n_envs, shape.steps, shape.n_envs
                ),
            ));
        }
        let (t, n) = (self.steps, self.n_envs);
        if t == 0 || n == 0 {
            return Err(Error::arg("segment", "has no steps or no environments"));
        }
        let rows = product("rows", t, n)?;
        let c = &self.columns;
        let truncated = c.truncated.iter().filter(|&&x| x).count();
        let obs_dim = shape.widths.obs_dim;
        let mut lengths = Vec::new();
        let f32s = StepColumns::F32.iter().zip(c.f32s().map(Vec::len));
        for (column, got) in f32s.chain(StepColumns::BOOL.iter().zip(c.bools().map(Vec::len))) {
            let want = product(column.name, rows, shape.widths.of(column.width))?;
            lengths.push((column.name, got, want));
        }
        lengths.extend([
            (
                "final_obs",
                self.final_obs.len(),
                product("final_obs", truncated, obs_dim)?,
            ),
            (
                "next_obs",
                self.next_obs.len(),
                product("next_obs", n, obs_dim)?,
            ),
            (
                "episode_lengths",
                self.episode_lengths.len(),
                self.episode_returns.len(),
            ),
        ]);
        for (name, got, want) in lengths {
            if got != want {
                return Err(Error::arg(
                    format!("segment.{name}"),
                    format!("has {got} values, expected {want}"),
                ));
            }
        }
        for (name, values) in self.f32_fields() {
            crate::error::check_finite(&format!("segment.{name}"), values)?;
            let limit = if name == "logp" {
                MAX_LOGP
            } else {
                MAX_MAGNITUDE
            };
            if let Some(i) = values.iter().position(|v| v.abs() > limit) {
                return Err(Error::arg(
                    format!("segment.{name}[{i}]"),
                    format!("{} is beyond ±{limit:e}", values[i]),
                ));
            }
        }
        if let Some(i) = self.episode_lengths.iter().position(|&l| l < 0.0) {
            return Err(Error::arg(
                format!("segment.episode_lengths[{i}]"),
                "is negative",
            ));
        }
        if !shape.heads.is_empty() {
            if let Some((i, a, h)) =
                jointppo_policy::space::first_invalid_choice(&shape.heads, &c.actions)
            {
                return Err(Error::arg(
                    format!("segment.actions[{i}]"),
                    format!("{a} is not a choice of a head with {h}"),
                ));
            }
            if let Some(i) = c.logp.iter().position(|&l| l > 1e-3) {
                return Err(Error::arg(
                    format!("segment.logp[{i}]"),
                    format!("{} is a log-probability above 0", c.logp[i]),
                ));
            }
        }
        Ok(())
    }

    /// The real-valued arrays, by wire name: the step columns', then the segment's own.
    fn f32_fields(&self) -> impl Iterator<Item = (&'static str, &[f32])> {
        let own: [(&'static str, &[f32]); 5] = [
            ("final_obs", &self.final_obs),
            ("next_obs", &self.next_obs),
            ("episode_returns", &self.episode_returns),
            ("episode_lengths", &self.episode_lengths),
            ("samples_per_s", std::slice::from_ref(&self.samples_per_s)),
        ];
        let columns = StepColumns::F32.iter().zip(self.columns.f32s());
        columns
            .map(|(c, data)| (c.name, data.as_slice()))
            .chain(own)
    }

    /// The wire form.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let bools = StepColumns::BOOL.iter().zip(self.columns.bools());
        let mut arrays: Vec<(String, Array)> = self
            .f32_fields()
            .map(|(name, data)| {
                (
                    name.to_string(),
                    Array::F32 {
                        shape: vec![data.len()],
                        data,
                    },
                )
            })
            .collect();
        arrays.extend(bools.map(|(c, data)| {
            (
                c.name.to_string(),
                Array::Bool {
                    shape: vec![data.len()],
                    data,
                },
            )
        }));
        let metadata = HashMap::from([
            ("sampler".to_string(), self.sampler.clone()),
            ("incarnation".to_string(), self.incarnation.to_string()),
            ("seq".to_string(), self.seq.to_string()),
            ("run".to_string(), self.run.clone()),
            ("version".to_string(), self.version.to_string()),
            ("fingerprint".to_string(), self.fingerprint.clone()),
            ("n_envs".to_string(), self.n_envs.to_string()),
            ("steps".to_string(), self.steps.to_string()),
        ]);
        Ok(container::to_bytes(
            Path::new("segment"),
            SEGMENT_FORMAT,
            arrays,
            metadata,
        )?)
    }

    /// Parses the wire form; `origin` names the entry in errors. Lengths are checked by
    /// [`Segment::validate`] afterwards, against the receiver's shape.
    pub fn from_bytes(bytes: &[u8], origin: &str) -> Result<Segment> {
        let c = container::from_bytes(bytes, SEGMENT_FORMAT, Path::new(origin))?;
        let number = |key: &str| -> Result<u64> {
            c.meta(key)?
                .parse()
                .map_err(|_| Error::arg(format!("{origin}.{key}"), "is not a number"))
        };
        let f = |name: &str| c.array(name).and_then(|a| a.to_f32(&c.path, name));
        let b = |name: &str| c.array(name).and_then(|a| a.to_bool(&c.path, name));
        let samples_per_s = f("samples_per_s")?;
        let mut columns = StepColumns::default();
        for (column, c) in columns.f32s_mut().into_iter().zip(&StepColumns::F32) {
            *column = f(c.name)?;
        }
        for (column, c) in columns.bools_mut().into_iter().zip(&StepColumns::BOOL) {
            *column = b(c.name)?;
        }
        let size = |key: &str| -> Result<usize> {
            usize::try_from(number(key)?)
                .map_err(|_| Error::arg(format!("{origin}.{key}"), "is too large"))
        };
        Ok(Segment {
            sampler: c.meta("sampler")?.to_string(),
            incarnation: number("incarnation")?,
            seq: number("seq")?,
            run: c.meta("run")?.to_string(),
            version: number("version")?,
            fingerprint: c.meta("fingerprint")?.to_string(),
            n_envs: size("n_envs")?,
            steps: size("steps")?,
            columns,
            final_obs: f("final_obs")?,
            next_obs: f("next_obs")?,
            episode_returns: f("episode_returns")?,
            episode_lengths: f("episode_lengths")?,
            samples_per_s: samples_per_s.first().copied().unwrap_or(f32::NAN),
        })
    }
}
