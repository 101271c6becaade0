//! The claims table: each claim of the spec (`[[report.claim]]`: one loss scores higher than
//! another on one task, at one sweep point where there is a sweep) in one row, with our two
//! means, the difference with its bootstrap interval, the seeds, the Mann-Whitney p and a
//! verdict.

use std::fmt::Write as _;

use super::comparison::{compare, mann_whitney_text, Finding, LEVEL};
use super::runs::{scores, RunData};
use super::spec::{Claim, Spec};
use super::stats::{interval, mean};
use super::tables::precision;

/// What the runs say of a claim.
fn verdict(finding: Finding) -> &'static str {
    match finding {
        Finding::Higher => "holds",
        Finding::Lower => "reversed",
        Finding::NotShown => "not shown",
    }
}

/// The 95% bootstrap interval of `mean(better) - mean(than)`, each side's seeds resampled on
/// their own.
fn difference_interval(better: &[f64], than: &[f64]) -> Option<(f64, f64)> {
    let n = better.len();
    interval(&[better, than], &|s| mean(&s[..n]) - mean(&s[n..]))
}

/// One row of the table for `claim`, from the final scores of its two losses.
fn row(claim: &Claim, better: &[f64], than: &[f64]) -> String {
    let (b, t) = (claim.better.name(), claim.than.name());
    let n = format!("{} vs {}", better.len(), than.len());
    let Some(c) = compare(better, than) else {
        return format!("| {} | – | – | {n} | – | no runs |\n", claim.text);
    };
    let prec = precision(mean(than));
    let mut diff = format!("{:+.prec$}", c.diff);
    if let Some((lo, hi)) = difference_interval(better, than) {
        let _ = write!(diff, " [{lo:+.prec$}, {hi:+.prec$}]");
    }
    format!(
        "| {} | {b} {:.prec$}, {t} {:.prec$} | {diff} | {n} | {} | {} |\n",
        claim.text,
        mean(better),
        mean(than),
        mann_whitney_text(&c),
        verdict(c.finding),
    )
}

/// What the columns say, and the verdicts, for the captions.
fn columns_explained() -> String {
    format!(
        "per claim our mean final scores of the two losses, the difference (the claimed better \
         minus the other) with its 95% bootstrap interval (each loss's seeds resampled on their \
         own), n the seeds of each, the two-sided Mann-Whitney p, and the verdict: holds where \
         the claimed loss scored higher at p < {LEVEL}, reversed where it scored lower at p < \
         {LEVEL}, not shown otherwise"
    )
}

const HEAD: &str =
    "| claim | our result | Δ mean [95% interval] | n | Mann-Whitney p | verdict |\n";
const RULE: &str = "|---:|---:|---:|---|\n";

/// Each claim's row of `spec` on its runs `data`.
fn rows(spec: &Spec, data: &[RunData]) -> Vec<String> {
    spec.report
        .claim
        .iter()
        .map(|claim| {
            let point = spec.claim_point(claim);
            let better = scores(spec, data, &claim.env, point, claim.better);
            let than = scores(spec, data, &claim.env, point, claim.than);
            row(claim, &better, &than)
        })
        .collect()
}

/// The table with its caption; `None` for a spec without claims.
pub fn table(spec: &Spec, data: &[RunData]) -> Option<String> {
    if spec.report.claim.is_empty() {
        return None;
    }
    let mut t = format!(
        "The claims checked: {}:\n\n{HEAD}|---|---{RULE}",
        columns_explained()
    );
    t.extend(rows(spec, data));
    Some(t)
}

