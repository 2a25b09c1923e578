//! The `superjam` command line: parses raw arguments (clap), validates them into typed values,
//! calls the library and prints the results.
//!
//! Layout: one file per subcommand, each with a raw `Args` struct (what clap parses) and a `run`
//! function that validates it and does the work. Adding a subcommand is one variant of
//! [`Command`], one match arm in [`Command::run`] and one file.
//!
//! Exit status: 0 on success, 1 when the command failed (or, for `contact`, when any input line
//! failed), 2 for a usage error: one clap reports (unknown flag, unparsable value; clap's own
//! message) or one the command finds ([`Usage`]: a value outside its range, a missing or
//! conflicting flag; one line). Errors found by the command are printed to stderr as one line,
//! `error: outer: inner: …` (the `anyhow` chain), never as a panic.

mod analyze_cmd;
mod cache_cmd;
mod contact_cmd;
mod fig_cmd;
mod mc_cmd;
mod pack_cmd;
mod pack_speed_cmd;
mod render_cmd;
mod shape_cmd;
mod speed_cmd;
mod stability_cmd;

use clap::{Parser, Subcommand};
use std::fmt;
use std::io;
use std::process::ExitCode;

/// A usage error found after parsing: a flag's value outside its range, a missing or conflicting
/// flag. The binary exits with status 2 for it, as for clap's own usage errors.
#[derive(Debug)]
pub struct Usage(pub String);

impl fmt::Display for Usage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Usage {}

/// Returns a [`Usage`] error with the formatted message unless the condition holds.
macro_rules! usage_ensure {
    ($cond:expr, $($msg:tt)+) => {
        if !$cond {
            return Err($crate::cli::Usage(format!($($msg)+)).into());
        }
    };
}

/// Returns a [`Usage`] error with the formatted message.
macro_rules! usage_bail {
    ($($msg:tt)+) => {
        return Err($crate::cli::Usage(format!($($msg)+)).into())
    };
}

pub(crate) use {usage_bail, usage_ensure};

/// Jammed packings of frictionless 3D superellipsoids (Yuan et al., Soft Matter 15, 9751, 2019).
#[derive(Debug, Parser)]
#[command(name = "superjam", version = crate::ENGINE_VERSION, arg_required_else_help = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Shape descriptors of one superellipsoid: V, S, asphericity, beta, d_f, bounding radius.
    Shape(shape_cmd::ShapeArgs),
    /// Contact scale factor, tangency point, normal, energy, force and torque of posed pairs,
    /// read as JSON lines.
    Contact(contact_cmd::ContactArgs),
    /// Stability sweep of the contact solver over p, aspect ratio and the hard cases: writes
    /// data/contact_stability.csv and figures/contact_stability.png.
    ContactStability(stability_cmd::StabilityArgs),
    /// Error against cost of one pair solve for each method and tolerance (one thread): writes
    /// data/contact_speed_accuracy.csv and figures/contact_speed_accuracy.png.
    ContactSpeed(speed_cmd::SpeedArgs),
    /// Jammed packings by Protocol 1 (compression to jamming onset) or Protocol 2 (from a
    /// thermalised state at φ_i), through the cache.
    Pack(pack_cmd::PackArgs),
    /// The Protocol 1 benchmark set: each packing timed on one core, into a resumable table
    /// (data/pack_speed.csv).
    PackSpeed(pack_speed_cmd::PackSpeedArgs),
    /// Hard-particle NVT Monte Carlo at packing fraction φ: acceptances, βP/ρ, S2 and C4.
    Mc(mc_cmd::McArgs),
    /// A figure of the paper (`2`–`14`, `all`, `list`): computes its table through
    /// the cache at --scale, or redraws it from data/, into figures/.
    Fig(fig_cmd::FigArgs),
    /// The reproduction report, paper/report.md, from the tables in data/.
    Report(fig_cmd::ReportArgs),
    /// Merges packing caches of shards run apart into one.
    CacheMerge(cache_cmd::CacheMergeArgs),
    /// Analysis of a packing: network, order, contact curvature; with --modes the dynamical
    /// matrix, its spectrum and the quartic-mode counts.
    Analyze(analyze_cmd::AnalyzeArgs),
    /// A picture of a packing (PNG): the exact surfaces, coloured by orientation, local order or
    /// contacts.
    Render(render_cmd::RenderArgs),
}

impl Command {
    /// Runs the subcommand. `Ok` carries the exit status (a command may succeed in part);
    /// `Err` is a failure of the whole command.
    pub fn run(self) -> anyhow::Result<ExitCode> {
        match self {
            Command::Shape(args) => shape_cmd::run(args),
            Command::Contact(args) => contact_cmd::run(args),
            Command::ContactStability(args) => stability_cmd::run(args),
            Command::ContactSpeed(args) => speed_cmd::run(args),
            Command::Pack(args) => pack_cmd::run(args),
            Command::Mc(args) => mc_cmd::run(args),
            Command::PackSpeed(args) => pack_speed_cmd::run(args),
            Command::Fig(args) => fig_cmd::run(args),
            Command::Report(args) => fig_cmd::report(args),
            Command::CacheMerge(args) => cache_cmd::run(args),
            Command::Analyze(args) => analyze_cmd::run(args),
            Command::Render(args) => render_cmd::run(args),
        }
    }
}

/// Entry point of the `superjam` binary: parses `std::env::args`, runs the command, prints any
/// error as a one-line chain and returns the exit status.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(err) => {
            // Usage errors (exit 2) and --help/--version (exit 0), formatted by clap.
            let _ = err.print();
            return ExitCode::from(u8::try_from(err.exit_code()).unwrap_or(2));
        }
    };
    match cli.command.run() {
        Ok(code) => code,
        // A closed pipe (`superjam contact … | head`) is the reader's choice, not an error.
        Err(err) if is_broken_pipe(&err) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            if err.chain().any(|e| e.downcast_ref::<Usage>().is_some()) {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain()
        .filter_map(|e| e.downcast_ref::<io::Error>())
        .any(|e| e.kind() == io::ErrorKind::BrokenPipe)
}

/// `x` to `sig` significant digits without trailing zeros, like C's `%g`: plain decimals for
/// 1e-4 ≤ |x| < 1e15, scientific otherwise.
pub(crate) fn fmt_sig(x: f64, sig: usize) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let trim = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    let mag = x.abs().log10().floor() as i32;
    if !(-4..15).contains(&mag) {
        let s = format!("{:.*e}", sig.saturating_sub(1), x);
        let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
        return format!("{}e{exp}", trim(mantissa.to_string()));
    }
    let decimals = (sig as i32 - 1 - mag).max(0) as usize;
    trim(format!("{x:.decimals$}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn clap_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn significant_digits() {
        assert_eq!(fmt_sig(4.188790204786391, 6), "4.18879");
        assert_eq!(fmt_sig(12.566370614359172, 4), "12.57");
        assert_eq!(fmt_sig(0.0, 6), "0");
        assert_eq!(fmt_sig(1.0, 3), "1");
        assert_eq!(fmt_sig(0.75, 12), "0.75");
        assert_eq!(fmt_sig(-2.5e-7, 3), "-2.5e-7");
        assert_eq!(fmt_sig(1.23456e20, 3), "1.23e20");
        assert_eq!(fmt_sig(1200.0, 2), "1200");
    }
}
