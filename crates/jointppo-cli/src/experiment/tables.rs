//! The Markdown pieces the report's tables share: the head, a row's first cells, and the
//! digits a number is shown with.

use std::fmt::Write as _;

use super::spec::Spec;

/// Digits after the point: returns in the thousands need none, fractions need three.
pub(super) fn precision(v: f64) -> usize {
    match v.abs() {
        a if a >= 100.0 => 0,
        a if a > 1.0 => 2,
        _ => 3,
    }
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