/// The claims of several experiments in one table, each row led by its experiment's name
/// (its section below), with the caption.
pub fn summary(experiments: &[(&Spec, Vec<RunData>)]) -> String {
    let mut t = format!(
        "Each claim of the paper that an experiment below checks, in one row: its experiment, \
         then {}:\n\n| experiment {HEAD}|---|---|---{RULE}",
        columns_explained()
    );
    for (spec, data) in experiments {
        for row in rows(spec, data) {
            t.push_str(&format!("| `{}` {row}", spec.name));
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use jointppo::LossKind;

    fn claim() -> Claim {
        Claim {
            text: "mix-ratio beats compound on Ant".into(),
            env: "Ant-v4".into(),
            better: LossKind::MixRatio,
            than: LossKind::Compound,
            at: None,
        }
    }

    fn cells(row: &str) -> Vec<String> {
        row.trim_end()
            .trim_matches('|')
            .split('|')
            .map(|c| c.trim().to_string())
            .collect()
    }

    #[test]
    fn five_seeds_apart_hold_and_the_reverse_is_reversed() {
        let (high, low) = ([10.0, 11.0, 12.0, 13.0, 14.0], [1.0, 2.0, 3.0, 4.0, 5.0]);
        let holds = cells(&row(&claim(), &high, &low));
        assert_eq!(holds[0], "mix-ratio beats compound on Ant");
        assert_eq!(holds[1], "mix-ratio 12.00, compound 3.00");
        // Exact Mann-Whitney with 5 and 5 and no overlap: 2 / C(10, 5) = 2 / 252.
        assert_eq!(holds[4], format!("{:.3}", 2.0 / 252.0));
        assert_eq!(holds[5], "holds");
        // The difference is 9; resampling each side's five seeds keeps it within [7, 11]
        // (the extremes: all 10s against all 5s give 5, all 14s against all 1s give 13).
        let diff = &holds[2];
        assert!(diff.starts_with("+9.00 ["), "{diff}");
        let (lo, hi) = diff["+9.00 [".len()..diff.len() - 1]
            .split_once(", ")
            .unwrap();
        let (lo, hi): (f64, f64) = (lo.parse().unwrap(), hi.parse().unwrap());
        assert!(
            (5.0..9.0).contains(&lo) && (9.0..=13.0).contains(&hi),
            "{diff}"
        );
        assert_eq!(holds[3], "5 vs 5");
        assert_eq!(cells(&row(&claim(), &low, &high))[5], "reversed");
    }

    #[test]
    fn three_seeds_cannot_show_a_claim_and_none_is_no_runs() {
        // With 3 and 3 seeds the exact p is at least 0.1: never below the level.
        let r = cells(&row(&claim(), &[10.0, 11.0, 12.0], &[1.0, 2.0, 3.0]));
        assert_eq!(r[4], "0.100");
        assert_eq!(r[5], "not shown");
        let none = cells(&row(&claim(), &[], &[1.0]));
        assert_eq!(none[5], "no runs");
        assert_eq!(none[3], "0 vs 1");
    }

    #[test]
    fn a_claim_in_a_sweep_is_about_the_point_of_its_label() {
        let spec: Spec = toml::from_str(
            "name = \"x\"\nenvs = [\"Ant-v4\"]\nlosses = [\"compound\", \"mix-ratio\"]\n\
             seeds = [1]\nsteps = 1\n[sweep]\nkey = \"loss.clip_coef\"\nvalues = [0.2, 2.0]\n\
             labels = [\"0.2\", \"2 (large)\"]\n",
        )
        .unwrap();
        let at = |label: &str| Claim {
            at: Some(label.into()),
            ..claim()
        };
        assert_eq!(spec.claim_point(&at("2 (large)")), Some(1));
        assert_eq!(spec.claim_point(&at("0.2")), Some(0));
        assert_eq!(spec.claim_point(&at("3")), None);
    }

    #[test]
    fn the_difference_interval_resamples_each_side_on_its_own() {
        // One side constant: the interval is the other side's mean interval, shifted.
        let (lo, hi) = difference_interval(&[5.0, 5.0], &[1.0, 3.0]).unwrap();
        assert!(
            (lo - 2.0).abs() < 1e-12 && (hi - 4.0).abs() < 1e-12,
            "{lo} {hi}"
        );
    }
}
