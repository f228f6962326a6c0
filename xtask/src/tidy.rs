//! Tidy checks, run by `cargo test` (as rust-analyzer's xtask does): the documentation
//! names only what exists. Every repository path written in backticks in README.md,
//! ARCHITECTURE.md, docs/*.md and the doc comments of the Rust sources must exist, every
//! `docs/physics.md §N` citation must name a section of that file, and every in-page
//! link of the README must name one of its headings.

use std::fs;
use std::path::{Path, PathBuf};

/// The repository's root (the xtask crate lives one level below it).
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask has a parent")
        .to_path_buf()
}

/// The text files the checks read: the top-level documents, docs/*.md, and every Rust
/// source of the workspace (their `//!` and `///` lines only).
fn documents(root: &Path) -> Vec<(PathBuf, String)> {
    let mut out = Vec::new();
    for name in ["README.md", "ARCHITECTURE.md"] {
        let p = root.join(name);
        out.push((
            p.clone(),
            fs::read_to_string(&p).expect("a top-level document"),
        ));
    }
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            let name = e.file_name().to_string_lossy().into_owned();
            if p.is_dir() {
                // Build output and foreign trees are not the project's documentation.
                if !matches!(name.as_str(), "target" | ".git" | "corpus" | "artifacts") {
                    stack.push(p);
                }
                continue;
            }
            let in_docs = p.parent() == Some(&root.join("docs"));
            if name.ends_with(".rs") {
                let text = fs::read_to_string(&p).unwrap_or_default();
                let doc: String = text
                    .lines()
                    .filter(|l| {
                        let l = l.trim_start();
                        l.starts_with("//!") || l.starts_with("///")
                    })
                    .map(|l| format!("{l}\n"))
                    .collect();
                out.push((p, doc));
            } else if in_docs && name.ends_with(".md") {
                let text = fs::read_to_string(&p).unwrap_or_default();
                out.push((p, text));
            }
        }
    }
    out
}

/// The backticked words of a text that look like paths in this repository.
fn cited_paths(text: &str) -> Vec<String> {
    const TOP: [&str; 12] = [
        "src/",
        "crates/",
        "tests/",
        "docs/",
        "python/",
        "xtask/",
        "bench/",
        "examples/",
        "ssp/",
        "fuzz/",
        "vehicles/",
        ".ci/",
    ];
    const FILES: [&str; 6] = [
        "Cargo.toml",
        "build.rs",
        "modelDescription.xml.in",
        "README.md",
        "ARCHITECTURE.md",
        "clippy.toml",
    ];
    let mut out = Vec::new();
    for (i, part) in text.split('`').enumerate() {
        if i % 2 == 0 {
            continue; // outside backticks
        }
        // A line reference (`abi.rs:640`) names the file.
        let word = part.split(':').next().unwrap_or("").trim_end_matches('/');
        let looks_like_path = TOP.iter().any(|t| word.starts_with(t)) || FILES.contains(&word);
        let pattern = word.contains(['<', '>', '*', '{', '}', '$', ' ', '|', '(']);
        if looks_like_path && !pattern {
            out.push(word.to_string());
        }
    }
    out
}

/// The sections a `physics.md` citation names: "§4", "§8.4".
fn cited_sections(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("physics.md") {
        rest = &rest[i + "physics.md".len()..];
        let after = rest.trim_start_matches('`').trim_start();
        if let Some(s) = after.strip_prefix('§') {
            let n: String = s
                .trim_start()
                .chars()
                .take_while(|c| c.is_ascii_digit() || *c == '.')
                .collect();
            let n = n.trim_end_matches('.').to_string();
            if !n.is_empty() {
                out.push(n);
            }
        }
    }
    out
}

/// GitHub's anchor of a heading: lower case, spaces to dashes, punctuation dropped.
fn anchor(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

#[test]
fn every_path_named_in_the_documentation_exists() {
    let root = root();
    let mut missing = Vec::new();
    for (file, text) in documents(&root) {
        // Paths in a crate's docs may be relative to that crate.
        let crate_root = file
            .ancestors()
            .find(|a| a.join("Cargo.toml").exists())
            .unwrap_or(&root)
            .to_path_buf();
        for p in cited_paths(&text) {
            if !root.join(&p).exists() && !crate_root.join(&p).exists() {
                let shown = file
                    .strip_prefix(&root)
                    .unwrap_or(&file)
                    .display()
                    .to_string();
                missing.push(format!("{shown}: `{p}`"));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "paths that do not exist:\n{}",
        missing.join("\n")
    );
}

#[test]
fn every_physics_section_cited_exists() {
    let root = root();
    let physics = fs::read_to_string(root.join("docs/physics.md")).expect("docs/physics.md");
    let sections: Vec<String> = physics
        .lines()
        .filter(|l| l.starts_with('#'))
        .filter_map(|l| {
            let n = l.trim_start_matches('#').trim_start();
            let n: String = n
                .chars()
                .take_while(|c| c.is_ascii_digit() || *c == '.')
                .collect();
            let n = n.trim_end_matches('.').to_string();
            (!n.is_empty()).then_some(n)
        })
        .collect();
    assert!(
        sections.len() > 10,
        "no numbered sections found in docs/physics.md"
    );
    let mut missing = Vec::new();
    let mut cited = 0;
    for (file, text) in documents(&root) {
        for n in cited_sections(&text) {
            cited += 1;
            if !sections.contains(&n) {
                let shown = file
                    .strip_prefix(&root)
                    .unwrap_or(&file)
                    .display()
                    .to_string();
                missing.push(format!("{shown}: docs/physics.md §{n}"));
            }
        }
    }
    assert!(
        cited > 20,
        "only {cited} citations of docs/physics.md found"
    );
    assert!(
        missing.is_empty(),
        "sections that do not exist:\n{}",
        missing.join("\n")
    );
}

#[test]
fn every_readme_link_to_a_heading_exists() {
    let readme = fs::read_to_string(root().join("README.md")).expect("README.md");
    let anchors: Vec<String> = readme
        .lines()
        .filter(|l| l.starts_with('#'))
        .map(|l| anchor(l.trim_start_matches('#')))
        .collect();
    let mut missing = Vec::new();
    for part in readme.split("](#").skip(1) {
        let target = part.split(')').next().unwrap_or("");
        if !anchors.iter().any(|a| a == target) {
            missing.push(target.to_string());
        }
    }
    assert!(
        missing.is_empty(),
        "README links to no heading: {missing:?}"
    );
}

#[test]
fn the_checks_see_what_they_check() {
    assert_eq!(
        cited_paths("see `src/wheelset.rs:12`, `crates/x/` and `target/fmu/<id>.fmu`, `not/this`"),
        ["src/wheelset.rs", "crates/x"]
    );
    assert_eq!(
        cited_sections("(`docs/physics.md` §8.4; and docs/physics.md §12.)"),
        ["8.4", "12"]
    );
    assert_eq!(anchor(" Coupled system"), "coupled-system");
}
