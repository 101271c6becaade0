//! `jointppo export`: a checkpoint's policy file, which the play-only library loads and acts
//! with as the checkpoint's agent does; clear errors for what cannot be exported.

mod common;

use common::{jointppo, text, tmp, train_small as train};

#[test]
fn export_writes_a_policy_that_acts_as_the_checkpoint() {
    let dir = tmp("export");
    let out = train(&dir, &[]);
    assert!(out.status.success(), "{}", text(&out));
    let ckpt = dir.join("final.safetensors");
    let policy = dir.join("policy.safetensors");
    let run = jointppo(&[
        "export",
        "--checkpoint",
        ckpt.to_str().unwrap(),
        "--out",
        policy.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run));
    assert!(
        std::fs::metadata(&policy).unwrap().len() < std::fs::metadata(&ckpt).unwrap().len(),
        "the policy file is smaller than the checkpoint"
    );
    let agent = jointppo::Agent::load(&ckpt).unwrap();
    let play = jointppo_policy::Policy::load(&policy).unwrap();
    let obs: Vec<f32> = (0..5 * agent.obs_dim())
        .map(|i| ((i * 37 % 23) as f32 - 11.0) / 5.0)
        .collect();
    let greedy = agent.act_greedy(&obs, &[]).unwrap().actions;
    let plain = play.act_greedy(&obs, &[]).unwrap();
    for (a, b) in greedy.iter().zip(&plain) {
        assert!((a - b).abs() <= 1e-5 * a.abs().max(1.0), "{a} vs {b}");
    }

    // What cannot be exported says why, and leaves nothing behind.
    let export = |ckpt: &std::path::Path, out: &std::path::Path| {
        jointppo(&[
            "export",
            "--checkpoint",
            ckpt.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let fails_with = |run: std::process::Output, needle: &str| {
        assert!(!run.status.success());
        assert!(
            text(&run).contains(needle),
            "expected `{needle}` in: {}",
            text(&run)
        );
    };
    let other = dir.join("other.safetensors");
    fails_with(
        export(&dir.join("missing.safetensors"), &other),
        "cannot read the checkpoint",
    );
    fails_with(export(&dir, &other), "not a regular file");
    fails_with(export(&ckpt, &dir), "is a directory");
    fails_with(export(&ckpt, &ckpt), "is the checkpoint itself");
    fails_with(export(&policy, &other), "not a usable jointppo checkpoint");
    let garbage = dir.join("garbage.safetensors");
    std::fs::write(&garbage, b"not a checkpoint at all").unwrap();
    fails_with(export(&garbage, &other), "not a safetensors file");
    assert!(!other.exists());
}
