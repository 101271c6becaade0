//! `jointppo experiment` end to end on a tiny spec: runs, evaluation, table, figure and the
//! doc section; a second invocation skips finished runs; an interrupted invocation resumes its
//! run from the checkpoint; a changed spec and bad specs are refused with clear errors.

mod common;

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use common::text;

fn experiment(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_jointppo"))
        .arg("experiment")
        .args(args)
        .output()
        .expect("the binary runs")
}

/// `jointppo experiment --spec SPEC --out OUT`.
fn experiment_into(spec: &Path, out: &Path) -> Output {
    experiment(&[
        "--spec",
        spec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("jointppo-exp-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A spec over coupled-reach (the smoke config), seed 1, with `extra` TOML appended.
fn write_spec(dir: &Path, steps: u64, extra: &str) -> PathBuf {
    write_spec_on(dir, "[\"coupled-reach\"]", "[1]", steps, extra)
}

/// A spec over `envs` and `seeds` (TOML arrays) from the smoke config without its `dim` (4,
/// coupled-reach's default, and an option code-lock does not take), with `extra` appended.
fn write_spec_on(dir: &Path, envs: &str, seeds: &str, steps: u64, extra: &str) -> PathBuf {
    let smoke = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/smoke.toml");
    let base = dir.join("base.toml");
    let config = std::fs::read_to_string(smoke).unwrap();
    let config: Vec<&str> = config.lines().filter(|l| !l.starts_with("dim =")).collect();
    std::fs::write(&base, config.join("\n")).unwrap();
    let spec = dir.join("spec.toml");
    std::fs::write(
        &spec,
        format!(
            "name = \"tiny\"\ntitle = \"Tiny\"\nbase = {:?}\nenvs = {envs}\n\
             seeds = {seeds}\nsteps = {steps}\n{extra}",
            base.display().to_string()
        ),
    )
    .unwrap();
    spec
}

fn updates(run: &Path) -> Vec<u64> {
    std::fs::read_to_string(run.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["update"]
                .as_u64()
                .unwrap()
        })
        .collect()
}

#[test]
fn a_tiny_spec_runs_reports_and_skips_what_is_done() {
    let dir = tmp("tiny");
    let spec = write_spec_on(
        &dir,
        "[\"coupled-reach\", \"code-lock\"]",
        "[1, 2]",
        3072,
        "losses = [\"compound\", \"mix-ratio\"]\n[eval]\nepisodes = 5\n[report]\naveraged = [\"unclipped_by_kind.compound.sample_frac\"]\n\
         [[report.claim]]\ntext = \"mix-ratio beats compound on code-lock\"\nenv = \"code-lock\"\nbetter = \"mix-ratio\"\nthan = \"compound\"\n\
         [figure]\nseed_lines = true\n",
    );
    let (out, doc) = (dir.join("out"), dir.join("doc.md"));
    std::fs::write(&doc, "# Experiments\n\nKept as it is.\n").unwrap();
    let args = [
        "--spec",
        spec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--doc",
        doc.to_str().unwrap(),
    ];
    let first = experiment(&args);
    assert!(first.status.success(), "{}", text(&first));
    for loss in ["compound", "mix-ratio"] {
        let run = out.join("coupled-reach").join(loss).join("seed-1");
        let result: serde_json::Value =
            serde_json::from_slice(&std::fs::read(run.join("result.json")).unwrap()).unwrap();
        assert_eq!(result["loss"], loss);
        assert_eq!(result["eval"]["returns"].as_array().unwrap().len(), 5);
        assert!(result["eval"]["mean"].as_f64().unwrap().is_finite());
        assert_eq!(updates(&run), vec![1, 2, 3]);
    }
    let report = std::fs::read_to_string(out.join("tiny.md")).unwrap();
    for expected in [
        "| env | compound | mix-ratio |",
        "unclipped_by_kind.compound.sample_frac",
        "mean [95% percentile-bootstrap interval of the mean] over seeds, and n the seeds",
        // The pairwise tests against the compound loss.
        "| env | loss | finding | Δ mean | n | Mann-Whitney p | Welch p |",
        // The aggregate over the two tasks.
        "normalised per task from its worst run in this experiment (0) to its best (1)",
        "| loss | IQM [95% interval] | mean | runs | tasks |",
        "a thin line per seed",
        "![Tiny](tiny.png)",
        "![Tiny](tiny-profile.png)",
        "performance profiles",
    ] {
        assert!(report.contains(expected), "no {expected:?} in\n{report}");
    }
    // A cell: the mean, its bootstrap interval, the seeds.
    let row = report
        .lines()
        .find(|l| l.starts_with("| coupled-reach |"))
        .unwrap();
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    for cell in &cells[2..4] {
        let (mean, rest) = cell.split_once(" [").expect(row);
        let (interval, seeds) = rest.split_once("] ").expect(row);
        let (lo, hi) = interval.split_once(", ").expect(row);
        let [mean, lo, hi] = [mean, lo, hi].map(|v| v.parse::<f64>().expect(row));
        assert!(lo <= mean && mean <= hi, "{row}");
        assert_eq!(seeds, "n=2", "{row}");
    }
    let pairwise = report
        .lines()
        .find(|l| l.starts_with("| code-lock | mix-ratio |"))
        .unwrap();
    let cells: Vec<&str> = pairwise.split('|').map(str::trim).collect();
    assert_eq!(cells[5], "2 vs 2", "{pairwise}");
    // Two seeds a side: the exact Mann-Whitney p is a multiple of 1/6 (C(4, 2) orderings).
    let p: f64 = cells[6].parse().expect(pairwise);
    assert!(
        [1.0 / 3.0, 2.0 / 3.0, 1.0]
            .iter()
            .any(|q| (p - q).abs() < 1e-3),
        "{pairwise}"
    );
    // The claim: two seeds a side cannot show it (an exact p is at least 1/3).
    let claim = report
        .lines()
        .find(|l| l.starts_with("| mix-ratio beats compound on code-lock | mix-ratio "))
        .unwrap_or_else(|| panic!("no claim row in\n{report}"));
    let cells: Vec<&str> = claim.split('|').map(str::trim).collect();
    assert_eq!(cells[4], "2 vs 2", "{claim}");
    assert_eq!(cells[6], "not shown", "{claim}");
    let aggregate = report
        .lines()
        .find(|l| l.starts_with("| compound | "))
        .unwrap();
    assert!(aggregate.ends_with("| 4 | 2 |"), "{aggregate}");
    for png in ["tiny.png", "tiny-profile.png"] {
        assert_eq!(
            &std::fs::read(out.join(png)).unwrap()[..4],
            b"\x89PNG",
            "{png}"
        );
        assert!(dir.join("experiments").join(png).exists(), "{png}");
    }
    let doc_text = std::fs::read_to_string(&doc).unwrap();
    assert!(
        doc_text.starts_with("# Experiments\n\nKept as it is.\n"),
        "{doc_text}"
    );
    assert!(doc_text.contains("<!-- experiment:tiny:begin -->"));
    assert!(doc_text.contains("](experiments/tiny.png)"));
    assert!(doc_text.contains("](experiments/tiny-profile.png)"));

    let result = out.join("coupled-reach/compound/seed-1/result.json");
    let before = std::fs::metadata(&result).unwrap().modified().unwrap();
    let second = experiment(&args);
    assert!(second.status.success(), "{}", text(&second));
    assert!(
        text(&second).contains("8 done, 0 to go"),
        "{}",
        text(&second)
    );
    assert_eq!(
        std::fs::metadata(&result).unwrap().modified().unwrap(),
        before
    );
    // The section is replaced, not added again.
    let again = std::fs::read_to_string(&doc).unwrap();
    assert_eq!(again.matches("<!-- experiment:tiny:begin -->").count(), 1);

    // The claims of experiments in one table, from the runs kept under their names: the
    // same row as the experiment's own table, led by the experiment's name.
    let kept = dir.join("kept");
    std::fs::create_dir_all(&kept).unwrap();
    std::os::unix::fs::symlink(&out, kept.join("tiny")).unwrap();
    let summary = Command::new(env!("CARGO_BIN_EXE_jointppo"))
        .args(["claims", "--spec", spec.to_str().unwrap(), "--runs"])
        .args([kept.to_str().unwrap(), "--doc", doc.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(summary.status.success(), "{}", text(&summary));
    let printed = String::from_utf8(summary.stdout).unwrap();
    assert!(printed.contains(&format!("| `tiny` {claim}")), "{printed}");
    assert!(
        printed.contains("| experiment | claim | our result |"),
        "{printed}"
    );
    let with_claims = std::fs::read_to_string(&doc).unwrap();
    let section = with_claims
        .split("<!-- experiment:claims:begin -->\n")
        .nth(1)
        .and_then(|rest| rest.split("<!-- experiment:claims:end -->").next())
        .unwrap_or_else(|| panic!("no claims section in\n{with_claims}"));
    assert_eq!(section, printed);
    assert!(with_claims.contains("<!-- experiment:tiny:begin -->"));
    // A spec that is not there is named.
    let missing = Command::new(env!("CARGO_BIN_EXE_jointppo"))
        .args(["claims", "--spec", "no/such/spec.toml"])
        .output()
        .unwrap();
    assert!(!missing.status.success());
    assert!(
        text(&missing).contains("no/such/spec.toml"),
        "{}",
        text(&missing)
    );

    // The same directory with other options is refused, and nothing in it is touched.
    std::fs::remove_file(&result).unwrap();
    let changed = write_spec(
        &dir,
        4096,
        "losses = [\"compound\", \"mix-ratio\"]\n[eval]\nepisodes = 5\n",
    );
    let refused = experiment_into(&changed, &out);
    assert!(!refused.status.success());
    assert!(
        text(&refused).contains("made with other options"),
        "{}",
        text(&refused)
    );
    assert_eq!(
        updates(&out.join("coupled-reach/compound/seed-1")),
        vec![1, 2, 3]
    );
}

#[test]
fn an_interrupted_experiment_resumes_its_run() {
    let dir = tmp("resume");
    // 40 updates of 1024 steps; the runner checkpoints every 10.
    let spec = write_spec(
        &dir,
        40960,
        "losses = [\"sub-action\"]\n[eval]\nepisodes = 2\n",
    );
    let out = dir.join("out");
    let run = out.join("coupled-reach/sub-action/seed-1");
    let mut child = Command::new(env!("CARGO_BIN_EXE_jointppo"))
        .args([
            "experiment",
            "--spec",
            spec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .process_group(0)
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(120);
    while !run.join("checkpoint.safetensors").exists() {
        assert!(Instant::now() < deadline, "no checkpoint appeared");
        std::thread::sleep(Duration::from_millis(20));
    }
    // Kill the runner and its training process together, as a Ctrl-C or a lost machine would.
    let group = format!("-{}", child.id());
    Command::new("kill")
        .args(["-KILL", "--", &group])
        .status()
        .unwrap();
    let _ = child.wait();
    assert!(
        !run.join("result.json").exists(),
        "the run finished before it was killed"
    );
    let done_before = updates(&run).len();
    assert!(done_before < 40, "the run finished before it was killed");
    // Its first line carries wall times: a run started over would not reproduce it.
    let first_line = |run: &Path| {
        let text = std::fs::read_to_string(run.join("metrics.jsonl")).unwrap();
        text.lines().next().unwrap().to_string()
    };
    let first_before = first_line(&run);

    // Kept in the repository and brought back, as a grid goes on in the next session: the
    // unfinished run whole but for its periodic checkpoints.
    let archive = |args: &[&str]| {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/archive-experiment");
        let out = Command::new(script)
            .args(args)
            .env("EXPERIMENT_RUNS", &dir)
            .env("EXPERIMENT_KEPT", dir.join("kept"))
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", text(&out));
        text(&out)
    };
    assert!(archive(&["out"]).contains("kept 0 finished and 1 unfinished runs"));
    let kept = dir.join("kept/out/coupled-reach/sub-action/seed-1");
    assert!(kept.join("checkpoint.safetensors").exists());
    assert!(!kept.join("checkpoint-00010.safetensors").exists());
    std::fs::remove_dir_all(&out).unwrap();
    assert!(archive(&["--restore", "out"]).contains("restored 0 finished and 1 unfinished runs"));

    let resumed = experiment_into(&spec, &out);
    assert!(resumed.status.success(), "{}", text(&resumed));
    assert_eq!(
        updates(&run),
        (1..=40).collect::<Vec<u64>>(),
        "resumed without repeating or losing updates"
    );
    assert!(run.join("result.json").exists());
    assert_eq!(
        first_line(&run),
        first_before,
        "the run was started over, not resumed"
    );
    let log = std::fs::read_to_string(run.join("log.txt")).unwrap();
    assert!(log.matches("trained 40960 steps").count() == 1, "{log}");
    // Finished, it is kept as a finished run: its checkpoint goes.
    assert!(archive(&["out"]).contains("kept 1 finished and 0 unfinished runs"));
    assert!(kept.join("result.json").exists());
    assert!(!kept.join("checkpoint.safetensors").exists());
}

#[test]
fn a_sweep_is_drawn_over_training_when_asked() {
    let dir = tmp("curves");
    let spec = write_spec(
        &dir,
        2048,
        "losses = [\"mix-ratio\"]\n[eval]\nepisodes = 0\n[sweep]\nkey = \"loss.clip_coef\"\nvalues = [0.1, 0.3]\n[report]\nfigure = \"curves\"\nfinal_episodes = 0\nnormalise = { \"coupled-reach\" = [0, 16] }\n",
    );
    let out = dir.join("out");
    let run = experiment_into(&spec, &out);
    assert!(run.status.success(), "{}", text(&run));
    let report = std::fs::read_to_string(out.join("tiny.md")).unwrap();
    assert!(
        report.contains("a line per loss and value of `loss.clip_coef`"),
        "{report}"
    );
    for label in ["0.1", "0.3"] {
        assert!(
            report
                .lines()
                .any(|l| l.starts_with(&format!("| coupled-reach | {label} |"))),
            "{report}"
        );
        // A line of the aggregate per sweep point, on the spec's scale.
        assert!(
            report
                .lines()
                .any(|l| l.starts_with(&format!("| loss.clip_coef = {label} | "))),
            "{report}"
        );
    }
    assert!(
        report.contains("normalised per task by `report.normalise`"),
        "{report}"
    );
    // One task, one loss: no pairwise table and no profile.
    assert!(!report.contains("Mann-Whitney"), "{report}");
    assert!(!out.join("tiny-profile.png").exists());
    assert_eq!(
        &std::fs::read(out.join("tiny.png")).unwrap()[..4],
        b"\x89PNG"
    );
}

#[test]
fn bad_specs_are_refused_with_the_key_named() {
    let dir = tmp("bad");
    let cases = [
        ("losses = [\"compound\"]\nepochs = 3\n", "unknown field `epochs`"),
        ("losses = [\"compund\"]\n", "losses"),
        ("losses = []\n", "`losses` lists nothing"),
        ("losses = [\"compound\"]\n[sweep]\nkey = \"loss.clip_coef\"\nvalues = [0.1, 0.2]\nlabels = [\"a\"]\n", "`sweep.labels` has 1 names for 2 values"),
        ("losses = [\"compound\"]\n[env_set]\nAnt-v4 = [\"env.use_contact_forces=true\"]\n", "`env_set.Ant-v4`"),
        ("losses = [\"compound\"]\n[report]\nfigure = \"final\"\n", "add a `[sweep]`"),
        ("losses = [\"compound\"]\n[report]\nfigure = \"bars\"\n", "unknown variant `bars`"),
        ("losses = [\"compound\"]\n[report]\nnormalise = { Ant-v4 = [0, 1] }\n", "`report.normalise.Ant-v4`: Ant-v4 is not one of `envs`"),
        ("losses = [\"compound\"]\n[report]\nnormalise = { coupled-reach = [5, 1] }\n", "[5, 1] is not a range"),
        ("losses = [\"compound\"]\n[figure]\nseed_line = true\n", "unknown field `seed_line`"),
        ("losses = [\"compound\", \"mix-ratio\"]\n[[report.claim]]\ntext = \"t\"\nenv = \"Ant-v4\"\nbetter = \"mix-ratio\"\nthan = \"compound\"\n", "`report.claim[0].env`: Ant-v4 is not one of `envs`"),
        ("losses = [\"compound\"]\n[[report.claim]]\ntext = \"t\"\nenv = \"coupled-reach\"\nbetter = \"mix-ratio\"\nthan = \"compound\"\n", "`report.claim[0].better`: mix-ratio is not one of `losses`"),
        ("losses = [\"compound\", \"mix-ratio\"]\n[sweep]\nkey = \"loss.clip_coef\"\nvalues = [0.1, 0.2]\n[[report.claim]]\ntext = \"t\"\nenv = \"coupled-reach\"\nbetter = \"mix-ratio\"\nthan = \"compound\"\nat = \"0.3\"\n", "`report.claim[0].at`: \"0.3\" is not the label of a sweep point"),
    ];
    for (extra, expected) in cases {
        let spec = write_spec(&dir, 1024, extra);
        let out = experiment_into(&spec, &dir.join("out"));
        assert!(!out.status.success(), "{extra}");
        let t = text(&out);
        assert!(t.contains(expected), "{extra}: {t}");
        assert!(!t.contains("panicked"), "{t}");
    }
    // A run that fails says why, the child's own message and its cause.
    let spec = write_spec(
        &dir,
        1024,
        "losses = [\"compound\"]\nset = [\"loss.clip_coef=-1\"]\n",
    );
    let failed = experiment_into(&spec, &dir.join("failing"));
    assert!(!failed.status.success());
    assert!(
        text(&failed).contains("`loss.clip_coef`: -1 is not a finite number > 0"),
        "{}",
        text(&failed)
    );
    let missing = experiment(&["--spec", dir.join("nope.toml").to_str().unwrap()]);
    assert!(
        text(&missing).contains("cannot read experiment spec"),
        "{}",
        text(&missing)
    );
}

#[test]
fn two_runners_on_one_spec_share_the_runs() {
    let dir = tmp("shared");
    let spec = write_spec(
        &dir,
        8192,
        "losses = [\"compound\", \"sub-action\", \"mix-ratio\", \"mix-loss\"]\nparallel = 1\n[eval]\nepisodes = 2\n",
    );
    let out = dir.join("out");
    let start = || {
        Command::new(env!("CARGO_BIN_EXE_jointppo"))
            .args([
                "experiment",
                "--spec",
                spec.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .output()
    };
    let (a, b) = std::thread::scope(|s| {
        let a = s.spawn(start);
        let b = s.spawn(start);
        (a.join().unwrap().unwrap(), b.join().unwrap().unwrap())
    });
    assert!(a.status.success(), "{}", text(&a));
    assert!(b.status.success(), "{}", text(&b));
    for loss in ["compound", "sub-action", "mix-ratio", "mix-loss"] {
        let run = out.join("coupled-reach").join(loss).join("seed-1");
        assert!(run.join("result.json").exists(), "{loss}");
        let log = std::fs::read_to_string(run.join("log.txt")).unwrap();
        assert_eq!(
            log.matches("trained 8192 steps").count(),
            1,
            "{loss} trained twice:\n{log}"
        );
        assert_eq!(updates(&run), (1..=8).collect::<Vec<u64>>(), "{loss}");
    }
}
