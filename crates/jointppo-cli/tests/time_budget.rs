//! `train --minutes`: a wall-clock budget ends serial and asynchronous runs on time with their
//! files, the learning rate annealed to about 0 by then; a resumed run counts the time its
//! earlier sessions spent; a budget that is not a positive number of minutes is refused.

mod common;

use std::path::Path;
use std::time::Instant;

use common::{jointppo, metric_lines, text, tmp, train_small};

/// `train` on the smoke config with more steps than 3 seconds allow, for `--minutes 0.05`.
fn train_for(out: &Path, minutes: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["--set", "total_timesteps=1000000000", "--minutes", minutes];
    args.extend(extra);
    train_small(out, &args)
}

#[test]
fn a_time_budget_ends_serial_and_async_runs_on_time_with_their_files() {
    for (name, extra) in [("serial", &[][..]), ("async", &["--async"][..])] {
        let dir = tmp(&format!("minutes-{name}"));
        let started = Instant::now();
        let out = train_for(&dir, "0.05", extra);
        let took = started.elapsed().as_secs_f64();
        assert!(out.status.success(), "{name}: {}", text(&out));
        assert!(took < 60.0, "{name}: a 3 s budget took {took:.1} s");
        for file in [
            "final.safetensors",
            "checkpoint.safetensors",
            "metrics.jsonl",
        ] {
            assert!(dir.join(file).exists(), "{name}: no {file}");
        }
        let lines = metric_lines(&dir);
        let (first, last) = (&lines[0], lines.last().unwrap());
        let time = last["time_s"].as_f64().unwrap();
        assert!(time >= 3.0, "{name}: stopped after {time} s");
        assert!(last["global_step"].as_u64().unwrap() < 1_000_000_000);
        // The anneal follows the time: the last update's rate is near 0, not near the first's.
        let (lr0, lr) = (first["lr"].as_f64().unwrap(), last["lr"].as_f64().unwrap());
        assert!(
            lr < 0.2 * lr0,
            "{name}: the last update's lr is {lr} (first {lr0})"
        );
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn a_resumed_run_counts_the_time_already_spent() {
    let dir = tmp("minutes-resume");
    let first = train_for(&dir, "0.05", &["--stop-after-updates", "2"]);
    assert!(first.status.success(), "{}", text(&first));
    let spent = metric_lines(&dir)[1]["time_s"].as_f64().unwrap();
    let resume = |dir: &Path| jointppo(&["train", "--quiet", "--resume", dir.to_str().unwrap()]);
    let resumed = resume(&dir);
    assert!(resumed.status.success(), "{}", text(&resumed));
    let lines = metric_lines(&dir);
    let after = lines[2]["time_s"].as_f64().unwrap();
    assert!(
        after > spent,
        "the clock started again: {after} after {spent}"
    );
    let total = lines.last().unwrap()["time_s"].as_f64().unwrap();
    assert!((3.0..20.0).contains(&total), "{total} s in all");
    // Its time spent, the run has nothing left to do.
    let again = resume(&dir);
    assert!(again.status.success(), "{}", text(&again));
    assert_eq!(metric_lines(&dir).len(), lines.len());
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_budget_that_is_not_a_positive_number_of_minutes_is_refused() {
    let dir = tmp("minutes-bad");
    for extra in [&[][..], &["--async"][..]] {
        for minutes in ["0", "-1", "nan", "NaN", "inf"] {
            let out = train_for(&dir, minutes, extra);
            assert!(!out.status.success(), "--minutes {minutes} {extra:?} ran");
            assert!(
                text(&out).contains("minutes") && text(&out).contains("positive number of minutes"),
                "--minutes {minutes} {extra:?}: {}",
                text(&out)
            );
            assert!(
                !dir.exists(),
                "--minutes {minutes}: a run directory was made"
            );
        }
    }
    let set = train_for(&dir, "1", &["--set", "minutes=-2"]);
    assert!(
        text(&set).contains("positive number of minutes"),
        "{}",
        text(&set)
    );
    let word = train_for(&dir, "soon", &[]);
    assert!(!word.status.success());
    assert!(text(&word).contains("--minutes"), "{}", text(&word));
}
