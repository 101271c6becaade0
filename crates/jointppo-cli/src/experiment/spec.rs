//! An experiment spec (a TOML file in configs/experiments/) and the grid of runs it stands for:
//! environments x losses x values of one swept key x seeds.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde::Deserialize;

use jointppo::LossKind;

/// Which program trains a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Runner {
    /// `jointppo train` on a built-in or MuJoCo environment.
    #[default]
    Jointppo,
    /// `java/run Train` on Gym-microRTS (the JNI bridge; build it first).
    Microrts,
}

/// One hyperparameter swept over values.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sweep {
    /// A config key (`loss.clip_coef`), given to each run as `--set key=value`; with `sets`,
    /// only the name of the swept quantity.
    pub key: String,
    /// The values, as TOML values (numbers, strings, arrays).
    #[serde(default)]
    pub values: Vec<toml::Value>,
    /// Instead of `values`: per point of the sweep, the `key=value` overrides that make it (for
    /// points that differ in more than one key, e.g. a fixed `w` against a schedule of `w`).
    #[serde(default)]
    pub sets: Vec<Vec<String>>,
    /// Names of the values in tables and figures (default: the values themselves).
    #[serde(default)]
    pub labels: Vec<String>,
}

impl Sweep {
    pub fn len(&self) -> usize {
        self.values.len().max(self.sets.len())
    }

    /// The overrides of point `i`.
    pub fn overrides(&self, i: usize) -> Vec<String> {
        match self.values.get(i) {
            Some(v) => vec![format!("{}={v}", self.key)],
            None => self.sets[i].clone(),
        }
    }
}

/// Evaluation of each finished run.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalSpec {
    /// Episodes played with the final policy (sampling actions); 0 for none.
    #[serde(default = "default_eval_episodes")]
    pub episodes: u64,
    #[serde(default)]
    pub greedy: bool,
}

fn default_eval_episodes() -> u64 {
    100
}

impl Default for EvalSpec {
    fn default() -> Self {
        EvalSpec {
            episodes: default_eval_episodes(),
            greedy: false,
        }
    }
}

/// What the table and the figure show.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportSpec {
    /// The metrics.jsonl field drawn against steps and scored at the end of training.
    #[serde(default = "default_metric")]
    pub metric: String,
    /// Score of a run: the episode-weighted mean of `metric` over its last this-many episodes
    /// (`episodes` counts of metrics.jsonl), or over the last update when 0.
    #[serde(default = "default_window")]
    pub final_episodes: u64,
    /// More metrics.jsonl fields to average over the whole run, one table each (e.g.
    /// `unclipped_sample_frac`).
    #[serde(default)]
    pub averaged: Vec<String>,
    /// Reference numbers to print beside ours: `[[report.reference]]` rows.
    #[serde(default)]
    pub reference: Vec<Reference>,
    /// Claims of the paper the report checks against the runs: `[[report.claim]]` rows.
    #[serde(default)]
    pub claim: Vec<Claim>,
    /// What the figure draws; by default the final score against the swept values when there
    /// is a sweep, else curves over training.
    #[serde(default)]
    pub figure: Option<Figure>,
    /// Per environment, the scores that normalise to 0 and 1 in the aggregate over tasks
    /// (rliable's random and reference scores), e.g. `normalise = { "Hopper-v4" = [18, 3234] }`;
    /// all environments or none. Without it each task's worst run scores 0 and its best 1.
    #[serde(default)]
    pub normalise: std::collections::BTreeMap<String, [f64; 2]>,
}

/// How the figures are drawn (`[figure]`; what they show is `report.figure`).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FigureSpec {
    /// A thin line per seed under each mean curve, to show what the band summarises.
    #[serde(default)]
    pub seed_lines: bool,
}

/// The figure of an experiment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Figure {
    /// The metric over training, a line per loss and point of the sweep (mean over seeds).
    Curves,
    /// The final score per loss against the swept values (needs a sweep).
    Final,
}

/// A published figure for one environment (e.g. the paper's Table 3).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    pub env: String,
    /// Who reported it, e.g. "paper, mix-ratio".
    pub source: String,
    pub value: String,
}

/// A claim that one loss scores higher than another on one environment (e.g. the paper's
/// Table 3: mix-ratio above compound on HalfCheetah), which the report gives a verdict.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Claim {
    /// The claim in words, with where it was made.
    pub text: String,
    pub env: String,
    /// The loss claimed to score higher.
    pub better: LossKind,
    /// The loss it is claimed to beat.
    pub than: LossKind,
    /// In an experiment with a `[sweep]`, the point the claim is about, by its label.
    #[serde(default)]
    pub at: Option<String>,
}

