//! An experiment's report (Markdown) from its runs' metrics.jsonl and result.json: per task,
//! scores as their mean with a 95% bootstrap interval over seeds and evaluation returns over
//! all evaluation episodes, the pairwise tests and the aggregate over tasks, then the figures.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context, Result};

use jointppo::LossKind;

use super::spec::{RunSpec, Spec};
use super::stats::{mean, mean_interval};
use super::{aggregate, comparison, figure, RESULT};

/// What the report reads of one run.
pub(super) struct RunData<'a> {
    pub run: &'a RunSpec,
    pub lines: Vec<serde_json::Value>,
    /// result.json, once the run is done.
    pub result: Option<serde_json::Value>,
}

fn load(run: &RunSpec) -> Result<RunData<'_>> {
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
fn run_average(lines: &[serde_json::Value], metric: &str) -> Option<f64> {
    let values: Vec<f64> = lines.iter().filter_map(|l| lookup(l, metric)).collect();
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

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

/// Digits after the point: returns in the thousands need none, fractions need three.
pub(super) fn precision(v: f64) -> usize {
    match v.abs() {
        a if a >= 100.0 => 0,
        a if a > 1.0 => 2,
        _ => 3,
    }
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

/// The head of a table whose rows are environments (and sweep points), then `columns`.
pub(super) fn table_head(spec: &Spec, columns: &[String], numeric: usize) -> String {
    let mut t = String::from("| env |");
    if let Some(sweep) = &spec.sweep {
        let _ = write!(t, " {} |", sweep.key);
    }
    for c in columns {
        let _ = write!(t, " {c} |");
    }
    t.push('\n');
    t.push_str(&"|---".repeat(1 + spec.sweep.is_some() as usize + columns.len() - numeric));
    t.push_str(&"|---:".repeat(numeric));
    t.push_str("|\n");
    t
}

/// The first cells of a table's row: the environment and the sweep point.
pub(super) fn row_head(spec: &Spec, env: &str, sweep: Option<usize>) -> String {
    match sweep {
        Some(i) => format!("| {env} | {} |", spec.sweep_label(i)),
        None => format!("| {env} |"),
    }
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

fn eval_returns(d: &RunData) -> Vec<f64> {
    d.result
        .as_ref()
        .and_then(|r| r["eval"]["returns"].as_array().cloned())
        .unwrap_or_default()
        .iter()
        .filter_map(|v| v.as_f64())
        .collect()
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

    let training_s: f64 = data
        .iter()
        .filter_map(|d| d.lines.last().and_then(|l| lookup(l, "time_s")))
        .sum();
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
        if training_s > 0.0 {
            format!("the runs' training took {training_s:.0} s in all")
        } else {
            "the runs record no training time".to_string()
        },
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
fn replace_section(doc: &Path, name: &str, body: &str) -> Result<()> {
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
