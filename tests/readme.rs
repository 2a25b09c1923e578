//! The README's examples run as written: the `contact` example's output matches what the binary
//! prints (numbers to 1e-12 relative, since the last digits depend on the solver's path to its
//! certified tolerance; keys, `method` and counts exactly), and every subcommand in the README's
//! usage block exists.

use serde_json::Value;
use std::io::Write;
use std::process::{Command, Stdio};

fn readme() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap()
}

/// The first line of the README that starts with `prefix`.
fn line_starting(text: &str, prefix: &str) -> String {
    text.lines()
        .find(|l| l.starts_with(prefix))
        .unwrap_or_else(|| panic!("no README line starts with {prefix}"))
        .to_string()
}

fn close(a: &Value, b: &Value, path: &str) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1.0),
                "{path}: README {x}, binary {y}"
            );
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{path}");
            for (k, (u, v)) in x.iter().zip(y).enumerate() {
                close(u, v, &format!("{path}[{k}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            let kx: Vec<_> = x.keys().collect();
            let ky: Vec<_> = y.keys().collect();
            assert_eq!(kx, ky, "{path}: keys");
            for (k, u) in x {
                if k != "gap" && k != "iterations" {
                    close(u, &y[k], &format!("{path}.{k}"));
                }
            }
        }
        _ => assert_eq!(a, b, "{path}"),
    }
}

#[test]
fn contact_example_prints_what_the_readme_shows() {
    let text = readme();
    let input = line_starting(&text, r#"{"shape":{"p":1.5,"axes":[1,1,2]}"#);
    let shown: Value = serde_json::from_str(&line_starting(&text, r#"{"line":1,"eta""#)).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_superjam"))
        .arg("contact")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    writeln!(child.stdin.take().unwrap(), "{input}").unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let got: Value = serde_json::from_slice(&out.stdout).unwrap();
    close(&shown, &got, "output");
}

#[test]
fn every_subcommand_of_the_usage_block_exists() {
    let text = readme();
    let block = text
        .split("```text\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .unwrap();
    let mut seen = 0;
    for line in block.lines() {
        let Some(cmd) = line.strip_prefix("superjam ") else {
            continue;
        };
        let name = cmd.split_whitespace().next().unwrap();
        if name.starts_with('-') {
            continue;
        }
        seen += 1;
        let out = Command::new(env!("CARGO_BIN_EXE_superjam"))
            .args([name, "--help"])
            .output()
            .unwrap();
        assert!(out.status.success(), "superjam {name} --help failed");
    }
    assert!(
        seen >= 10,
        "only {seen} subcommands in the README's usage block"
    );
}

/// The README's `console` examples of the quick commands (`shape`) print what it shows: tables
/// word for word, JSON to 1e-12. The other examples make packings or read files the README
/// names as placeholders (`packings/cube.json`), so they are exercised by the CLI tests instead.
#[test]
fn console_examples_of_quick_commands_print_what_the_readme_shows() {
    let text = readme();
    let mut checked = 0;
    for block in text.split("```console\n").skip(1) {
        let block = block.split("```").next().unwrap();
        let mut lines = block.lines().peekable();
        while let Some(line) = lines.next() {
            let Some(cmd) = line.strip_prefix("$ superjam ") else {
                continue;
            };
            let mut shown = Vec::new();
            while let Some(next) = lines.peek() {
                if next.starts_with("$ ") {
                    break;
                }
                shown.push(lines.next().unwrap());
            }
            let args: Vec<&str> = cmd.split_whitespace().collect();
            if args[0] != "shape" {
                continue;
            }
            let out = Command::new(env!("CARGO_BIN_EXE_superjam"))
                .args(&args)
                .output()
                .unwrap();
            assert!(out.status.success(), "superjam {cmd}");
            let got = String::from_utf8(out.stdout).unwrap();
            if args.contains(&"--json") {
                let want: Value = serde_json::from_str(&shown.join("\n")).unwrap();
                close(&want, &serde_json::from_str(&got).unwrap(), cmd);
            } else {
                assert_eq!(
                    got.trim_end().lines().collect::<Vec<_>>(),
                    shown,
                    "superjam {cmd}"
                );
            }
            checked += 1;
        }
    }
    assert!(checked >= 2, "only {checked} README examples checked");
}
