//! An experiment's figures (PNG): a panel per environment with the metric over training or
//! the final score against the swept values, each line the mean over seeds in a band of its 95%
//! bootstrap interval; and the performance profiles of the aggregate over tasks.

use std::path::Path;

use anyhow::{anyhow, Result};
use plotters::prelude::*;

use jointppo::LossKind;

use super::runs::{cell, curve_name, lookup, rows, score, RunData};
use super::spec::{Figure, Spec};
use super::stats::{mean, mean_interval};
use crate::plot::{draw_axes, draw_lines, ensure_font, extent, panel, si_label, Line};

/// Updates a curve point averages over.
const SMOOTHING: usize = 10;

/// "n seeds", or "2-3 seeds" when the points of a line have different numbers.
fn seeds_text(counts: impl Iterator<Item = usize>) -> String {
    let (lo, hi) = counts.fold((usize::MAX, 0), |(lo, hi), n| (lo.min(n), hi.max(n)));
    match (lo, hi) {
        (_, 0) => "no seeds".into(),
        (1, 1) => "1 seed".into(),
        (lo, hi) if lo == hi => format!("{hi} seeds"),
        (lo, hi) => format!("{lo}-{hi} seeds"),
    }
}

/// A named mean over seeds at each x, from each x's values: the band of its bootstrap interval
/// (none when no x has two values), and the seeds' own lines when `seed_lines`.
fn mean_line(name: &str, xs: &[f64], per_seed: &[Vec<Option<f64>>], seed_lines: bool) -> Line {
    let mut points = Vec::new();
    let mut band = Vec::new();
    let mut counts = Vec::new();
    for (i, &x) in xs.iter().enumerate() {
        let values: Vec<f64> = per_seed.iter().filter_map(|s| s[i]).collect();
        if values.is_empty() {
            continue;
        }
        let m = mean(&values);
        points.push((x, m));
        band.push(mean_interval(&values).map(|(lo, hi)| (x, lo, hi)));
        counts.push(values.len());
    }
    let band = if band.iter().any(Option::is_some) {
        (band.iter().zip(&points))
            .map(|(b, &(x, m))| b.unwrap_or((x, m, m)))
            .collect()
    } else {
        Vec::new()
    };
    let runs = if seed_lines {
        (per_seed.iter())
            .map(|s| {
                (xs.iter().zip(s))
                    .filter_map(|(&x, y)| Some((x, (*y)?)))
                    .collect()
            })
            .collect()
    } else {
        Vec::new()
    };
    Line {
        name: format!("{name} ({})", seeds_text(counts.into_iter())),
        points,
        band,
        runs,
    }
}

/// A cell's curve over training from its finished runs (or, before any finished, those under
/// way): `metric` by update index at the runs' mean step, as far as the shortest run goes,
/// each run smoothed by a trailing mean over SMOOTHING updates (one update's return is one or
/// two episodes).
fn curve(name: &str, cell: &[&RunData], metric: &str, seed_lines: bool) -> Line {
    let done: Vec<&RunData> = cell
        .iter()
        .copied()
        .filter(|d| d.result.is_some())
        .collect();
    let runs: Vec<&RunData> = if done.is_empty() {
        cell.iter()
            .copied()
            .filter(|d| !d.lines.is_empty())
            .collect()
    } else {
        done
    };
    let len = runs.iter().map(|d| d.lines.len()).min().unwrap_or(0);
    let mut xs = Vec::new();
    let mut per_seed: Vec<Vec<f64>> = vec![Vec::new(); runs.len()];
    for i in 0..len {
        let at = |d: &RunData| {
            Some((
                lookup(&d.lines[i], "global_step")?,
                lookup(&d.lines[i], metric)?,
            ))
        };
        let Some(points) = runs.iter().map(|d| at(d)).collect::<Option<Vec<_>>>() else {
            continue;
        };
        xs.push(mean(&points.iter().map(|p| p.0).collect::<Vec<_>>()));
        for (seed, p) in per_seed.iter_mut().zip(points) {
            seed.push(p.1);
        }
    }
    let smoothed: Vec<Vec<Option<f64>>> = per_seed
        .iter()
        .map(|y| {
            (0..y.len())
                .map(|i| Some(mean(&y[i.saturating_sub(SMOOTHING - 1)..=i])))
                .collect()
        })
        .collect();
    mean_line(name, &xs, &smoothed, seed_lines)
}

