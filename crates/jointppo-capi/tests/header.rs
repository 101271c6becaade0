//! The committed headers are what cbindgen generates now: `include/jointppo_policy.h` from
//! `jointppo-policy-capi` (the play-only API), `include/jointppo.h` from this crate (the loss and
//! the agent, including the former). `JOINTPPO_WRITE_HEADER=1` writes them first, to regenerate.

use std::path::Path;

/// Generates `header` (under `include/`) from the crate at `crate_dir` with its cbindgen.toml,
/// and compares it with the committed file.
fn committed_header_matches(crate_dir: &Path, header: &str) {
    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml"))
        .expect("cbindgen.toml is readable");
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_crate(crate_dir)
        .with_config(config)
        .generate()
        .expect("cbindgen parses the crate")
        .write(&mut generated);
    let header_path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../include")
        .join(header);
    if std::env::var_os("JOINTPPO_WRITE_HEADER").is_some() {
        std::fs::write(&header_path, &generated).expect("the header is writable");
    }
    let committed = std::fs::read(&header_path).expect("the header is readable");
    assert!(
        generated == committed,
        "include/{header} is out of date with {}; regenerate both headers with\n  \
         JOINTPPO_WRITE_HEADER=1 cargo test --release -p jointppo-capi --test header",
        crate_dir.display()
    );
}

#[test]
fn committed_policy_header_matches_the_play_only_crate() {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../jointppo-policy-capi");
    committed_header_matches(&crate_dir, "jointppo_policy.h");
}

#[test]
fn committed_header_matches_this_crate() {
    committed_header_matches(Path::new(env!("CARGO_MANIFEST_DIR")), "jointppo.h");
}
