//! The runs an experiment's report reads, and how its parts find them: one run's metrics and
//! result, a number at a dotted path, a run's final score, and the grid's rows and cells (an
//! environment and a sweep point, a loss).

use anyhow::{Context, Result};

use jointppo::LossKind;

use super::spec::{RunSpec, Spec};
use super::RESULT;

/// What the report reads of one run.
pub(super) struct RunData<'a> {
    pub run: &'a RunSpec,
    pub lines: Vec<serde_json::Value>,
    /// result.json, once the run is done.
    pub result: Option<serde_json::Value>,
}

pub(super) fn load(run: &RunSpec) -> Result<RunData<'_>> {
    let path = run.dir.join("metrics.jsonl");
    let lines = match std::fs::read_to_string(&path) {
        Ok(text) => text
            .lines()
            .enumerate()
            .map(|(i, l)| {
                serde_json::from_str(l)
                    .with_context(|| format!("{}:{}: not a JSON line", path.display(), i + 1))
            })
            .collect::<Result<_>>()?,
        Err(_) => Vec::new(),
    };
    let result = std::fs::read(run.dir.join(RESULT))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    Ok(RunData { run, lines, result })
}

/// A number at a dotted path (`unclipped_by_kind.compound.sample_frac`). A key also names the
/// entry of a list of `[name, value]` pairs, the form maps keyed by an enum take in the Java
/// side's learner statistics (`learner.last_update.unclipped_by_kind`).
pub(super) fn lookup(v: &serde_json::Value, path: &str) -> Option<f64> {
    path.split('.')
        .try_fold(v, |v, key| match v {
            serde_json::Value::Array(pairs) => pairs
                .iter()
                .find(|pair| pair.get(0).and_then(|name| name.as_str()) == Some(key))
                .and_then(|pair| pair.get(1)),
            _ => v.get(key),
        })?
        .as_f64()
}

/// The episode-weighted mean of `metric` over the last `window` episodes (the last update's
/// value when `window` is 0); `None` before any.
fn final_score(lines: &[serde_json::Value], metric: &str, window: u64) -> Option<f64> {
    if window == 0 {
        return lines.iter().rev().find_map(|l| lookup(l, metric));
    }
    // The episodes finished so far: top-level in `jointppo train`'s lines, the learner's count
    // in the Java side's.
    let episodes = |line: &serde_json::Value| {
        lookup(line, "episodes").or_else(|| lookup(line, "learner.episodes"))
    };
    let (mut sum, mut weight) = (0.0, 0.0);
    for (i, line) in lines.iter().enumerate().rev() {
        let before = i
            .checked_sub(1)
            .and_then(|j| episodes(&lines[j]))
            .unwrap_or(0.0);
        let episodes = episodes(line)?;
        let n = (episodes - before).max(0.0);
        if let (Some(v), true) = (lookup(line, metric), n > 0.0) {
            sum += v * n;
            weight += n;
        }
        if weight >= window as f64 {
            break;
        }
    }
    (weight > 0.0).then(|| sum / weight)
}

/// Mean of `metric` over all updates.
pub(super) fn run_average(lines: &[serde_json::Value], metric: &str) -> Option<f64> {
    let values: Vec<f64> = lines.iter().filter_map(|l| lookup(l, metric)).collect();
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

/// The rows of the tables: one per environment, times the sweep's values.
pub(super) fn rows(spec: &Spec) -> Vec<(String, Option<usize>)> {
    let sweep = sweep_points(spec);
    spec.envs
        .iter()
        .flat_map(|e| sweep.iter().map(move |&s| (e.clone(), s)))
        .collect()
}

/// The points of the sweep (one, `None`, without a sweep).
pub(super) fn sweep_points(spec: &Spec) -> Vec<Option<usize>> {
    match &spec.sweep {
        Some(s) => (0..s.len()).map(Some).collect(),
        None => vec![None],
    }
}

/// The runs of one cell of the grid.
pub(super) fn cell<'a>(
    data: &'a [RunData<'a>],
    env: &'a str,
    sweep: Option<usize>,
    loss: LossKind,
) -> impl Iterator<Item = &'a RunData<'a>> {
    data.iter()
        .filter(move |d| d.run.env == env && d.run.sweep_index == sweep && d.run.loss == loss)
}

/// The score of a finished run (`report.metric` at the end of training).
pub(super) fn score(spec: &Spec, d: &RunData) -> Option<f64> {
    d.result.as_ref()?;
    final_score(&d.lines, &spec.report.metric, spec.report.final_episodes)
}

/// The scores of a cell's finished runs.
pub(super) fn scores(
    spec: &Spec,
    data: &[RunData],
    env: &str,
    sweep: Option<usize>,
    loss: LossKind,
) -> Vec<f64> {
    cell(data, env, sweep, loss)
        .filter_map(|d| score(spec, d))
        .collect()
}

/// The name of a curve: the loss, and the sweep point when there is one.
pub(super) fn curve_name(spec: &Spec, loss: LossKind, sweep: Option<usize>) -> String {
    match sweep {
        None => loss.name().to_string(),
        Some(i) => {
            let key = &spec.sweep.as_ref().expect("a sweep").key;
            let point = format!("{key} = {}", spec.sweep_label(i));
            if spec.losses.len() == 1 {
                point
            } else {
                format!("{}, {point}", loss.name())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{final_score, lookup};

    #[test]
    fn the_final_score_weights_updates_by_the_java_learners_episodes() {
        let line = |episodes: u64, ret: f64| serde_json::json!({"episodic_return_mean": ret, "learner": {"episodes": episodes}});
        let lines = [line(2, 1.0), line(5, 3.0)];
        let score = |window| final_score(&lines, "episodic_return_mean", window).unwrap();
        assert_eq!(score(3), 3.0);
        assert!((score(5) - (3.0 * 3.0 + 1.0 * 2.0) / 5.0).abs() < 1e-12);
    }

    #[test]
    fn a_dotted_path_reaches_into_maps_and_lists_of_named_pairs() {
        let line = serde_json::json!({
            "learner": {"last_update": {"unclipped_by_kind": [
                ["compound", {"sample_frac": 0.25}],
                ["sub-action", {"sample_frac": 0.75}],
            ]}},
            "win_rate": 0.5,
        });
        assert_eq!(lookup(&line, "win_rate"), Some(0.5));
        let path = "learner.last_update.unclipped_by_kind.sub-action.sample_frac";
        assert_eq!(lookup(&line, path), Some(0.75));
        assert_eq!(
            lookup(
                &line,
                "learner.last_update.unclipped_by_kind.mix-loss.sample_frac"
            ),
            None
        );
        assert_eq!(lookup(&line, "learner.missing"), None);
    }
}
