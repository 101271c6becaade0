//! README.md's speed paragraph quotes the last `scripts/bench-ppo speed` run of
//! docs/benchmarks.md (the block that script rewrites): its date, CPU seconds and ratios. A new
//! run that changes the block without the README, or a README edited by hand, fails here.

use std::fs;
use std::path::Path;

fn read(rel: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel);
    fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The cells of the benchmark table's row whose first cell is `name`.
fn row<'a>(block: &'a str, name: &str) -> Vec<&'a str> {
    block
        .lines()
        .filter_map(|line| line.trim().strip_prefix('|')?.strip_suffix('|'))
        .map(|inner| inner.split('|').map(str::trim).collect::<Vec<_>>())
        .find(|cells| cells[0] == name)
        .unwrap_or_else(|| panic!("docs/benchmarks.md's speed table has no `{name}` row"))
}

fn number(cell: &str) -> f64 {
    cell.parse()
        .unwrap_or_else(|_| panic!("`{cell}` is not a number"))
}

#[test]
fn readme_speed_paragraph_quotes_the_last_benchmark_run() {
    let benchmarks = read("docs/benchmarks.md");
    let start = benchmarks
        .find("<!-- mujoco-ppo:begin -->")
        .expect("docs/benchmarks.md has the mujoco-ppo block");
    let end = benchmarks[start..]
        .find("<!-- mujoco-ppo:end -->")
        .expect("the mujoco-ppo block ends")
        + start;
    let block = &benchmarks[start..end];
    let date_at = block
        .find("--seed 1` (")
        .expect("the block names its command and date")
        + 11;
    let date = &block[date_at..date_at + 10];

    // Columns: name, CPU s, wall s, CPU / ours, wall / ours, CPU / raw physics, return, RSS.
    let raw = row(block, "raw physics");
    let ours = row(block, "jointppo");
    let sb3 = row(block, "Stable-Baselines3");
    let cleanrl = row(block, "CleanRL");
    let quoted = [
        date.to_string(),
        format!("took {} s of CPU", ours[1]),
        format!("{} times", ours[5]),
        format!("the {} s of the raw physics", raw[1]),
        format!(
            "{:.1} and {:.1} times less CPU",
            number(sb3[3]),
            number(cleanrl[3])
        ),
        format!("({:.0} s)", number(sb3[1])),
        format!("({:.0} s)", number(cleanrl[1])),
    ];
    let readme = read("README.md").replace('\n', " ");
    for text in quoted {
        assert!(
            readme.contains(&text),
            "README.md's speed paragraph does not say `{text}`, which the last run in \
             docs/benchmarks.md gives"
        );
    }
}
