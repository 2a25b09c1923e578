//! `superjam contact-speed`: error against cost of one pair solve per method and tolerance.

use super::usage_ensure;
use crate::pipeline::contact_speed::run_and_save;
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Args)]
pub struct SpeedArgs {
    /// Pairs per shape family (timing repeats passes over them).
    #[arg(long, default_value_t = 256)]
    pairs: usize,
    /// Folder for the table (contact_speed_accuracy.csv).
    #[arg(long, default_value = "data")]
    data: PathBuf,
    /// Folder for the figure (contact_speed_accuracy.png and .svg).
    #[arg(long, default_value = "figures")]
    figures: PathBuf,
}

pub fn run(args: SpeedArgs) -> Result<ExitCode> {
    usage_ensure!(
        args.pairs >= 8,
        "--pairs must be at least 8, got {}",
        args.pairs
    );
    let points = run_and_save(args.pairs, &args.data, &args.figures)?;
    for p in points.iter().filter(|p| p.is_default) {
        eprintln!(
            "{:<28} {:<16} {}  {:8.1} ns  {:.2} it  max η err {:.1e}  max n err {:.1e}  failures {}",
            p.family, p.method, p.start, p.ns_per_solve, p.mean_iterations, p.eta_error_max, p.normal_error_max, p.failures
        );
    }
    eprintln!(
        "wrote {}/contact_speed_accuracy.csv and {}/contact_speed_accuracy.png",
        args.data.display(),
        args.figures.display()
    );
    Ok(ExitCode::SUCCESS)
}
