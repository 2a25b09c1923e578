//! `superjam contact`: η, tangency point, normal, energy, force and torque of posed pairs in free
//! space, one JSON line in and one JSON line out per pair.
//!
//! Input, one object per line (blank lines are skipped):
//! `{"shape":{"p":1.5,"axes":[a,b,c]},"i":{"center":[x,y,z],"quat_wxyz":[w,x,y,z]},"j":{…}}`,
//! with an optional `"shape_j"` when j's semi-axes differ from i's (same p). Quaternions are
//! normalised. Output, one object per non-blank input line, in order: the contact, or
//! `{"line": N, "error": "…"}` for a line that could not be answered (also reported on stderr).

use super::usage_bail;
use crate::contact::{self, SolverSettings};
use crate::energy;
use crate::geometry::{Pose, Shape, ShapeSpec};
use anyhow::{bail, Context};
use clap::Args;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::fs::File;
use std::io::{self, BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::ExitCode;

/// Raw arguments.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  echo '{\"shape\":{\"p\":1.5,\"axes\":[1,1,2]},\
                        \"i\":{\"center\":[1.9,0,0],\"quat_wxyz\":[1,0,0,0]},\
                        \"j\":{\"center\":[0,0,0],\"quat_wxyz\":[1,0,0.3,0]}}' | superjam contact"
)]
pub struct ContactArgs {
    /// JSON-lines file of pair configurations; standard input if absent or `-`.
    #[arg(value_name = "FILE")]
    pub file: Option<PathBuf>,
    /// Convergence tolerance: relative gap between the upper and lower certificate bounds of η
    /// (0 < tol < 1). Default: the library's `SolverSettings::default().gap_tol`.
    #[arg(long, value_name = "TOL", allow_hyphen_values = true)]
    pub gap_tol: Option<f64>,
}

/// The validated request.
#[derive(Debug)]
struct ContactQuery {
    /// `None`: standard input.
    file: Option<PathBuf>,
    settings: SolverSettings,
}

fn validate(args: ContactArgs) -> anyhow::Result<ContactQuery> {
    let mut settings = SolverSettings::default();
    if let Some(tol) = args.gap_tol {
        if !(tol > 0.0 && tol < 1.0) {
            usage_bail!("--gap-tol must be > 0 and < 1, got {tol}");
        }
        settings.gap_tol = tol;
    }
    let file = args.file.filter(|f| f.as_os_str() != "-");
    Ok(ContactQuery { file, settings })
}

/// One input line.
#[derive(Debug)]
struct PairInput {
    shape: ShapeInput,
    shape_j: Option<ShapeInput>,
    i: PoseInput,
    j: PoseInput,
}

impl PairInput {
    const KEYS: &'static str = "`shape`, `i`, `j` and optionally `shape_j`";

    /// Parses one line. The fields are read one by one so that an error names its field
    /// (`i: missing field `quat_wxyz``), which serde's derive alone would not.
    fn parse(text: &str) -> anyhow::Result<PairInput> {
        let value: Value = serde_json::from_str(text).map_err(json_error)?;
        let Value::Object(mut map) = value else {
            bail!("expected a JSON object with keys {}", Self::KEYS);
        };
        let pair = PairInput {
            shape: field(&mut map, "shape")?,
            shape_j: map
                .remove("shape_j")
                .map(|v| from_value(v, "shape_j"))
                .transpose()?,
            i: field(&mut map, "i")?,
            j: field(&mut map, "j")?,
        };
        if let Some(key) = map.keys().next() {
            bail!("unknown field `{key}`, expected {}", Self::KEYS);
        }
        Ok(pair)
    }
}

fn field<T: DeserializeOwned>(map: &mut Map<String, Value>, key: &str) -> anyhow::Result<T> {
    let value = map
        .remove(key)
        .ok_or_else(|| anyhow::anyhow!("missing field `{key}`"))?;
    from_value(value, key)
}

fn from_value<T: DeserializeOwned>(value: Value, key: &str) -> anyhow::Result<T> {
    T::deserialize(value).with_context(|| key.to_string())
}

/// A shape as written in the input; like [`ShapeSpec`], but a misspelt key is an error.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = r#"an object {"p": P, "axes": [A, B, C]}"#
)]
struct ShapeInput {
    p: f64,
    axes: [f64; 3],
}

impl From<ShapeInput> for ShapeSpec {
    fn from(s: ShapeInput) -> ShapeSpec {
        ShapeSpec {
            p: s.p,
            axes: s.axes,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = r#"an object {"center": [X, Y, Z], "quat_wxyz": [W, X, Y, Z]}"#
)]
struct PoseInput {
    center: [f64; 3],
    quat_wxyz: [f64; 4],
}

/// One output line for a solved pair. Vectors are lab-frame; `normal` points from j toward i.
#[derive(Debug, Serialize)]
struct PairOutput {
    line: usize,
    eta: f64,
    point: [f64; 3],
    normal: [f64; 3],
    energy: f64,
    force_i: [f64; 3],
    torque_i: [f64; 3],
    force_j: [f64; 3],
    torque_j: [f64; 3],
    iterations: u32,
    method: &'static str,
    gap: f64,
    fallbacks: u32,
}

/// The output line for a line that could not be answered.
#[derive(Debug, Serialize)]
struct LineError<'a> {
    line: usize,
    error: &'a str,
}