fn default_metric() -> String {
    "episodic_return_mean".into()
}

fn default_window() -> u64 {
    100
}

impl Default for ReportSpec {
    fn default() -> Self {
        ReportSpec {
            metric: default_metric(),
            final_episodes: default_window(),
            averaged: Vec::new(),
            reference: Vec::new(),
            claim: Vec::new(),
            figure: None,
            normalise: Default::default(),
        }
    }
}

/// The spec file as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    pub name: String,
    /// A sentence for the report's heading.
    #[serde(default)]
    pub title: String,
    #[serde(default)]
    pub runner: Runner,
    /// The config every run starts from, relative to the spec file (jointppo runner; default:
    /// CleanRL's continuous PPO).
    #[serde(default)]
    pub base: Option<PathBuf>,
    pub envs: Vec<String>,
    pub losses: Vec<LossKind>,
    pub seeds: Vec<u64>,
    /// Environment steps per run.
    pub steps: u64,
    /// Overrides for every run, `key=value` (jointppo: `--set`; microrts: `--set` too).
    #[serde(default)]
    pub set: Vec<String>,
    /// Overrides for the runs of one environment, e.g. `Ant-v4 = ["env.use_contact_forces=true"]`.
    #[serde(default)]
    pub env_set: std::collections::BTreeMap<String, Vec<String>>,
    /// More command-line options for every run of the microrts runner (e.g. `--envs 24`).
    #[serde(default)]
    pub args: Vec<String>,
    #[serde(default)]
    pub sweep: Option<Sweep>,
    #[serde(default)]
    pub eval: EvalSpec,
    #[serde(default)]
    pub report: ReportSpec,
    #[serde(default)]
    pub figure: FigureSpec,
    /// Runs at once (default: one per core).
    #[serde(default)]
    pub parallel: Option<usize>,
    /// Where the runs go, relative to the working directory (default `runs/experiments/NAME`);
    /// two specs with the same runs can share them and report different metrics.
    #[serde(default)]
    pub out: Option<PathBuf>,
}

/// One run of the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSpec {
    pub env: String,
    pub loss: LossKind,
    /// Index into the sweep's values, if there is a sweep.
    pub sweep_index: Option<usize>,
    pub seed: u64,
    /// The run's directory under the experiment's output.
    pub dir: PathBuf,
}

impl Spec {
    /// Where its runs go: `out`, else `runs/experiments/NAME`.
    pub fn runs_dir(&self) -> PathBuf {
        self.out
            .clone()
            .unwrap_or_else(|| Path::new("runs/experiments").join(&self.name))
    }

