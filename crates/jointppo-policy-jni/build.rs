//! Links the cdylib with `exports.map`, the linker version script that limits its dynamic
//! symbols to the public ones (checked by scripts/package with `nm -D --defined-only`).
fn main() {
    let dir = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    println!("cargo:rustc-cdylib-link-arg=-Wl,--version-script={dir}/exports.map");
    println!("cargo:rerun-if-changed=exports.map");
}
