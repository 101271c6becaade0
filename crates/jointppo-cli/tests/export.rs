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

/// `jointppo upgrade`: a format version 1 file (no checksum), which no loader takes as it is,
/// rewritten as version 2 with its checksum, its tensors and metadata kept; a version 2 file
/// has nothing to upgrade.
#[test]
fn upgrade_rewrites_a_version_1_file_with_its_checksum() {
    use jointppo_policy::container;
    let dir = tmp("upgrade");
    std::fs::create_dir_all(&dir).unwrap();
    let old = dir.join("old.safetensors");
    let values: Vec<u8> = [1.5f32, -2.0]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let view = safetensors::tensor::TensorView::new(safetensors::Dtype::F32, vec![2], &values);
    let metadata = std::collections::HashMap::from([
        (
            container::FORMAT_KEY.to_string(),
            container::FORMAT.to_string(),
        ),
        (container::VERSION_KEY.to_string(), "1".to_string()),
        ("note".to_string(), "kept".to_string()),
    ]);
    let bytes = safetensors::serialize([("w", view.unwrap())], &Some(metadata)).unwrap();
    std::fs::write(&old, bytes).unwrap();
    let refused = container::read(&old).err().unwrap().to_string();
    assert!(refused.contains("jointppo upgrade"), "{refused}");

    let new = dir.join("new.safetensors");
    let run = jointppo(&[
        "upgrade",
        old.to_str().unwrap(),
        "--out",
        new.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run));
    assert!(text(&run).contains("format version 2"), "{}", text(&run));
    let read = container::read(&new).unwrap();
    assert_eq!(read.metadata["note"], "kept");
    assert_eq!(read.metadata[container::VERSION_KEY], "2");
    assert_eq!(
        read.array("w").unwrap().to_f32(&new, "w").unwrap(),
        [1.5, -2.0]
    );

    let again = jointppo(&["upgrade", new.to_str().unwrap()]);
    assert!(!again.status.success());
    assert!(
        text(&again).contains("nothing to upgrade"),
        "{}",
        text(&again)
    );
    std::fs::remove_dir_all(dir).unwrap();
}
