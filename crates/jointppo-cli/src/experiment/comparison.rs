//! The pairwise table behind the paper's claims (sub-action, mix-ratio and mix-loss beat the
//! compound loss): on every task, each loss against the compound one (or the spec's first loss
//! without it), the difference of their mean final scores and the two-sided p values of
//! Mann-Whitney U and Welch's t over seeds.

use std::fmt::Write as _;

use jointppo::LossKind;

use super::runs::{rows, scores, RunData};
use super::significance::{mann_whitney, welch, MannWhitney};
use super::spec::Spec;
use super::stats::mean;
use super::tables::{precision, row_head, table_head};

/// Below this Mann-Whitney p value a row says which loss scored higher.
pub(super) const LEVEL: f64 = 0.05;

/// A p value as the tables print it.
pub(super) fn p_text(p: f64) -> String {
    if p < 0.001 {
        "<0.001".into()
    } else {
        format!("{p:.3}")
    }
}

/// Which of two sets of final scores is higher, as far as their seeds tell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Finding {
    Higher,
    Lower,
    NotShown,
}

/// One loss's scores against another's.
pub(super) struct Comparison {
    /// Mean of the first minus mean of the second.
    pub diff: f64,
    pub mann_whitney: MannWhitney,
    pub welch: Option<f64>,
    /// Higher or lower at Mann-Whitney p < [`LEVEL`], else not shown.
    pub finding: Finding,
}

/// `theirs` against `ours`; `None` without a run on either side.
pub(super) fn compare(theirs: &[f64], ours: &[f64]) -> Option<Comparison> {
    let u = mann_whitney(theirs, ours)?;
    let diff = mean(theirs) - mean(ours);
    let finding = match (u.p < LEVEL, diff > 0.0) {
        (false, _) => Finding::NotShown,
        (true, true) => Finding::Higher,
        (true, false) => Finding::Lower,
    };
    Some(Comparison {
        diff,
        mann_whitney: u,
        welch: welch(theirs, ours),
        finding,
    })
}

/// The Mann-Whitney p of a comparison, `≈` where it is the normal approximation.
pub(super) fn mann_whitney_text(c: &Comparison) -> String {
    let approx = if c.mann_whitney.exact { "" } else { "≈" };
    format!("{approx}{}", p_text(c.mann_whitney.p))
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
            let Some(c) = compare(&theirs, &ours) else {
                let _ = writeln!(
                    t,
                    " no runs | – | {} vs {} | – | – |",
                    theirs.len(),
                    ours.len()
                );
                continue;
            };
            let finding = match c.finding {
                Finding::NotShown => "not shown",
                Finding::Higher => "higher",
                Finding::Lower => "lower",
            };
            let _ = writeln!(
                t,
                " {finding} | {:+.prec$} | {} vs {} | {} | {} |",
                c.diff,
                theirs.len(),
                ours.len(),
                mann_whitney_text(&c),
                c.welch.map_or("–".into(), p_text),
                prec = precision(mean(&ours)),
            );
        }
    }
    Some(t)
}