/// One panel per environment: curves of the metric over training, a line per loss and sweep
/// point, or the final score per loss against the swept values; each the mean over seeds with
/// its band. Returns what it drew, in words.
pub fn draw(spec: &Spec, data: &[RunData], out: &Path) -> Result<String> {
    ensure_font()?;
    let metric = &spec.report.metric;
    let seed_lines = spec.figure.seed_lines;
    let default = if spec.sweep.is_some() {
        Figure::Final
    } else {
        Figure::Curves
    };
    // The sweep on the x axis, when the figure is the final score against it.
    let x_sweep = match spec.report.figure.unwrap_or(default) {
        Figure::Final => spec.sweep.as_ref(),
        Figure::Curves => None,
    };
    let panels = spec.envs.len();
    let root = BitMapBackend::new(out, (1100, 420 * panels as u32)).into_drawing_area();
    let err = |e: DrawingAreaErrorKind<_>| anyhow!("drawing {}: {e:?}", out.display());
    root.fill(&WHITE).map_err(err)?;
    for (env, area) in spec.envs.iter().zip(root.split_evenly((panels, 1))) {
        let cell = |loss: LossKind, sweep: Option<usize>| -> Vec<&RunData> {
            cell(data, env, sweep, loss).collect()
        };
        let lines: Vec<Line> = match x_sweep {
            None => rows(spec)
                .into_iter()
                .filter(|(e, _)| e == env)
                .flat_map(|(_, sweep)| spec.losses.iter().map(move |&loss| (loss, sweep)))
                .map(|(loss, sweep)| {
                    let name = curve_name(spec, loss, sweep);
                    curve(&name, &cell(loss, sweep), metric, seed_lines)
                })
                .collect(),
            Some(s) => {
                let xs: Vec<f64> = (0..s.len()).map(|i| i as f64).collect();
                spec.losses
                    .iter()
                    .map(|&loss| {
                        // Per seed, its run's score at each sweep point.
                        let per_seed: Vec<Vec<Option<f64>>> = (spec.seeds.iter())
                            .map(|&seed| {
                                (0..s.len())
                                    .map(|i| {
                                        let run = cell(loss, Some(i))
                                            .into_iter()
                                            .find(|d| d.run.seed == seed)?;
                                        score(spec, run)
                                    })
                                    .collect()
                            })
                            .collect();
                        mean_line(loss.name(), &xs, &per_seed, seed_lines)
                    })
                    .collect()
            }
        };
        let (x_max, lo, hi) = extent(&lines).unwrap_or((1.0, 0.0, 1.0));
        let (x_min, x_max) = match x_sweep {
            Some(s) => (-0.5, (s.len() as f64 - 0.5).max(0.5)),
            None => (0.0, x_max),
        };
        let caption = match x_sweep {
            Some(s) => format!("{env}: final {metric} vs {}", s.key),
            // The smoothing is said under the figure; a long caption is cut at the edge.
            None => format!("{env}: {metric} over training"),
        };
        let label_of = |x: &f64| match x_sweep {
            Some(s) => {
                let i = x.round();
                if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < s.len() {
                    spec.sweep_label(i as usize)
                } else {
                    String::new()
                }
            }
            None => si_label(x),
        };
        panel(&area, &caption, x_min..x_max, lo..hi, |chart, legend| {
            let x_desc = x_sweep.map_or("global_step", |s| s.key.as_str());
            let ticks = x_sweep.map_or(10, |s| s.len() * 4 + 1);
            draw_axes(chart, x_desc, metric, &label_of, ticks)?;
            draw_lines(chart, legend, &lines, x_sweep.is_some())
        })?;
    }
    root.present().map_err(err)?;
    let band = format!(
        "mean over the seeds done in a band of its 95% bootstrap interval{}",
        if seed_lines {
            ", a thin line per seed"
        } else {
            ""
        }
    );
    Ok(match (x_sweep, &spec.sweep) {
        (Some(s), _) => format!("the final `{metric}` per loss against `{}` ({band})", s.key),
        (None, sweep) => format!(
            "`{metric}` over training, a line per loss{} ({band}; each run's {SMOOTHING}-update trailing mean)",
            sweep
                .as_ref()
                .map_or(String::new(), |s| format!(" and value of `{}`", s.key))
        ),
    })
}

/// The performance profiles of the aggregate over tasks (from `aggregate::profiles`), one
/// panel.
pub fn draw_profile(spec: &Spec, lines: &[Line], out: &Path) -> Result<()> {
    ensure_font()?;
    let root = BitMapBackend::new(out, (1100, 480)).into_drawing_area();
    let err = |e: DrawingAreaErrorKind<_>| anyhow!("drawing {}: {e:?}", out.display());
    root.fill(&WHITE).map_err(err)?;
    let taus = lines.iter().flat_map(|l| l.points.iter().map(|p| p.0));
    let (x_min, x_max) = taus.fold((0.0f64, 1.0f64), |(lo, hi), x| (lo.min(x), hi.max(x)));
    let caption = format!(
        "{}: performance profiles over {} tasks",
        spec.name,
        spec.envs.len()
    );
    panel(
        &root,
        &caption,
        x_min..x_max,
        -0.02..1.02,
        |chart, legend| {
            draw_axes(
                chart,
                &format!("normalised {} τ", spec.report.metric),
                "fraction of runs with score > τ",
                &si_label,
                10,
            )?;
            draw_lines(chart, legend, lines, false)
        },
    )?;
    root.present().map_err(err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::seeds_text;

    #[test]
    fn a_legend_counts_the_seeds_of_its_line() {
        assert_eq!(seeds_text([5, 5, 5].into_iter()), "5 seeds");
        assert_eq!(seeds_text([3, 2, 3].into_iter()), "2-3 seeds");
        assert_eq!(seeds_text([1].into_iter()), "1 seed");
        assert_eq!(seeds_text(std::iter::empty()), "no seeds");
    }
}
