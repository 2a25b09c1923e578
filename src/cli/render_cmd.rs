//! `superjam render`: a picture of a packing file, the exact superellipsoid surfaces ray cast.

use super::usage_bail;
use crate::io::Packing;
use crate::render::{render, Boundary, ColorKey, Options, View, MAX_SIDE};
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  superjam render packings/cube.json --out cube.png --color local-c4"
)]
pub struct RenderArgs {
    /// Packing file (JSON, as written by `superjam pack`).
    packing: PathBuf,
    /// Output PNG.
    #[arg(long)]
    out: PathBuf,
    /// Colour of each particle.
    #[arg(long, value_enum, default_value_t = ColorKey::None)]
    color: ColorKey,
    /// Direction of the (orthographic) view.
    #[arg(long, value_enum, default_value_t = View::Iso)]
    view: View,
    /// Particles crossing the box: cut at its faces, or drawn whole at wrapped centres.
    #[arg(long, value_enum, default_value_t = Boundary::Clip)]
    boundary: Boundary,
    /// Show only a slab of this width (length units) through the box centre, normal to the view.
    #[arg(long)]
    slab: Option<f64>,
    /// Image size in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "1200x1200")]
    size: String,
    /// Print what the render did (images, ray tests, time) as one JSON object.
    #[arg(long)]
    json: bool,
}

fn parse_size(s: &str) -> Result<(u32, u32)> {
    let parts: Vec<&str> = s.split(['x', 'X']).collect();
    let [w, h] = parts.as_slice() else {
        usage_bail!("--size must be WIDTHxHEIGHT (e.g. 1200x1200), got {s:?}");
    };
    let side = |v: &str| -> Result<u32> {
        let n: u32 = v
            .trim()
            .parse()
            .with_context(|| format!("--size {s:?}: {v:?} is not a whole number of pixels"))?;
        if !(16..=MAX_SIDE).contains(&n) {
            usage_bail!("--size {s:?}: each side must be in 16..={MAX_SIDE} pixels");
        }
        Ok(n)
    };
    Ok((side(w)?, side(h)?))
}

pub fn run(args: RenderArgs) -> Result<ExitCode> {
    let (width, height) = parse_size(&args.size)?;
    if let Some(s) = args.slab {
        if !(s.is_finite() && s > 0.0) {
            usage_bail!("--slab must be a positive width, got {s}");
        }
    }
    if args
        .out
        .extension()
        .is_none_or(|e| !e.eq_ignore_ascii_case("png"))
    {
        usage_bail!("--out must name a .png file, got {}", args.out.display());
    }
    let packing = Packing::read(&args.packing)
        .with_context(|| format!("reading {}", args.packing.display()))?;
    let key = args.color;
    let opts = Options {
        view: args.view,
        boundary: args.boundary,
        slab: args.slab,
        width,
        height,
    };
    let start = std::time::Instant::now();
    let coloring = key.coloring(&packing)?;
    let out = render(&packing, &coloring, &opts)?;
    out.canvas.save_png(&args.out)?;
    let wall = start.elapsed().as_secs_f64();
    if args.json {
        let mut v = serde_json::to_value(out.stats)?;
        v["wall_s"] = wall.into();
        v["out"] = args.out.display().to_string().into();
        println!("{v}");
    } else {
        eprintln!(
            "wrote {} ({width}x{height}, {} particle images, {:.2} s)",
            args.out.display(),
            out.stats.images,
            wall
        );
    }
    if out.stats.unconverged > 0 {
        eprintln!(
            "note: {} grazing rays reached the Newton iteration cap (drawn by the gauge test)",
            out.stats.unconverged
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn sizes_parse_or_explain() {
        assert_eq!(parse_size("1200x800").unwrap(), (1200, 800));
        assert_eq!(parse_size("16X16").unwrap(), (16, 16));
        for bad in [
            "",
            "x",
            "1200",
            "0x100",
            "100x0",
            "100x100x3",
            "-5x10",
            "1e3x10",
            "99999x10",
        ] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
    }

    proptest! {
        // Fuzzing (bounded, 256 cases): any text is a size in range or an error, never a panic.
        #[test]
        fn any_size_text_parses_or_errors(text in ".{0,40}") {
            if let Ok((w, h)) = parse_size(&text) {
                prop_assert!((16..=MAX_SIDE).contains(&w) && (16..=MAX_SIDE).contains(&h));
            }
        }
    }
}