/// Solves one pair.
fn solve(pair: PairInput, line: usize, settings: &SolverSettings) -> anyhow::Result<PairOutput> {
    let shape_i = Shape::try_from(ShapeSpec::from(pair.shape)).context("shape")?;
    let shape_j = match pair.shape_j {
        Some(spec) => Shape::try_from(ShapeSpec::from(spec)).context("shape_j")?,
        None => shape_i,
    };
    let pose_i = Pose::from_wxyz(pair.i.center, pair.i.quat_wxyz).context("particle i")?;
    let pose_j = Pose::from_wxyz(pair.j.center, pair.j.quat_wxyz).context("particle j")?;
    let c = contact::contact(&shape_i, &pose_i, &shape_j, &pose_j, settings, None)?;
    let u = energy::interaction(&c, &pose_i.center, &pose_j.center);
    Ok(PairOutput {
        line,
        eta: c.eta,
        point: c.point.into(),
        normal: c.normal.into(),
        energy: u.energy,
        force_i: u.force_i.into(),
        torque_i: u.torque_i.into(),
        force_j: u.force_j.into(),
        torque_j: u.torque_j.into(),
        iterations: c.diagnostics.iterations,
        method: c.diagnostics.method.name(),
        gap: c.diagnostics.gap,
        fallbacks: c.diagnostics.fallbacks,
    })
}

/// Parses and solves one line of text.
fn answer(text: &str, line: usize, settings: &SolverSettings) -> anyhow::Result<PairOutput> {
    solve(PairInput::parse(text)?, line, settings)
}

/// serde_json's message without its "at line 1 column K" (the input is a single line; the line
/// number that matters is the file's, added by the caller).
fn json_error(e: serde_json::Error) -> anyhow::Error {
    let msg = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    match msg.strip_suffix(&suffix) {
        Some(head) => anyhow::anyhow!("invalid JSON: {head} (column {})", e.column()),
        None => anyhow::anyhow!("invalid JSON: {msg}"),
    }
}

/// Answers every line of `input`, writing one JSON line each to `out` and per-line errors to
/// `err`. Returns (lines answered, lines failed); `Err` only for I/O failures.
fn process(
    input: &mut dyn BufRead,
    out: &mut dyn Write,
    err: &mut dyn Write,
    settings: &SolverSettings,
) -> anyhow::Result<(usize, usize)> {
    let (mut answered, mut failed) = (0, 0);
    let mut buf = Vec::new();
    for line in 1.. {
        buf.clear();
        if input.read_until(b'\n', &mut buf).context("reading input")? == 0 {
            break;
        }
        let result = match std::str::from_utf8(&buf) {
            Ok(text) if text.trim().is_empty() => continue,
            Ok(text) => answer(text.trim(), line, settings),
            Err(e) => Err(anyhow::anyhow!("line is not valid UTF-8: {e}")),
        };
        match result {
            Ok(o) => {
                answered += 1;
                serde_json::to_writer(&mut *out, &o).context("writing to stdout")?;
            }
            Err(e) => {
                failed += 1;
                let msg = format!("{e:#}");
                writeln!(err, "error: line {line}: {msg}").context("writing to stderr")?;
                serde_json::to_writer(&mut *out, &LineError { line, error: &msg })
                    .context("writing to stdout")?;
            }
        }
        out.write_all(b"\n").context("writing to stdout")?;
    }
    out.flush().context("writing to stdout")?;
    Ok((answered, failed))
}

