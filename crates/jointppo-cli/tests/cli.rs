//! The `jointppo` binary end to end: train, stop and resume to the same result, evaluate, and
//! clear errors for bad input.

mod common;

use common::{configs, jointppo, metric_lines, text, tmp, train_small as train};

#[test]
fn train_writes_metrics_and_checkpoints() {
    let dir = tmp("train");
    let out = train(&dir, &[]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("final episodic return"),
        "{}",
        text(&out)
    );
    let lines = metric_lines(&dir);
    assert_eq!(lines.len(), 12, "one line per update");
    for key in [
        "global_step",
        "update",
        "episodic_return_mean",
        "episodes",
        "policy_loss",
        "value_loss",
        "entropy",
        "approx_kl",
        "clip_frac",
        "unclipped_sample_frac",
        "unclipped_element_frac",
        "lr",
        "sps",
    ] {
        assert!(lines[11].get(key).is_some(), "metrics lack {key}");
    }
    assert_eq!(lines[11]["global_step"], 3072);
    assert_eq!(lines[11]["unclipped_by_kind"].as_object().unwrap().len(), 4);
    assert!(dir.join("final.safetensors").exists() && dir.join("checkpoint.safetensors").exists());
    // A second train into the same directory refuses rather than mixing two runs.
    let again = train(&dir, &[]);
    assert!(!again.status.success());
    assert!(text(&again).contains("--resume"), "{}", text(&again));
    let final_ckpt = dir.join("final.safetensors");
    let eval = jointppo(&[
        "eval",
        "--checkpoint",
        final_ckpt.to_str().unwrap(),
        "--episodes",
        "8",
        "--greedy",
    ]);
    assert!(eval.status.success(), "{}", text(&eval));
    assert!(
        text(&eval).contains("8 episodes of coupled-reach: mean return"),
        "{}",
        text(&eval)
    );
    // The learning curve, and `plot` overlaying runs.
    let png_signature = b"\x89PNG\r\n\x1a\n";
    assert!(std::fs::read(dir.join("curve.png"))
        .unwrap()
        .starts_with(png_signature));
    let plot = dir.join("kl.png");
    let d = dir.to_str().unwrap();
    let out = jointppo(&[
        "plot",
        d,
        d,
        "--metric",
        "approx_kl",
        "-o",
        plot.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(std::fs::read(&plot).unwrap().starts_with(png_signature));
    let out = jointppo(&[
        "plot",
        d,
        "--metric",
        "no_such_metric",
        "-o",
        plot.to_str().unwrap(),
    ]);
    assert!(
        !out.status.success() && text(&out).contains("no metric `no_such_metric`"),
        "{}",
        text(&out)
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_stopped_and_resumed_run_ends_where_a_straight_run_does() {
    let (straight, pieces) = (tmp("straight"), tmp("pieces"));
    assert!(train(&straight, &[]).status.success());
    let first = train(&pieces, &["--stop-after-updates", "5"]);
    assert!(first.status.success(), "{}", text(&first));
    assert!(text(&first).contains("--resume"), "{}", text(&first));
    assert!(!pieces.join("final.safetensors").exists());
    let resumed = jointppo(&["train", "--quiet", "--resume", pieces.to_str().unwrap()]);
    assert!(resumed.status.success(), "{}", text(&resumed));
    let a = jointppo_policy::container::read(&straight.join("final.safetensors")).unwrap();
    let b = jointppo_policy::container::read(&pieces.join("final.safetensors")).unwrap();
    assert_eq!(a.arrays.len(), b.arrays.len());
    for (name, array) in &a.arrays {
        assert_eq!(array.bytes, b.arrays[name].bytes, "tensor {name} differs");
    }
    let (la, lb) = (metric_lines(&straight), metric_lines(&pieces));
    assert_eq!(la.len(), lb.len(), "each update once in metrics.jsonl");
    for (x, y) in la.iter().zip(&lb) {
        assert_eq!(x["episodic_return_mean"], y["episodic_return_mean"]);
        assert_eq!(x["policy_loss"], y["policy_loss"]);
    }
    std::fs::remove_dir_all(straight).unwrap();
    std::fs::remove_dir_all(pieces).unwrap();
}

#[test]
fn bad_input_gives_clear_errors_and_a_failing_exit() {
    let dir = tmp("bad");
    let cases: [(&[&str], &str); 6] = [
        (&["--set", "ppo.gamma=2"], "ppo.gamma"),
        (&["--set", "loss.kind=joint"], "loss.kind"),
        (&["--set", "ppo.learnin_rate=1"], "learnin_rate"),
        (&["--set", "env.id=pong"], "unknown env `pong`"),
        (
            &["--set", "env.id=code-lock", "--set", "env.dim=3"],
            "unknown field `dim`",
        ),
        (&["--set", "nonsense"], "key.path=value"),
    ];
    for (extra, needle) in cases {
        let out = train(&dir, extra);
        assert!(!out.status.success(), "{extra:?} succeeded");
        assert!(text(&out).contains(needle), "{extra:?}: {}", text(&out));
        assert!(
            !text(&out).contains("panicked"),
            "{extra:?}: {}",
            text(&out)
        );
    }
    let missing = jointppo(&[
        "train",
        "--config",
        "/no/such.toml",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        text(&missing).contains("/no/such.toml"),
        "{}",
        text(&missing)
    );
    let not_ckpt = configs().join("smoke.toml");
    let eval = jointppo(&["eval", "--checkpoint", not_ckpt.to_str().unwrap()]);
    assert!(!eval.status.success());
    assert!(
        text(&eval).contains("not a safetensors file"),
        "{}",
        text(&eval)
    );
    let resume = jointppo(&[
        "train",
        "--resume",
        dir.join("nothing-here").to_str().unwrap(),
    ]);
    assert!(
        !resume.status.success() && text(&resume).contains("checkpoint.safetensors"),
        "{}",
        text(&resume)
    );
}

#[test]
fn trains_and_evaluates_a_mujoco_environment() {
    let dir = tmp("mujoco");
    let config = configs().join("cleanrl-continuous.toml");
    // The shorthand flags on the built-in default config (CleanRL's continuous PPO).
    let out = jointppo(&[
        "train",
        "--quiet",
        "--out",
        dir.to_str().unwrap(),
        "--env",
        "Hopper-v4",
        "--loss",
        "mix-ratio",
        "--w",
        "0.3",
        "--steps",
        "2048",
        "--seed",
        "3",
        "--set",
        "env.max_episode_steps=200",
        "--set",
        "num_steps=1024",
        "--set",
        "ppo.num_minibatches=8",
        "--set",
        "ppo.update_epochs=2",
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let lines = metric_lines(&dir);
    assert_eq!(lines.len(), 2);
    assert_eq!(
        lines[1]["clip_frac_per_sub"].as_array().unwrap().len(),
        3,
        "Hopper has three actuators"
    );
    let ckpt = dir.join("final.safetensors");
    let eval = jointppo(&[
        "eval",
        "--checkpoint",
        ckpt.to_str().unwrap(),
        "--episodes",
        "2",
    ]);
    assert!(eval.status.success(), "{}", text(&eval));
    assert!(
        text(&eval).contains("2 episodes of Hopper-v4"),
        "{}",
        text(&eval)
    );
    let bad = jointppo(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--out",
        dir.join("bad").to_str().unwrap(),
        "--set",
        "env.id=Ant-v4",
        "--set",
        "env.ctrl_cost_weigth=1",
    ]);
    assert!(
        !bad.status.success() && text(&bad).contains("ctrl_cost_weigth"),
        "{}",
        text(&bad)
    );
    std::fs::remove_dir_all(dir).unwrap();
}
