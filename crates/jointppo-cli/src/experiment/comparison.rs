//! The pairwise table behind the paper's claims (sub-action, mix-ratio and mix-loss beat the
//! compound loss): on every task, each loss against the compound one (or the spec's first loss
//! without it), the difference of their mean final scores and the two-sided p values of
//! Mann-Whitney U and Welch's t over seeds.

use std::fmt::Write as _;

use jointppo::LossKind;

use super::runs::{rows, scores, RunData};
use super::significance::{mann_whitney, welch};
use super::spec::Spec;
use super::stats::mean;
use super::tables::{precision, row_head, table_head};

/// Below this Mann-Whitney p value a row says which loss scored higher.
const LEVEL: f64 = 0.05;

fn p_text(p: f64) -> String {
    if p < 0.001 {
        "<0.001".into()
    } else {
        format!("{p:.3}")
    }
}

/// The table with its caption; `None` for a spec of one loss.
pub fn table(spec: &Spec, data: &[RunData]) -> Option<String> {
    if spec.losses.len() < 2 {
        return None;
    }
    let baseline = if spec.losses.contains(&LossKind::Compound) {
        LossKind::Compound
    } else {
        spec.losses[0]
    };
    let base = baseline.name();
    let mut t = format!(
        "Each loss against {base} on each task: the difference of mean final scores (loss minus \
         {base}), n the seeds of each, two-sided p values of Mann-Whitney U (exact without ties \
         up to 10 seeds a side; ≈ marks the normal approximation with tie correction) and \
         Welch's t, and the finding at p < {LEVEL} (Mann-Whitney). The p values are not corrected \
         for the table's many comparisons; with 3 and 3 seeds an exact p cannot fall below 0.1, \
         with 5 and 5 not below 0.008:\n\n"
    );
    let columns = [
        "loss",
        "finding",
        "Δ mean",
        "n",
        "Mann-Whitney p",
        "Welch p",
    ];
    t.push_str(&table_head(spec, &columns.map(String::from), 4));
    for (env, sweep) in rows(spec) {
        let ours = scores(spec, data, &env, sweep, baseline);
        for &loss in spec.losses.iter().filter(|&&l| l != baseline) {
            let theirs = scores(spec, data, &env, sweep, loss);
            let _ = write!(t, "{} {} |", row_head(spec, &env, sweep), loss.name());
            let Some(u) = mann_whitney(&theirs, &ours) else {
                let _ = writeln!(
                    t,
                    " no runs | – | {} vs {} | – | – |",
                    theirs.len(),
                    ours.len()
                );
                continue;
            };
            let diff = mean(&theirs) - mean(&ours);
            let finding = match (u.p < LEVEL, diff > 0.0) {
                (false, _) => "not shown",
                (true, true) => "higher",
                (true, false) => "lower",
            };
            let _ = writeln!(
                t,
                " {finding} | {diff:+.prec$} | {} vs {} | {}{} | {} |",
                theirs.len(),
                ours.len(),
                if u.exact { "" } else { "≈" },
                p_text(u.p),
                welch(&theirs, &ours).map_or("–".into(), p_text),
                prec = precision(mean(&ours)),
            );
        }
    }
    Some(t)
}
