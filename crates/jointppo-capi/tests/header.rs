//! The committed `include/jointppo.h` is what cbindgen generates from this crate now
//! (`JOINTPPO_WRITE_HEADER=1` writes it first, to regenerate it).

use std::path::Path;

#[test]
fn committed_header_matches_the_code() {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml"))
        .expect("cbindgen.toml is readable");
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_crate(crate_dir)
        .with_config(config)
        .generate()
        .expect("cbindgen parses the crate")
        .write(&mut generated);
    let header_path = crate_dir.join("../../include/jointppo.h");
    if std::env::var_os("JOINTPPO_WRITE_HEADER").is_some() {
        std::fs::write(&header_path, &generated).expect("include/jointppo.h is writable");
    }
    let committed = std::fs::read(&header_path).expect("include/jointppo.h is readable");
    assert!(
        generated == committed,
        "include/jointppo.h is out of date with crates/jointppo-capi; regenerate it with\n  \
         JOINTPPO_WRITE_HEADER=1 cargo test --release -p jointppo-capi --test header"
    );
}
