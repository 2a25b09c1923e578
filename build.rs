//! Derives the engine fingerprint that every cache key contains (`superjam::ENGINE_VERSION`):
//! a blake3 hash of the numerical sources (geometry, contact, energy, minimize, protocol) with
//! comments and whitespace removed, and of the Cargo.lock entries of the crates whose versions
//! decide the numbers (linear algebra and the seeded random numbers). A change that can alter
//! any computed number changes the fingerprint and so invalidates cached packings; an edit of
//! comments or formatting, or a dependency used only by plots, the CLI or the analysis, does not.

use std::path::{Path, PathBuf};

/// Crates whose versions decide the engine's numbers.
const ENGINE_CRATES: [&str; 7] = [
    "nalgebra",
    "simba",
    "num-traits",
    "num-complex",
    "rand",
    "rand_core",
    "rand_chacha",
];

const ENGINE_DIRS: [&str; 5] = [
    "src/geometry",
    "src/contact",
    "src/energy",
    "src/minimize",
    "src/protocol",
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The code of a Rust file without line comments (`//`, `///`, `//!`) and whitespace.
fn code_only(text: &str) -> String {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.starts_with("//"))
        .flat_map(|l| l.chars().filter(|c| !c.is_whitespace()))
        .collect()
}

fn main() {
    let mut files = Vec::new();
    for d in ENGINE_DIRS {
        rust_files(Path::new(d), &mut files);
        println!("cargo:rerun-if-changed={d}");
    }
    files.sort();
    let mut h = blake3::Hasher::new();
    for f in &files {
        let text = std::fs::read_to_string(f).expect("engine source readable");
        h.update(f.to_string_lossy().replace('\\', "/").as_bytes());
        h.update(&[0]);
        h.update(code_only(&text).as_bytes());
        h.update(&[0]);
    }
    if let Ok(lock) = std::fs::read_to_string("Cargo.lock") {
        for block in lock.split("[[package]]") {
            let name = block
                .lines()
                .find_map(|l| l.trim().strip_prefix("name = "))
                .map(|n| n.trim_matches('"'));
            if name.is_some_and(|n| ENGINE_CRATES.contains(&n)) {
                h.update(block.trim().as_bytes());
                h.update(&[0]);
            }
        }
    }
    println!("cargo:rerun-if-changed=Cargo.lock");
    let hex = h.finalize().to_hex();
    println!("cargo:rustc-env=SUPERJAM_ENGINE_HASH={}", &hex[..12]);
}
