//! `superjam shape`: the shape descriptors of one superellipsoid.

use super::fmt_sig;
use super::{usage_bail, Usage};
use crate::geometry::Shape;
use anyhow::Context;
use clap::Args;
use serde::Serialize;
use std::io::{self, Write};
use std::process::ExitCode;

/// Raw arguments of `shape`.
#[derive(Debug, Args)]
#[command(
    after_help = "Examples:\n  superjam shape --p 1.5 --axes 0.5,1,1.5\n  \
                        superjam shape --p 1 --w1 0.8 --w2 1.25 --json"
)]
pub struct ShapeArgs {
    #[command(flatten)]
    pub shape: ShapeSpecArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// A shape on the command line, given either by its semi-axes (`--axes`) or by the paper's
/// parameters (`--w1`, `--w2`, with b = 1); [`ShapeSpecArgs::shape`] checks that exactly one
/// form is used. Shared by every subcommand that takes a shape.
#[derive(Debug, Args)]
pub struct ShapeSpecArgs {
    /// Shape exponent p of |x/a|^{2p} + |y/b|^{2p} + |z/c|^{2p} ≤ 1.
    #[arg(short = 'p', long = "p", value_name = "P", allow_hyphen_values = true)]
    pub p: f64,
    /// Semi-axes a, b, c along body x, y, z, comma-separated.
    #[arg(
        long,
        value_name = "A,B,C",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub axes: Option<Vec<f64>>,
    /// Paper parameter w1 = a/b (0 < w1 ≤ 1), with b = 1; needs --w2.
    #[arg(long, value_name = "W1", allow_hyphen_values = true)]
    pub w1: Option<f64>,
    /// Paper parameter w2 = c/b (w2 ≥ 1), with b = 1; needs --w1.
    #[arg(long, value_name = "W2", allow_hyphen_values = true)]
    pub w2: Option<f64>,
}

impl ShapeSpecArgs {
    /// The validated shape.
    pub fn shape(&self) -> anyhow::Result<Shape> {
        let p = self.p;
        Ok(match (&self.axes, self.w1, self.w2) {
            (Some(axes), None, None) => {
                let axes: [f64; 3] = axes.as_slice().try_into().map_err(|_| {
                    Usage(format!(
                        "--axes needs three semi-axes A,B,C, got {}",
                        axes.len()
                    ))
                })?;
                Shape::new(p, axes).map_err(|e| Usage(e.to_string()))?
            }
            (None, Some(w1), Some(w2)) => {
                Shape::from_paper(p, w1, w2).map_err(|e| Usage(e.to_string()))?
            }
            (Some(_), _, _) => {
                usage_bail!("give the shape either as --axes A,B,C or as --w1 W1 --w2 W2, not both")
            }
            (None, Some(_), None) => {
                usage_bail!("--w1 needs --w2 (the paper's w1 = a/b and w2 = c/b, b = 1)")
            }
            (None, None, Some(_)) => {
                usage_bail!("--w2 needs --w1 (the paper's w1 = a/b and w2 = c/b, b = 1)")
            }
            (None, None, None) => {
                usage_bail!("give the shape as --axes A,B,C or as --w1 W1 --w2 W2 (the paper's a/b and c/b, b = 1)")
            }
        })
    }
}

/// The validated request.
#[derive(Debug, Clone, Copy)]
struct ShapeQuery {
    shape: Shape,
    json: bool,
}

/// What `shape --json` prints.
#[derive(Debug, Serialize)]
struct ShapeReport {
    p: f64,
    axes: [f64; 3],
    volume: f64,
    surface_area: f64,
    asphericity: f64,
    beta: f64,
    dof: usize,
    bounding_radius: f64,
}

impl ShapeReport {
    fn new(shape: &Shape) -> ShapeReport {
        ShapeReport {
            p: shape.p(),
            axes: shape.axes().into(),
            volume: shape.volume(),
            surface_area: shape.surface_area(),
            asphericity: shape.asphericity(),
            beta: shape.beta(),
            dof: shape.dof(),
            bounding_radius: shape.bounding_radius(),
        }
    }

    fn table(&self) -> String {
        let [a, b, c] = self.axes;
        let g = |x: f64| fmt_sig(x, 12);
        let rows = [
            ("p", "shape exponent", format!("{}", self.p)),
            (
                "a, b, c",
                "semi-axes (body x, y, z)",
                format!("{a}, {b}, {c}"),
            ),
            ("V", "volume", g(self.volume)),
            ("S", "surface area", g(self.surface_area)),
            (
                "𝒜",
                "asphericity 1 − (4π)^(1/3) (3V)^(2/3) / S",
                g(self.asphericity),
            ),
            ("β", "reduced aspect ratio ac/b² (a ≤ b ≤ c)", g(self.beta)),
            ("d_f", "degrees of freedom", format!("{}", self.dof)),
            ("R", "bounding radius", g(self.bounding_radius)),
        ];
        let mut out = String::new();
        for (sym, what, value) in rows {
            // pad by characters, not bytes (𝒜, β are multi-byte)
            let pad = 9usize.saturating_sub(sym.chars().count());
            out.push_str(&format!("{sym}{:pad$}{value:<22} {what}\n", ""));
        }
        out
    }
}

fn validate(args: ShapeArgs) -> anyhow::Result<ShapeQuery> {
    Ok(ShapeQuery {
        shape: args.shape.shape()?,
        json: args.json,
    })
}

/// Validates the arguments and prints the descriptors.
pub fn run(args: ShapeArgs) -> anyhow::Result<ExitCode> {
    let query = validate(args).context("invalid shape")?;
    let report = ShapeReport::new(&query.shape);
    let text = if query.json {
        serde_json::to_string(&report)? + "\n"
    } else {
        report.table()
    };
    io::stdout()
        .lock()
        .write_all(text.as_bytes())
        .context("writing to stdout")?;
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(axes: Option<Vec<f64>>, w1: Option<f64>, w2: Option<f64>) -> ShapeArgs {
        ShapeArgs {
            shape: ShapeSpecArgs {
                p: 1.0,
                axes,
                w1,
                w2,
            },
            json: false,
        }
    }

    #[test]
    fn exactly_one_form() {
        assert!(validate(args(Some(vec![1.0, 2.0, 3.0]), None, None)).is_ok());
        assert!(validate(args(None, Some(0.5), Some(2.0))).is_ok());
        for bad in [
            args(None, None, None),
            args(Some(vec![1.0, 2.0, 3.0]), Some(0.5), Some(2.0)),
            args(None, Some(0.5), None),
            args(None, None, Some(2.0)),
            args(Some(vec![1.0, 2.0]), None, None),
        ] {
            assert!(validate(bad).is_err());
        }
    }

    #[test]
    fn paper_form_sets_b_to_one() {
        let q = validate(args(None, Some(0.5), Some(2.0))).unwrap();
        assert_eq!(<[f64; 3]>::from(q.shape.axes()), [0.5, 1.0, 2.0]);
    }
}
