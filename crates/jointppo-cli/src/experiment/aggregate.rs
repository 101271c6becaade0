//! The aggregate over tasks, after rliable (Agarwal et al. 2021): each task's final scores
//! normalised to one scale, their interquartile mean per loss with a 95% stratified-bootstrap
//! interval, and performance profiles (the fraction of runs above each normalised score).

use std::fmt::Write as _;

use super::runs::{curve_name, scores, sweep_points, RunData};
use super::spec::Spec;
use super::stats::{fraction_above, interval, iqm, mean};
use crate::plot::Line;

/// Points of a performance profile's τ grid.
const TAUS: usize = 101;

/// One line of the aggregate (a loss, and a point of the sweep): its finished runs' normalised
/// scores, task by task.
pub struct Normalised {
    name: String,
    tasks: Vec<Vec<f64>>,
}

impl Normalised {
    fn runs(&self) -> usize {
        self.tasks.iter().map(Vec::len).sum()
    }

    fn tasks_with_runs(&self) -> usize {
        self.tasks.iter().filter(|t| !t.is_empty()).count()
    }

    fn strata(&self) -> Vec<&[f64]> {
        self.tasks.iter().map(Vec::as_slice).collect()
    }
}

/// How the scores were normalised, in words.
pub fn normalisation(spec: &Spec) -> &'static str {
    if spec.report.normalise.is_empty() {
        "per task from its worst run in this experiment (0) to its best (1)"
    } else {
        "per task by `report.normalise`, from its low (0) to its high (1)"
    }
}

/// Every line's normalised scores: rliable's `(score - random) / (reference - random)` with
/// the spec's `report.normalise` as random and reference, else each task's worst and best run
/// of the experiment (we have no random-policy scores); a task whose runs all score the same
/// normalises to 0.
pub fn normalised(spec: &Spec, data: &[RunData]) -> Vec<Normalised> {
    let points = sweep_points(spec);
    let ranges: Vec<(f64, f64)> = (spec.envs.iter())
        .map(|env| match spec.report.normalise.get(env) {
            Some(&[low, high]) => (low, high),
            None => (points.iter())
                .flat_map(|&s| spec.losses.iter().map(move |&l| (s, l)))
                .flat_map(|(s, l)| scores(spec, data, env, s, l))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(v), hi.max(v))
                }),
        })
        .collect();
    (points.iter())
        .flat_map(|&s| spec.losses.iter().map(move |&l| (s, l)))
        .map(|(sweep, loss)| Normalised {
            name: curve_name(spec, loss, sweep),
            tasks: (spec.envs.iter().zip(&ranges))
                .map(|(env, &(low, high))| {
                    let scale = if high > low { high - low } else { 1.0 };
                    (scores(spec, data, env, sweep, loss).iter())
                        .map(|s| (s - low) / scale)
                        .collect()
                })
                .collect(),
        })
        .collect()
}

/// The aggregate table with its caption.
pub fn table(spec: &Spec, normalised: &[Normalised]) -> String {
    let mut t = format!(
        "Aggregate over the experiment's {} (rliable): the final `{}` normalised {}; the \
         interquartile mean (IQM, the mean of the middle half of all runs' normalised scores) \
         with its 95% stratified-bootstrap interval (seeds resampled within each task), the \
         plain mean, the runs and the tasks they are on:\n\n\
         | loss | IQM [95% interval] | mean | runs | tasks |\n|---|---:|---:|---:|---:|\n",
        match spec.envs.len() {
            1 => "task".to_string(),
            n => format!("{n} tasks"),
        },
        spec.report.metric,
        normalisation(spec)
    );
    for line in normalised {
        let all = line.tasks.concat();
        if all.is_empty() {
            let _ = writeln!(t, "| {} | – | – | 0 | 0 |", line.name);
            continue;
        }
        let iqm_text = match interval(&line.strata(), &iqm) {
            Some((lo, hi)) => format!("{:.3} [{lo:.3}, {hi:.3}]", iqm(&all)),
            None => format!("{:.3}", iqm(&all)),
        };
        let _ = writeln!(
            t,
            "| {} | {iqm_text} | {:.3} | {} | {} |",
            line.name,
            mean(&all),
            all.len(),
            line.tasks_with_runs()
        );
    }
    t
}

/// The run-score performance profile of each line over a τ grid from 0 (or the lowest score)
/// to 1 (or the highest), in a band of its 95% stratified-bootstrap interval at each τ.
pub fn profiles(normalised: &[Normalised]) -> Vec<Line> {
    let all = normalised.iter().flat_map(|n| n.tasks.iter().flatten());
    let (lo, hi) = all.fold((0.0f64, 1.0f64), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let taus: Vec<f64> = (0..TAUS)
        .map(|i| lo + (hi - lo) * i as f64 / (TAUS - 1) as f64)
        .collect();
    normalised
        .iter()
        .map(|n| {
            let (all, strata) = (n.tasks.concat(), n.strata());
            let name = format!(
                "{} ({} runs, {} tasks)",
                n.name,
                n.runs(),
                n.tasks_with_runs()
            );
            if all.is_empty() {
                return Line::plain(name, Vec::new());
            }
            Line {
                name,
                points: taus.iter().map(|&t| (t, fraction_above(&all, t))).collect(),
                band: (taus.iter())
                    .filter_map(|&t| {
                        let (a, b) = interval(&strata, &|s| fraction_above(s, t))?;
                        Some((t, a, b))
                    })
                    .collect(),
                runs: Vec::new(),
            }
        })
        .collect()
}
