//! README.md's Layout section is true: its tables list every crate of `crates/` (with its
//! `artifact/` crate where it has one) and every module file of each crate's `src/` (the crate
//! root, `lib.rs` or `main.rs`, aside), and nothing that does not exist.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The Layout section: from `## Layout` to the next `## ` heading.
fn layout() -> String {
    let readme = fs::read_to_string(root().join("README.md")).expect("README.md is readable");
    let start = readme
        .find("\n## Layout\n")
        .expect("README.md has a `## Layout` section");
    let rest = &readme[start + 1..];
    let end = rest[3..].find("\n## ").map_or(rest.len(), |i| i + 3);
    rest[..end].to_string()
}

/// The cells of a table row, trimmed (none for a line that is not a row).
fn cells(line: &str) -> Option<Vec<&str>> {
    let line = line.trim();
    let inner = line.strip_prefix('|')?.strip_suffix('|')?;
    Some(inner.split('|').map(str::trim).collect())
}

/// The text between the first pair of backticks.
fn code(cell: &str) -> Option<&str> {
    let start = cell.find('`')? + 1;
    let len = cell[start..].find('`')?;
    Some(&cell[start..start + len])
}

/// Every `.rs` file under `dir`, as a path relative to `base` with `/` separators.
fn rust_files(dir: &Path, base: &Path, out: &mut BTreeSet<String>) {
    for entry in fs::read_dir(dir).expect("a source directory is readable") {
        let path = entry.expect("a directory entry is readable").path();
        if path.is_dir() {
            rust_files(&path, base, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let rel = path
                .strip_prefix(base)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            out.insert(rel);
        }
    }
}

#[test]
fn readme_layout_lists_every_crate_and_module() {
    let crates_dir = root().join("crates");
    let section = layout();

    // What the README lists: crates (`crates/NAME` in a row's first cell, with `artifact/`
    // there too when the artifact crate is meant), and module files under a `crates/NAME/src/`
    // table header.
    let mut listed_crates = BTreeSet::new();
    let mut listed_modules = Vec::new();
    let mut table: Option<String> = None;
    for line in section.lines() {
        let Some(row) = cells(line) else {
            table = None;
            continue;
        };
        if row[0].starts_with("---") {
            continue;
        }
        let first = row[0];
        if let Some(src) = code(first).filter(|c| c.starts_with("crates/") && c.ends_with("/src/"))
        {
            table = Some(src.trim_start_matches("crates/").to_string());
            continue;
        }
        match &table {
            Some(src) => {
                let file =
                    code(first).unwrap_or_else(|| panic!("module row without a file: {line}"));
                assert!(
                    row.get(1).is_some_and(|what| !what.is_empty()),
                    "module {src}{file} has no description"
                );
                listed_modules.push(format!("{src}{file}"));
            }
            None => {
                let mut rest = first;
                while let Some(start) = rest.find('`') {
                    let after = &rest[start + 1..];
                    let Some(len) = after.find('`') else { break };
                    let token = &after[..len];
                    if let Some(name) = token.strip_prefix("crates/") {
                        listed_crates.insert(name.to_string());
                        if first.contains(&format!("`{token}` (+ `artifact/`)")) {
                            listed_crates.insert(format!("{name}/artifact"));
                        }
                    }
                    rest = &after[len + 1..];
                }
            }
        }
    }

    // What exists: every crate (a directory with Cargo.toml, or its artifact/) and its modules.
    let mut crates = BTreeSet::new();
    let mut modules = BTreeSet::new();
    for entry in fs::read_dir(&crates_dir).expect("crates/ is readable") {
        let dir = entry.unwrap().path();
        if !dir.join("Cargo.toml").is_file() {
            continue;
        }
        let name = dir.file_name().unwrap().to_string_lossy().to_string();
        if dir.join("artifact/Cargo.toml").is_file() {
            crates.insert(format!("{name}/artifact"));
        }
        let mut files = BTreeSet::new();
        rust_files(&dir.join("src"), &crates_dir, &mut files);
        let (lib, main) = (format!("{name}/src/lib.rs"), format!("{name}/src/main.rs"));
        modules.extend(files.into_iter().filter(|f| *f != lib && *f != main));
        crates.insert(name);
    }

    let mut seen = BTreeSet::new();
    let duplicated: Vec<_> = listed_modules.iter().filter(|m| !seen.insert(*m)).collect();
    assert!(
        duplicated.is_empty(),
        "README.md's Layout lists more than once: {duplicated:?}"
    );
    let unlisted: Vec<_> = modules
        .difference(&seen.iter().map(|m| m.to_string()).collect())
        .cloned()
        .collect();
    let missing: Vec<_> = seen.iter().filter(|m| !modules.contains(**m)).collect();
    assert!(
        unlisted.is_empty(),
        "README.md's Layout does not list these module files: {unlisted:?}"
    );
    assert!(
        missing.is_empty(),
        "README.md's Layout lists module files that do not exist: {missing:?}"
    );
    let crates_unlisted: Vec<_> = crates.difference(&listed_crates).collect();
    let crates_missing: Vec<_> = listed_crates.difference(&crates).collect();
    assert!(
        crates_unlisted.is_empty(),
        "README.md's Layout does not list these crates: {crates_unlisted:?}"
    );
    assert!(
        crates_missing.is_empty(),
        "README.md's Layout lists crates that do not exist: {crates_missing:?}"
    );
}
