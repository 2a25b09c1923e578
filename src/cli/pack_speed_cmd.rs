//! `superjam pack-speed`: the Protocol 1 benchmark set, each packing timed on one core, into a
//! resumable table.

use super::usage_ensure;
use crate::pipeline::pack_speed::{self, Set};
use anyhow::Result;
use clap::{Args, ValueEnum};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Args)]
#[command(
    after_help = "Every packing is computed (never from the cache) in a one-thread pool. A rerun \
                  skips the (shape, N, seed) rows the table already holds for this engine.\n\n\
                  Example:\n  superjam pack-speed --jobs 2"
)]
pub struct PackSpeedArgs {
    /// The shapes: the speed benchmark, or the cube-like superballs p = 2 to 4 (where the
    /// protocol fails, charted into figures/cube_superballs.png).
    #[arg(long, value_enum, default_value_t = SetArg::Benchmark)]
    set: SetArg,
    /// Particles per packing.
    #[arg(long, default_value_t = 400)]
    n: usize,
    /// Seeds 1..=SEEDS per shape.
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// Packings timed at once, each on its own core (more than the cores distorts the times).
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// The table (resumed from when it exists); default data/pack_speed.csv, or
    /// data/cube_superballs.csv for that set.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Only summarise and chart the table as it stands (for a run stopped part-way).
    #[arg(long)]
    replot: bool,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SetArg {
    Benchmark,
    CubeSuperballs,
}

pub fn run(args: PackSpeedArgs) -> Result<ExitCode> {
    super::pack_cmd::check_n(args.n)?;
    usage_ensure!(
        (1..=100).contains(&args.seeds),
        "--seeds must be in 1..=100, got {}",
        args.seeds
    );
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    usage_ensure!(
        (1..=cores).contains(&args.jobs),
        "--jobs must be in 1..={cores} (the cores of this machine), got {}",
        args.jobs
    );
    let (set, default_out) = match args.set {
        SetArg::Benchmark => (Set::Benchmark, "data/pack_speed.csv"),
        SetArg::CubeSuperballs => (Set::CubeSuperballs, "data/cube_superballs.csv"),
    };
    let out = args.out.unwrap_or_else(|| PathBuf::from(default_out));
    let t0 = std::time::Instant::now();
    let shapes = set.entries();
    let rows = if args.replot {
        crate::io::files::read_csv(&out)?
    } else {
        pack_speed::run(
            &out,
            &shapes,
            args.n,
            args.seeds,
            args.jobs,
            |r, k, total| {
                let elapsed = t0.elapsed().as_secs_f64();
                let eta = elapsed / k as f64 * (total - k) as f64;
                let what = if r.error.is_empty() {
                    format!("φ_J {:.4}, z {:.3}", r.phi, r.z)
                } else {
                    format!("failed: {}", r.error)
                };
                eprintln!(
            "[{k}/{total}, ETA {eta:.0} s] p = {} ({}, {}) seed {}: {:.1} s, {} evaluations, {what}",
            r.p, r.w1, r.w2, r.seed, r.wall_s, r.energy_evaluations
        );
            },
        )?
    };
    match pack_speed::summary(&rows) {
        Some((median, max, k)) => eprintln!(
            "{k} packings of engine {}: median {median:.1} s, slowest {max:.1} s on one core ({})",
            crate::ENGINE_VERSION,
            out.display()
        ),
        None => eprintln!("no packing of this engine in {}", out.display()),
    }
    if set == Set::CubeSuperballs {
        let dir = out
            .parent()
            .and_then(|d| d.parent())
            .unwrap_or(std::path::Path::new("."));
        let (png, _) = pack_speed::chart_failures(&rows, &dir.join("figures"), "cube_superballs")?;
        eprintln!("drew {}", png.display());
    }
    Ok(ExitCode::SUCCESS)
}