/// Validates the arguments and answers every input line.
pub fn run(args: ContactArgs) -> anyhow::Result<ExitCode> {
    let query = validate(args)?;
    let mut input: Box<dyn BufRead> = match &query.file {
        Some(path) => Box::new(BufReader::new(
            File::open(path).with_context(|| format!("cannot open {}", path.display()))?,
        )),
        None => Box::new(io::stdin().lock()),
    };
    let (stdout, stderr) = (io::stdout(), io::stderr());
    let (answered, failed) = process(
        &mut input,
        &mut stdout.lock(),
        &mut stderr.lock(),
        &query.settings,
    )?;
    if failed > 0 {
        eprintln!(
            "error: {failed} of {} input lines failed",
            answered + failed
        );
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_str(input: &str) -> (Vec<serde_json::Value>, String, usize) {
        let (mut out, mut err) = (Vec::new(), Vec::new());
        let (_, failed) = process(
            &mut input.as_bytes(),
            &mut out,
            &mut err,
            &SolverSettings::default(),
        )
        .unwrap();
        let lines = String::from_utf8(out)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        (lines, String::from_utf8(err).unwrap(), failed)
    }

    const SPHERES: &str = r#"{"shape":{"p":1,"axes":[1,1,1]},"i":{"center":[1.5,0,0],"quat_wxyz":[1,0,0,0]},"j":{"center":[0,0,0],"quat_wxyz":[1,0,0,0]}}"#;

    #[test]
    fn sphere_pair_and_errors_stay_aligned() {
        let input = format!("{SPHERES}\n\n{{\"shape\":1}}\r\n{SPHERES}\n");
        let (lines, err, failed) = run_str(&input);
        assert_eq!(failed, 1);
        assert_eq!(lines.len(), 3);
        assert!((lines[0]["eta"].as_f64().unwrap() - 0.75).abs() < 1e-15);
        assert_eq!(lines[0]["method"], "sphere");
        assert_eq!(lines[1]["line"], 3);
        let msg = lines[1]["error"].as_str().unwrap();
        assert!(
            msg.starts_with("shape: invalid type: integer `1`, expected an object"),
            "{msg}"
        );
        assert!(err.starts_with("error: line 3: shape: "), "{err}");
        assert_eq!(lines[2]["line"], 4);
    }

    #[test]
    fn json_errors_drop_serde_position() {
        let (lines, _, _) = run_str("{not json}\n");
        let msg = lines[0]["error"].as_str().unwrap();
        assert!(!msg.contains("at line 1"), "{msg}");
        assert!(msg.contains("column"), "{msg}");
    }

    #[test]
    fn errors_name_their_field() {
        let no_quat = SPHERES.replacen(r#","quat_wxyz":[1,0,0,0]}"#, "}", 1);
        let extra = SPHERES.replacen('{', r#"{"id":7,"#, 1);
        let (lines, _, failed) = run_str(&format!("{no_quat}\n{extra}\n[1]\n"));
        assert_eq!(failed, 3);
        let msg = |k: usize| lines[k]["error"].as_str().unwrap().to_string();
        assert_eq!(msg(0), "i: missing field `quat_wxyz`");
        assert!(msg(1).starts_with("unknown field `id`"), "{}", msg(1));
        assert!(msg(2).starts_with("expected a JSON object"), "{}", msg(2));
    }

    #[test]
    fn gap_tol_is_validated() {
        for bad in [0.0, 1.0, -1e-3, f64::NAN] {
            assert!(validate(ContactArgs {
                file: None,
                gap_tol: Some(bad)
            })
            .is_err());
        }
        let q = validate(ContactArgs {
            file: Some("-".into()),
            gap_tol: Some(1e-9),
        })
        .unwrap();
        assert_eq!(q.settings.gap_tol, 1e-9);
        assert!(q.file.is_none());
    }

    // Fuzzing (bounded: proptest's default 256 cases per property). Every input line gets an
    // answer or an error, never a panic; an answer is a finite η.
    mod fuzz {
        use super::*;
        use proptest::prelude::*;

        fn magnitude() -> impl Strategy<Value = f64> {
            prop_oneof![
                Just(0.0),
                (-300i32..300, -1.0f64..1.0).prop_map(|(e, m)| m * 10f64.powi(e)),
                any::<f64>(),
            ]
        }

        fn pose() -> impl Strategy<Value = String> {
            (
                proptest::array::uniform3(magnitude()),
                proptest::array::uniform4(magnitude()),
            )
                .prop_map(|(c, q)| serde_json::json!({"center": c, "quat_wxyz": q}).to_string())
        }

        proptest! {
            #[test]
            fn any_text_line_answers_or_errors(line in ".{0,200}") {
                let _ = answer(&line, 1, &SolverSettings::default());
            }

            #[test]
            fn any_numbers_answer_or_error(
                p in prop_oneof![0.1f64..6.0, magnitude()],
                axes in proptest::array::uniform3(prop_oneof![1e-8f64..1e8, magnitude()]),
                i in pose(),
                j in pose(),
            ) {
                let line = format!(
                    r#"{{"shape":{{"p":{},"axes":{}}},"i":{i},"j":{j}}}"#,
                    serde_json::json!(p),
                    serde_json::json!(axes)
                );
                if let Ok(out) = answer(&line, 1, &SolverSettings::default()) {
                    prop_assert!(out.eta.is_finite() && out.eta >= 0.0, "{line}: {}", out.eta);
                }
            }

            /// Valid shapes at random poses (deep overlaps, near-coincident centres, far
            /// apart), where the solver itself runs: a finite η > 0 or a reported failure.
            #[test]
            fn valid_pairs_answer_or_report(
                p in 0.6f64..4.0,
                axes in proptest::array::uniform3(0.2f64..2.0),
                ci in proptest::array::uniform3(-3.0f64..3.0),
                cj in proptest::array::uniform3(prop_oneof![-3.0f64..3.0, -1e-9f64..1e-9]),
                qi in proptest::array::uniform4(-1.0f64..1.0),
                qj in proptest::array::uniform4(-1.0f64..1.0),
            ) {
                let pose = |c: [f64; 3], q: [f64; 4]| serde_json::json!({"center": c, "quat_wxyz": q});
                let line = serde_json::json!({
                    "shape": {"p": p, "axes": axes}, "i": pose(ci, qi), "j": pose(cj, qj)
                })
                .to_string();
                if let Ok(out) = answer(&line, 1, &SolverSettings::default()) {
                    prop_assert!(out.eta.is_finite() && out.eta > 0.0, "{line}: {}", out.eta);
                }
            }
        }
    }
}