    /// Reads and checks a spec; errors name the file and the key.
    pub fn read(path: &Path) -> Result<(Spec, PathBuf)> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read experiment spec {}", path.display()))?;
        let doc: toml::Value = toml::from_str(&text)
            .with_context(|| format!("{} is not valid TOML", path.display()))?;
        let spec: Spec = serde_path_to_error::deserialize(doc)
            .map_err(|e| anyhow::anyhow!("{}: at `{}`: {}", path.display(), e.path(), e.inner()))?;
        spec.validate()
            .with_context(|| format!("in experiment spec {}", path.display()))?;
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Ok((spec, dir))
    }

    fn validate(&self) -> Result<()> {
        let safe = |s: &str| {
            !s.is_empty()
                && s.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
        };
        if !safe(&self.name) {
            bail!(
                "`name` {:?} must be letters, digits, '-', '_' or '.'",
                self.name
            );
        }
        for (key, empty) in [
            ("envs", self.envs.is_empty()),
            ("losses", self.losses.is_empty()),
            ("seeds", self.seeds.is_empty()),
        ] {
            if empty {
                bail!("`{key}` lists nothing to run");
            }
        }
        if let Some(env) = self.envs.iter().find(|e| !safe(e)) {
            bail!("`envs`: {env:?} is not an environment id");
        }
        if self.steps == 0 {
            bail!("`steps` must be at least 1");
        }
        if self.parallel == Some(0) {
            bail!("`parallel` must be at least 1");
        }
        if let Some(s) = &self.set.iter().find(|s| !s.contains('=')) {
            bail!("`set`: {s:?} is not key=value");
        }
        for (env, sets) in &self.env_set {
            if !self.envs.contains(env) {
                bail!("`env_set.{env}`: {env} is not one of `envs`");
            }
            if let Some(s) = sets.iter().find(|s| !s.contains('=')) {
                bail!("`env_set.{env}`: {s:?} is not key=value");
            }
        }
        if self.runner == Runner::Microrts && self.base.is_some() {
            bail!("`base` is for the jointppo runner; give the microrts runner `args` and `set`");
        }
        let normalise = &self.report.normalise;
        if let Some(env) = normalise.keys().find(|e| !self.envs.contains(e)) {
            bail!("`report.normalise.{env}`: {env} is not one of `envs`");
        }
        if let Some(env) = self
            .envs
            .iter()
            .find(|e| !normalise.is_empty() && !normalise.contains_key(*e))
        {
            bail!(
                "`report.normalise` gives no range for {env}: give every environment one, or none"
            );
        }
        if let Some((env, [low, high])) = normalise
            .iter()
            .find(|(_, [l, h])| !(l.is_finite() && h.is_finite() && h > l))
        {
            bail!("`report.normalise.{env}`: [{low}, {high}] is not a range [low, high] with low < high");
        }
        for (i, claim) in self.report.claim.iter().enumerate() {
            let key = format!("report.claim[{i}]");
            if !self.envs.contains(&claim.env) {
                bail!("`{key}.env`: {} is not one of `envs`", claim.env);
            }
            for (name, loss) in [("better", claim.better), ("than", claim.than)] {
                if !self.losses.contains(&loss) {
                    bail!("`{key}.{name}`: {} is not one of `losses`", loss.name());
                }
            }
            if claim.better == claim.than {
                bail!("`{key}`: a loss is claimed to beat itself");
            }
            match (&self.sweep, &claim.at) {
                (None, None) => {}
                (None, Some(_)) => bail!("`{key}.at`: there is no `[sweep]` to name a point of"),
                (Some(_), None) => bail!("`{key}.at`: name the sweep point the claim is about"),
                (Some(_), Some(at)) => {
                    if self.claim_point(claim).is_none() {
                        bail!("`{key}.at`: {at:?} is not the label of a sweep point");
                    }
                }
            }
        }
        if self.sweep.is_none() && self.report.figure == Some(Figure::Final) {
            bail!("`report.figure = \"final\"` draws the score against a sweep: add a `[sweep]`");
        }
        if let Some(sweep) = &self.sweep {
            if sweep.values.is_empty() == sweep.sets.is_empty() {
                bail!("`sweep` needs either `values` or `sets`, not both or neither");
            }
            if !sweep.sets.is_empty() && sweep.labels.len() != sweep.sets.len() {
                bail!(
                    "`sweep.labels` must name each of the {} `sets`",
                    sweep.sets.len()
                );
            }
            if let Some(s) = sweep.sets.iter().flatten().find(|s| !s.contains('=')) {
                bail!("`sweep.sets`: {s:?} is not key=value");
            }
            if !sweep.labels.is_empty() && sweep.labels.len() != sweep.len() {
                bail!(
                    "`sweep.labels` has {} names for {} values",
                    sweep.labels.len(),
                    sweep.len()
                );
            }
        }
        Ok(())
    }

    /// The sweep point a claim is about (`None` without a sweep; checked when read).
    pub fn claim_point(&self, claim: &Claim) -> Option<usize> {
        let sweep = self.sweep.as_ref()?;
        let at = claim.at.as_ref()?;
        (0..sweep.len()).find(|&i| self.sweep_label(i) == *at)
    }

    /// The label of sweep value `i`.
    pub fn sweep_label(&self, i: usize) -> String {
        let sweep = self.sweep.as_ref().expect("a sweep");
        sweep
            .labels
            .get(i)
            .cloned()
            .unwrap_or_else(|| value_text(&sweep.values[i]))
    }

    /// Every run, in the order they are started: environment by environment (so a partly done
    /// experiment has whole environments), seed by seed within one.
    pub fn runs(&self, out: &Path) -> Vec<RunSpec> {
        let sweep: Vec<Option<usize>> = match &self.sweep {
            Some(s) => (0..s.len()).map(Some).collect(),
            None => vec![None],
        };
        let mut runs = Vec::new();
        for env in &self.envs {
            for &seed in &self.seeds {
                for &sweep_index in &sweep {
                    for &loss in &self.losses {
                        let mut cell = loss.name().to_string();
                        if let Some(i) = sweep_index {
                            cell = format!(
                                "{cell}_{}={}",
                                self.sweep.as_ref().unwrap().key,
                                dir_safe(&self.sweep_label(i))
                            );
                        }
                        runs.push(RunSpec {
                            env: env.clone(),
                            loss,
                            sweep_index,
                            seed,
                            dir: out.join(env).join(cell).join(format!("seed-{seed}")),
                        });
                    }
                }
            }
        }
        runs
    }
}

/// A TOML value as it is written on a `--set` command line.
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn dir_safe(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}
