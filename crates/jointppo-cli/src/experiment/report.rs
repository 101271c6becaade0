//! An experiment's report (Markdown) from its runs' metrics.jsonl and result.json: per task,
//! scores as their mean with a 95% bootstrap interval over seeds and evaluation returns over
//! all evaluation episodes, the pairwise tests and the aggregate over tasks, then the figures.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context, Result};

use super::runs::{cell, load, lookup, rows, run_average, score, RunData};
use super::spec::{RunSpec, Spec};
use super::stats::{mean, mean_interval};
use super::tables::{precision, row_head, table_head};
use super::{aggregate, claims, comparison, figure};

/// A cell of a table: the mean of its values, the 95% bootstrap interval of that mean, and
/// the seeds it has (`n=2 of 3` when some are missing); `–` for none.
fn cell_text(per_run: &[Vec<f64>], seeds: usize) -> String {
    let values: Vec<f64> = per_run.iter().flatten().copied().collect();
    if values.is_empty() {
        return "–".into();
    }
    let m = mean(&values);
    let prec = precision(m);
    let mut s = format!("{m:.prec$}");
    if let Some((lo, hi)) = mean_interval(&values) {
        let _ = write!(s, " [{lo:.prec$}, {hi:.prec$}]");
    }
    let n = per_run.iter().filter(|v| !v.is_empty()).count();
    let _ = write!(s, " n={n}");
    if n < seeds {
        let _ = write!(s, " of {seeds}");
    }
    s
}

/// A table with one cell per row and loss; `value` gives a finished run's numbers.
fn table(spec: &Spec, data: &[RunData], value: &dyn Fn(&RunData) -> Vec<f64>) -> String {
    let names: Vec<String> = spec.losses.iter().map(|l| l.name().to_string()).collect();
    let mut t = table_head(spec, &names, names.len());
    for (env, sweep) in rows(spec) {
        t.push_str(&row_head(spec, &env, sweep));
        for &loss in &spec.losses {
            let per_run: Vec<Vec<f64>> = cell(data, &env, sweep, loss)
                .filter(|d| d.result.is_some())
                .map(value)
                .collect();
            let _ = write!(t, " {} |", cell_text(&per_run, spec.seeds.len()));
        }
        t.push('\n');
    }
    t
}

fn eval_returns(d: &RunData) -> Vec<f64> {
    d.result
        .as_ref()
        .and_then(|r| r["eval"]["returns"].as_array().cloned())
        .unwrap_or_default()
        .iter()
        .filter_map(|v| v.as_f64())
        .collect()
}

/// What the runs' training cost in seconds, from the `time_s` of each run's last line
/// (`timed`; `runs` the runs read): runs written before their metrics recorded it are counted
/// apart, so that a partial sum never reads as the whole.
fn training_time(timed: &[f64], runs: usize) -> String {
    let total: f64 = timed.iter().sum();
    match timed.len() {
        0 => "the runs record no training time".to_string(),
        n if n == runs => format!("the runs' training took {total:.0} s in all"),
        n => format!("{n} of the {runs} runs record their training time, {total:.0} s in all"),
    }
}

/// The machine, in a line.
fn hardware() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mem_gib = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("MemTotal"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(String::new(), |kb| format!(", {:.0} GiB", kb / 1048576.0));
    format!("{cpu}, {cores} cores{mem_gib}")
}

/// How a table's interval reads, for its caption.
const INTERVAL: &str = "mean [95% percentile-bootstrap interval of the mean]";

