//! The code style checks CI runs through `cargo test` (its only command): `cargo fmt --check`,
//! `cargo clippy --all-targets` and `cargo doc`, with warnings as errors. Clippy and rustdoc get
//! their own target folder, because the `cargo test` that runs this holds the lock of the usual
//! one. A toolchain without
//! rustfmt or clippy skips the check and says so on stderr.

use std::process::Command;

fn cargo(args: &[&str]) -> Option<std::process::Output> {
    let out = Command::new(env!("CARGO"))
        .args(args)
        .env("RUSTDOCFLAGS", "-D warnings")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env(
            "CARGO_TARGET_DIR",
            concat!(env!("CARGO_MANIFEST_DIR"), "/target/style-check"),
        )
        .output()
        .ok()?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() && stderr.contains("is not installed") {
        eprintln!("skipped `cargo {}`: {}", args.join(" "), stderr.trim());
        return None;
    }
    Some(out)
}

#[test]
fn code_is_formatted() {
    if let Some(out) = cargo(&["fmt", "--check"]) {
        assert!(
            out.status.success(),
            "cargo fmt --check:\n{}",
            String::from_utf8_lossy(&out.stdout)
        );
    }
}

#[test]
fn clippy_is_clean() {
    if let Some(out) = cargo(&[
        "clippy",
        "--release",
        "--all-targets",
        "--quiet",
        "--",
        "-D",
        "warnings",
    ]) {
        assert!(
            out.status.success(),
            "cargo clippy:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn docs_build_without_warnings() {
    if let Some(out) = cargo(&["doc", "--no-deps", "--quiet"]) {
        assert!(
            out.status.success(),
            "cargo doc (RUSTDOCFLAGS=-D warnings):\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}
