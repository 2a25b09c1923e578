//! `superjam mc`: a hard-particle NVT Monte Carlo chain (Protocol 2's thermalisation) at
//! packing fraction φ, through the cache of chain checkpoints: acceptances, step sizes, the
//! compressibility factor βP/ρ by virtual compression, and the orientational order.

use super::shape_cmd::ShapeSpecArgs;
use super::usage_ensure;
use crate::geometry::order::global_order;
use crate::geometry::Pose;
use crate::io::{Cache, Packing, ProtocolRecord};
use crate::protocol::mc::McParams;
use crate::protocol::params::JamParams;
use crate::protocol::thermal::{thermalise, ThermalParams};
use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;

/// Largest sweep count accepted (10⁸ sweeps of N = 400 are 4·10¹⁰ trial moves, days of work).
pub const MAX_SWEEPS: u64 = 100_000_000;

#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  superjam mc --p 1.5 --axes 1,1,1 --n 400 --phi 0.55 --sweeps 10000 --json"
)]
pub struct McArgs {
    #[command(flatten)]
    shape: ShapeSpecArgs,
    /// Number of particles.
    #[arg(long, default_value_t = 400)]
    n: usize,
    /// Packing fraction of the chain (an overlap-free start is made there first).
    #[arg(long)]
    phi: f64,
    /// Sweeps (N trial moves each), the tuning sweeps included.
    #[arg(long)]
    sweeps: u64,
    /// Seed of the start and of the chain.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Sweeps at the start during which the step sizes are tuned, then frozen.
    #[arg(long, default_value_t = McParams::default().tune_sweeps)]
    tune_sweeps: u64,
    /// Probability that a trial move is a rotation. Default 0.5, for spheres 0.
    #[arg(long)]
    rotation_fraction: Option<f64>,
    /// Print the result as one JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Write the final state as a packing file (JSON).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Cache folder of chain checkpoints: a longer run of the same chain continues from them.
    #[arg(long, default_value = "data/cache")]
    cache: PathBuf,
}

pub fn run(args: McArgs) -> Result<ExitCode> {
    let shape = args.shape.shape()?;
    super::pack_cmd::check_n(args.n)?;
    usage_ensure!(
        args.phi > 0.0 && args.phi < 1.0,
        "--phi must be in (0, 1), got {}",
        args.phi
    );
    usage_ensure!(
        (1..=MAX_SWEEPS).contains(&args.sweeps),
        "--sweeps must be in [1, {MAX_SWEEPS}], got {}",
        args.sweeps
    );
    let mut mc = McParams::for_shape(&shape);
    mc.tune_sweeps = args.tune_sweeps;
    if let Some(f) = args.rotation_fraction {
        usage_ensure!(
            (0.0..=1.0).contains(&f),
            "--rotation-fraction must be in [0, 1], got {f}"
        );
        mc.rotation_fraction = f;
    }
    let thermal = ThermalParams {
        phi_i: args.phi,
        sweeps: args.sweeps,
        mc,
    };
    let params = JamParams::for_shape(&shape);
    let cache = Cache::new(&args.cache);
    let bar = ProgressBar::new(args.sweeps).with_style(
        ProgressStyle::with_template(
            "mc [{bar:30}] {pos}/{len} sweeps  {per_sec}  ETA {eta}  {msg}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    let t0 = std::time::Instant::now();
    // the sweeps this run makes, timed from the end of its first (the start is not a move)
    let mut first: Option<(u64, std::time::Instant)> = None;
    let mut last = None;
    let t = thermalise(
        &shape,
        args.n,
        args.seed,
        &params,
        &thermal,
        Some(&cache),
        |m| {
            if first.is_none() {
                first = Some((m.sweeps(), std::time::Instant::now()));
                bar.set_position(m.sweeps());
                bar.reset_eta();
            }
            last = Some(m.sweeps());
            bar.set_position(m.sweeps());
        },
    )
    .context("Monte Carlo chain")?;
    bar.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    let moves_per_s = match (first, last) {
        (Some((s0, t1)), Some(s1)) if s1 > s0 => {
            ((s1 - s0) * args.n as u64) as f64 / t1.elapsed().as_secs_f64()
        }
        _ => 0.0,
    };
    let m = &t.mc;
    let st = m.stats();
    // acceptances of the production sweeps (null when all were tuning sweeps)
    let rate = |a: u64, n: u64| (n > 0).then(|| a as f64 / n as f64);
    let (overlaps, unsettled_now) = m.overlaps_from_scratch();
    let orient: Vec<_> = m.poses().iter().map(|p| p.orientation).collect();
    let (s2, c4) = global_order(&shape, &orient);
    let (step_t, step_r) = m.steps();
    let z = m.compressibility();
    let out = json!({
        "p": shape.p(),
        "axes": [shape.axes().x, shape.axes().y, shape.axes().z],
        "n": m.n(),
        "phi": m.phi(),
        "seed": args.seed,
        "sweeps": m.sweeps(),
        "resumed_from_sweeps": t.resumed_from,
        "acceptance_translation": rate(st.translation_accepted, st.translation_trials),
        "acceptance_rotation": rate(st.rotation_accepted, st.rotation_trials),
        "step_translation": step_t,
        "step_rotation": step_r,
        "compressibility": z.map(|z| z.0),
        "compressibility_error": z.map(|z| z.1),
        "pressure_samples": st.pressure_samples.len(),
        "s2": s2,
        "c4": c4,
        "unsettled_pairs": st.unsettled_pairs + unsettled_now as u64,
        "overlaps": overlaps,
        "contact_solves": st.solves,
        "trial_moves_per_s": moves_per_s,
        "wall_s": wall,
    });
    if args.json {
        println!("{out}");
    } else {
        for (k, v) in out.as_object().expect("an object") {
            println!("{k:24} {v}");
        }
    }
    if let Some(path) = &args.out {
        let poses: Vec<Pose> = m.poses().to_vec();
        let record = ProtocolRecord::new("mc")
            .with("phi", args.phi)
            .with("sweeps", m.sweeps())
            .with("mc", serde_json::to_value(mc)?);
        Packing::new(&shape, m.box_length(), args.seed, record, &poses)
            .write(path)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(if overlaps == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
