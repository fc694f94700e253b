//! Architecture invariants checked by reading the source (rust-analyzer's tidy style).
//!
//! Each test names the invariant of ARCHITECTURE.md it guards.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Lines of `dir`'s Rust files that contain any of `needles`, outside comments.
fn offending(dir: &Path, needles: &[&str]) -> Vec<String> {
    let mut hits = Vec::new();
    for f in rust_files(dir) {
        let text = std::fs::read_to_string(&f).unwrap_or_default();
        for (i, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            if needles.iter().any(|n| code.contains(n)) {
                hits.push(format!("{}:{}: {}", f.display(), i + 1, line.trim()));
            }
        }
    }
    hits
}

/// Invariant: `traci_client::proto` is a pure codec: no IO, no clock, no threads.
#[test]
fn proto_does_no_io_and_reads_no_clock() {
    let dir = root().join("traci-client/src/proto");
    assert!(dir.is_dir(), "traci-client/src/proto is missing");
    let hits = offending(
        &dir,
        &[
            "std::net",
            "std::fs",
            "std::time",
            "std::thread",
            "Instant::",
            "SystemTime",
            "std::process",
        ],
    );
    assert!(
        hits.is_empty(),
        "IO or clock in the codec:\n{}",
        hits.join("\n")
    );
}

/// Invariant: the planner never sees SUMO (no traci, no bridge, no networks dependency).
#[test]
fn planner_does_not_depend_on_sumo() {
    let manifest =
        std::fs::read_to_string(root().join("planner/Cargo.toml")).expect("planner/Cargo.toml");
    for dep in ["traci-client", "dreamr-bridge", "dreamr-networks"] {
        assert!(!manifest.contains(dep), "planner depends on {dep}");
    }
    let hits = offending(
        &root().join("planner/src"),
        &["traci_client", "dreamr_bridge", "dreamr_networks", "sumo"],
    );
    assert!(
        hits.is_empty(),
        "planner mentions SUMO:\n{}",
        hits.join("\n")
    );
}

/// Invariant: only the binary installs a tracing subscriber and uses anyhow.
#[test]
fn libraries_use_thiserror_not_anyhow() {
    for krate in ["traci-client", "planner", "bridge", "networks"] {
        let manifest =
            std::fs::read_to_string(root().join(krate).join("Cargo.toml")).expect("manifest");
        let deps = manifest.split("[dev-dependencies]").next().unwrap_or("");
        assert!(!deps.contains("anyhow"), "{krate} depends on anyhow");
        let hits = offending(
            &root().join(krate).join("src"),
            &["anyhow::", "tracing_subscriber"],
        );
        assert!(hits.is_empty(), "{krate}:\n{}", hits.join("\n"));
    }
}

/// Invariant: no shared OpenStreetMap data, nor anything built from it, is tracked by git.
#[test]
fn no_osm_data_is_tracked() {
    let out = std::process::Command::new("git")
        .arg("ls-files")
        .current_dir(root())
        .output();
    let Ok(out) = out else {
        crate::support::skipped("git not available");
        return;
    };
    if !out.status.success() {
        crate::support::skipped("not a git checkout");
        return;
    }
    let listing = String::from_utf8_lossy(&out.stdout);
    let bad: Vec<&str> = listing
        .lines()
        .filter(|l| {
            let l = l.to_ascii_lowercase();
            l.contains("ncst")
                || l.contains("infocomsim")
                || l.ends_with(".osm")
                || l.contains(".osm.")
                || l.ends_with(".net.xml")
                || l.ends_with(".net.xml.gz")
        })
        .collect();
    assert!(bad.is_empty(), "tracked OSM-derived files: {bad:?}");
}

/// Whether `line` has `word` (ASCII, any case) with no letter, digit or `_` on either side.
fn has_word(line: &str, word: &str) -> bool {
    let lower = line.to_ascii_lowercase();
    let is_part = |c: Option<char>| c.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_');
    lower.match_indices(word).any(|(i, _)| {
        !is_part(lower[..i].chars().next_back()) && !is_part(lower[i + word.len()..].chars().next())
    })
}

/// Invariant: traci-client is a TraCI client and nothing else: no dreamr settings
/// (`DREAMR_*`), no SUMO installation (pip, virtual environments) in its code, manifest or
/// docs.
#[test]
fn traci_client_knows_nothing_of_dreamr_or_installing_sumo() {
    let dir = root().join("traci-client");
    let mut files = rust_files(&dir.join("src"));
    files.extend([dir.join("Cargo.toml"), dir.join("README.md")]);
    let mut hits = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        for (i, line) in text.lines().enumerate() {
            if line.contains("DREAMR_") || has_word(line, "pip") || has_word(line, "venv") {
                hits.push(format!("{}:{}: {}", f.display(), i + 1, line.trim()));
            }
        }
    }
    assert!(
        hits.is_empty(),
        "traci-client mentions dreamr's settings or SUMO's installation:\n{}",
        hits.join("\n")
    );
    assert!(has_word("pip install x", "pip") && !has_word("pipeline", "pip"));
}