/// Writes `out/NAME.md` and its figures (`out/NAME.png`, and `out/NAME-profile.png` for more
/// than one task); with `doc`, also rewrites the experiment's section of that Markdown file and
/// copies the figures beside it.
pub fn write(
    spec: &Spec,
    runs: &[RunSpec],
    out: &Path,
    doc: Option<&Path>,
    command: &str,
    wall_s: f64,
) -> Result<()> {
    let data: Vec<RunData> = runs.iter().map(load).collect::<Result<_>>()?;
    let done = data.iter().filter(|d| d.result.is_some()).count();
    let metric = &spec.report.metric;
    let window = spec.report.final_episodes;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let normalised = aggregate::normalised(spec, &data);
    // (file name, what it shows)
    let mut figures = vec![(
        format!("{}.png", spec.name),
        figure::draw(spec, &data, &out.join(format!("{}.png", spec.name)))?,
    )];
    if spec.envs.len() > 1 {
        let name = format!("{}-profile.png", spec.name);
        let lines = aggregate::profiles(&normalised);
        figure::draw_profile(spec, &lines, &out.join(&name))?;
        figures.push((
            name,
            format!(
                "performance profiles: the fraction of runs whose normalised `{metric}` is above \
                 each τ, over all {} tasks (normalised {}), with 95% stratified-bootstrap bands",
                spec.envs.len(),
                aggregate::normalisation(spec)
            ),
        ));
    }

    let timed: Vec<f64> = data
        .iter()
        .filter_map(|d| d.lines.last().and_then(|l| lookup(l, "time_s")))
        .collect();
    let mut md = String::new();
    let title = if spec.title.is_empty() {
        &spec.name
    } else {
        &spec.title
    };
    let _ = writeln!(md, "### {title}\n");
    let _ = writeln!(
        md,
        "`{command}` ({done} of {} runs done; {} steps each; seeds {:?}). {}; {} (this invocation {:.0} s).\n",
        runs.len(),
        spec.steps,
        spec.seeds,
        hardware(),
        training_time(&timed, data.len()),
        wall_s
    );
    let scored = if window == 0 {
        format!("`{metric}` at the last update")
    } else {
        format!("`{metric}` over the last {window} training episodes")
    };
    let _ = writeln!(md, "{scored}, {INTERVAL} over seeds, and n the seeds:\n");
    md.push_str(&table(spec, &data, &|d| {
        score(spec, d).into_iter().collect()
    }));
    if let Some(claims) = claims::table(spec, &data) {
        md.push('\n');
        md.push_str(&claims);
    }
    if let Some(pairwise) = comparison::table(spec, &data) {
        md.push('\n');
        md.push_str(&pairwise);
    }
    md.push('\n');
    md.push_str(&aggregate::table(spec, &normalised));
    if data.iter().any(|d| !eval_returns(d).is_empty()) {
        let _ = writeln!(
            md,
            "\nEvaluation of the final policies ({} episodes per seed, {} actions), {INTERVAL} over all episodes, and n the seeds:\n",
            spec.eval.episodes,
            if spec.eval.greedy { "greedy" } else { "sampled" }
        );
        md.push_str(&table(spec, &data, &eval_returns));
    }
    for averaged in &spec.report.averaged {
        let _ = writeln!(
            md,
            "\n`{averaged}` averaged over training, {INTERVAL} over seeds, and n the seeds:\n"
        );
        md.push_str(&table(spec, &data, &|d| {
            run_average(&d.lines, averaged).into_iter().collect()
        }));
    }
    if !spec.report.reference.is_empty() {
        md.push_str(
            "\nPublished figures for comparison:\n\n| env | source | value |\n|---|---|---:|\n",
        );
        for r in &spec.report.reference {
            let _ = writeln!(md, "| {} | {} | {} |", r.env, r.source, r.value);
        }
    }
    // The figures, linked from `dir` ("" beside the report, "experiments/" from the doc).
    let with_figures = |dir: &str| {
        let mut text = md.clone();
        for (name, drawn) in &figures {
            let _ = write!(text, "\n![{title}]({dir}{name})\n\nThe figure: {drawn}.\n");
        }
        text
    };
    std::fs::write(out.join(format!("{}.md", spec.name)), with_figures(""))?;
    if let Some(doc) = doc {
        let dir = doc.parent().unwrap_or(Path::new(".")).join("experiments");
        std::fs::create_dir_all(&dir)?;
        for (name, _) in &figures {
            std::fs::copy(out.join(name), dir.join(name))?;
        }
        replace_section(doc, &spec.name, &with_figures("experiments/"))?;
    }
    eprintln!(
        "wrote {} and {}{}",
        out.join(format!("{}.md", spec.name)).display(),
        figures
            .iter()
            .map(|(name, _)| out.join(name).display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
        doc.map_or(String::new(), |d| format!(
            ", and its section of {}",
            d.display()
        ))
    );
    Ok(())
}

/// Puts `body` between `<!-- experiment:NAME:begin -->` and its end marker in `doc`
/// (appended when the markers are not there yet); written to a temporary file and renamed.
pub(super) fn replace_section(doc: &Path, name: &str, body: &str) -> Result<()> {
    let (begin, end) = (
        format!("<!-- experiment:{name}:begin -->"),
        format!("<!-- experiment:{name}:end -->"),
    );
    let text = std::fs::read_to_string(doc).unwrap_or_default();
    let block = format!("{begin}\n{body}{end}");
    let new = match (text.find(&begin), text.find(&end)) {
        (Some(b), Some(e)) if e > b => format!("{}{block}{}", &text[..b], &text[e + end.len()..]),
        (None, None) => format!(
            "{}{}{block}\n",
            text,
            if text.ends_with('\n') || text.is_empty() {
                "\n"
            } else {
                "\n\n"
            }
        ),
        _ => {
            return Err(anyhow!(
                "{} has only one of the markers {begin} and {end}; fix it by hand",
                doc.display()
            ))
        }
    };
    let tmp = PathBuf::from(format!("{}.tmp", doc.display()));
    std::fs::write(&tmp, new)?;
    std::fs::rename(&tmp, doc)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::training_time;

    #[test]
    fn training_time_says_when_only_some_runs_record_it() {
        assert_eq!(training_time(&[], 3), "the runs record no training time");
        assert_eq!(
            training_time(&[100.4, 200.0], 2),
            "the runs' training took 300 s in all"
        );
        assert_eq!(
            training_time(&[100.0], 3),
            "1 of the 3 runs record their training time, 100 s in all"
        );
    }
}
