//! `superjam pack`: jammed packings by Protocol 1 or 2, written as packing files (JSON), OVITO XYZ,
//! GSD or LAMMPS data, through the content-addressed cache; several seeds run in parallel.

use super::mc_cmd::MAX_SWEEPS;
use super::shape_cmd::ShapeSpecArgs;
use super::{usage_bail, usage_ensure};
use crate::energy::GaussNewtonParams;
use crate::io::{write_gsd, write_lammps_data, write_ovito_xyz, Cache, Packing};
use crate::minimize::{Algorithm, FireParams};
use crate::pipeline::packing_cache::pack_cached;
use crate::protocol::compress::Progress;
use crate::protocol::mc::McParams;
use crate::protocol::objective::BalanceTest;
use crate::protocol::params::{
    protocol_lbfgs, protocol_lbfgs_memory, walk_predictor_pays, Compression, Criterion, JamParams,
    Minimisers, Onset,
};
use crate::protocol::run::PackRequest;
use crate::protocol::search::SearchMethod;
use crate::protocol::thermal::ThermalParams;
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Protocol 2's φ_i when not given: the paper's "φ_i ∼ 0.55".
const DEFAULT_PHI_I: f64 = 0.55;
/// The most particles a packing may have: the random initial placement tests every pair, so
/// its cost grows as N².
pub const MAX_N: usize = 100_000;

/// Checks `--n` against 2..=[`MAX_N`] (for every command that makes a packing or a chain).
pub fn check_n(n: usize) -> Result<()> {
    usage_ensure!(
        (2..=MAX_N).contains(&n),
        "--n must be in 2..={MAX_N}, got {n} (the random initial placement costs N² pair tests)"
    );
    Ok(())
}
/// The most seeds one command runs.
pub const MAX_SEEDS: u64 = 100_000;
/// Protocol 2's N_s when not given.
const DEFAULT_MC_SWEEPS: u64 = 10_000;

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Format {
    /// The superjam packing file (versioned JSON, with the summary).
    Json,
    /// OVITO extended XYZ (superquadrics).
    Xyz,
    /// GSD, HOOMD schema (float32; shapes as ellipsoids or convex polyhedra).
    Gsd,
    /// LAMMPS data file, atom_style ellipsoid (exact for p = 1 only).
    Lammps,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum MinimizerArg {
    Lbfgs,
    Fire,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SearchArg {
    Secant,
    Bisection,
}

impl MinimizerArg {
    /// The flag's value for the protocol's default main minimiser.
    fn default_main() -> MinimizerArg {
        match Minimisers::default().minimizer {
            Algorithm::Lbfgs(_) => MinimizerArg::Lbfgs,
            Algorithm::Fire(_) => MinimizerArg::Fire,
        }
    }
}

impl From<SearchMethod> for SearchArg {
    fn from(m: SearchMethod) -> SearchArg {
        match m {
            SearchMethod::Secant => SearchArg::Secant,
            SearchMethod::Bisection => SearchArg::Bisection,
        }
    }
}

impl From<SearchArg> for SearchMethod {
    fn from(a: SearchArg) -> SearchMethod {
        match a {
            SearchArg::Secant => SearchMethod::Secant,
            SearchArg::Bisection => SearchMethod::Bisection,
        }
    }
}

#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  superjam pack --p 1.5 --axes 1,1,1 --n 400 --seed 1 --seeds 5 --out packings/cube.json"
)]
pub struct PackArgs {
    #[command(flatten)]
    shape: ShapeSpecArgs,
    /// Number of particles.
    #[arg(long, default_value_t = 400)]
    n: usize,
    /// Seed of the (first) random initial state.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Number of seeds: seed, seed+1, …; run in parallel.
    #[arg(long, default_value_t = 1)]
    seeds: u64,
    /// Output file; with several seeds `_s<seed>` is inserted before the extension.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Json)]
    format: Format,
    /// Print each summary as one JSON line on stdout.
    #[arg(long)]
    json: bool,
    /// Log every compression step of the protocol to this CSV file (step, φ, U/N, Δφ or bracket
    /// width, jammed, the step's energy evaluations, N_c and N_c^iso of a jammed state, elapsed
    /// seconds); with several seeds `_s<seed>` is inserted before the extension. A packing served
    /// from the cache was not computed and writes no log.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Cache folder.
    #[arg(long, default_value = "data/cache")]
    cache: PathBuf,
    /// 1: compression from a random dilute state; 2: from a state thermalised by hard-particle
    /// Monte Carlo at --phi-i for --mc-sweeps sweeps (the paper's Protocol 2).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    protocol: u8,
    /// Protocol 2: packing fraction φ_i of the thermalised state (below the shape's φ_J).
    #[arg(long)]
    phi_i: Option<f64>,
    /// Protocol 2: Monte Carlo sweeps N_s at φ_i (N trial moves each, tuning included).
    #[arg(long)]
    mc_sweeps: Option<u64>,
    /// Compression step Δφ near jamming.
    #[arg(long, default_value_t = Compression::default().delta_phi)]
    delta_phi: f64,
    /// Larger compression step used until the first jammed state (then the protocol returns to
    /// the last unjammed packing and continues with --delta-phi); equal to --delta-phi disables it.
    #[arg(long, default_value_t = Compression::default().fast_delta_phi)]
    fast_delta_phi: f64,
    /// Energy tolerance per particle U_tol.
    #[arg(long, default_value_t = Criterion::default().u_tol)]
    u_tol: f64,
    /// Energy per particle at which a sphere packing's contact network is measured: the search
    /// goes on from the U_tol packing to onset (finite pressure adds contacts); equal to --u-tol
    /// to stop there.
    #[arg(long, default_value_t = Onset::default().onset_u_tol)]
    onset_u_tol: f64,
    /// Go on to --onset-u-tol for every shape; by default other shapes than spheres report the
    /// paper's packing at U_tol.
    #[arg(long)]
    onset_all_shapes: bool,
    /// Force-balance threshold Δ.
    #[arg(long, default_value_t = Criterion::default().force_balance_tol)]
    force_balance: f64,
    /// How the bracket around onset is narrowed: a secant step on √(U/N) safeguarded by
    /// bisection, or plain bisection.
    #[arg(long, value_enum, default_value_t = Onset::default().search.into())]
    search: SearchArg,
    /// Main minimiser (the other one confirms).
    #[arg(long, value_enum, default_value_t = MinimizerArg::default_main())]
    minimizer: MinimizerArg,
    /// L-BFGS memory: the number of (step, gradient change) pairs kept. Default 30, for spheres
    /// 20 (`protocol_lbfgs_memory`).
    #[arg(long)]
    lbfgs_memory: Option<usize>,
    /// Shift μ of the Gauss–Newton preconditioner of L-BFGS, relative to the mean diagonal of
    /// its contact stiffnesses; 0 turns the preconditioner off (plain γI). Spheres are never
    /// preconditioned (with their closed-form evaluations it breaks even).
    #[arg(long, default_value_t = GaussNewtonParams::default().shift)]
    precondition_shift: f64,
    /// L-BFGS directions between rebuilds of the Gauss–Newton preconditioner.
    #[arg(long, default_value_t = GaussNewtonParams::default().refresh)]
    precondition_refresh: usize,
    /// Force balance at which the step that ends the fast phase counts as past onset: its state is
    /// dropped, so this changes a packing only where its verdict differs from the full
    /// minimisation's (docs/decisions/0002); 0 waits for --force-balance there too.
    #[arg(long, default_value_t = BalanceTest::overshoot().force_balance_tol)]
    overshoot_balance: f64,
    /// Energy per particle above which --overshoot-balance applies; above --u-tol (unchecked
    /// with --overshoot-balance 0).
    #[arg(long, default_value_t = BalanceTest::overshoot().u_min)]
    overshoot_u: f64,
    /// Stop each minimisation at the first point where the jammed criterion holds (U/N > --u-tol,
    /// force balance < --force-balance), rather than at the gradient tolerance that bounds it.
    /// Not for spheres.
    #[arg(long, default_value_t = Criterion::default().stop_at_balance, action = clap::ArgAction::Set)]
    stop_at_balance: bool,
    /// Judge a minimisation that meets neither --u-tol nor --force-balance in all its rounds by
    /// the cusp-limited verdict (aligned faces of p > 1, whose torque balance double precision
    /// cannot reach: docs/protocol.md) instead of failing.
    #[arg(long, default_value_t = Criterion::default().cusp_limited, action = clap::ArgAction::Set)]
    cusp_limited: bool,
    /// Start each --delta-phi step of the walk to onset from the extrapolation of the two
    /// packings before it, rather than from an affine compression of the last one. Default:
    /// true for p < 1, false otherwise (`walk_predictor_pays`).
    #[arg(long, action = clap::ArgAction::Set)]
    walk_predictor: Option<bool>,
    /// Iterations per minimisation round (a minimisation gets a fixed number of rounds,
    /// `MINIMISATION_ROUNDS`, before the protocol gives up with an error that names them). FIRE as the main minimiser can need more near onset.
    #[arg(long, default_value_t = Minimisers::default().max_iterations as u64,
          value_parser = clap::value_parser!(u64).range(1..))]
    max_iterations: u64,
}

/// The per-step CSV of `--log`, opened at the first step (a cached packing has none), written
/// as the protocol goes so that an interrupted run keeps the steps it made. The first write
/// error is kept and reported by [`StepLog::finish`]; the protocol is not stopped for it.
struct StepLog {
    path: PathBuf,
    writer: Option<csv::Writer<std::fs::File>>,
    error: Option<anyhow::Error>,
    start: std::time::Instant,
}

/// One row of the step log (its header is the field names).
#[derive(serde::Serialize)]
struct StepRow {
    step: usize,
    phi: f64,
    u_per_particle: f64,
    delta_phi: f64,
    jammed: bool,
    evaluations: usize,
    n_contacts: usize,
    n_contacts_iso: usize,
    elapsed_s: f64,
}

impl StepLog {
    fn new(path: PathBuf) -> StepLog {
        StepLog {
            path,
            writer: None,
            error: None,
            start: std::time::Instant::now(),
        }
    }

    fn record(&mut self, pr: &Progress) {
        if self.error.is_none() {
            self.error = self.try_record(pr).err();
        }
    }

    fn try_record(&mut self, pr: &Progress) -> Result<()> {
        let w = match &mut self.writer {
            Some(w) => w,
            None => self.writer.insert(
                csv::Writer::from_path(&self.path)
                    .with_context(|| format!("creating {}", self.path.display()))?,
            ),
        };
        w.serialize(StepRow {
            step: pr.step,
            phi: pr.phi,
            u_per_particle: pr.u_per_particle,
            delta_phi: pr.delta_phi,
            jammed: pr.jammed,
            evaluations: pr.evaluations,
            n_contacts: pr.n_contacts,
            n_contacts_iso: pr.n_contacts_iso,
            elapsed_s: (self.start.elapsed().as_secs_f64() * 1e3).round() / 1e3,
        })?;
        w.flush()?;
        Ok(())
    }

    fn finish(self) -> Result<()> {
        self.error.map_or(Ok(()), Err)
    }
}

fn out_path(base: &Path, seed: u64, many: bool) -> PathBuf {
    if !many {
        return base.to_path_buf();
    }
    let stem = base
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = match base.extension() {
        Some(e) => format!("{stem}_s{seed}.{}", e.to_string_lossy()),
        None => format!("{stem}_s{seed}"),
    };
    base.with_file_name(name)
}

fn write(p: &Packing, path: &Path, format: Format) -> Result<()> {
    match format {
        Format::Json => p.write(path)?,
        Format::Xyz => write_ovito_xyz(p, path)?,
        Format::Gsd => write_gsd(p, path)?,
        Format::Lammps => {
            for w in write_lammps_data(p, path)? {
                eprintln!("warning: {w}");
            }
        }
    }
    Ok(())
}

pub fn run(args: PackArgs) -> Result<ExitCode> {
    let shape = args.shape.shape()?;
    check_n(args.n)?;
    usage_ensure!(
        (1..=MAX_SEEDS).contains(&args.seeds),
        "--seeds must be in 1..={MAX_SEEDS}, got {}",
        args.seeds
    );
    usage_ensure!(
        args.seed.checked_add(args.seeds - 1).is_some(),
        "--seed {} with --seeds {} runs past the largest seed {}",
        args.seed,
        args.seeds,
        u64::MAX
    );
    usage_ensure!(
        args.delta_phi > 0.0 && args.delta_phi < 0.1,
        "--delta-phi must be in (0, 0.1), got {}",
        args.delta_phi
    );
    usage_ensure!(
        args.fast_delta_phi >= args.delta_phi && args.fast_delta_phi < 0.2,
        "--fast-delta-phi must be in [--delta-phi, 0.2), got {}",
        args.fast_delta_phi
    );
    usage_ensure!(
        args.u_tol > 0.0 && args.u_tol < 1e-2,
        "--u-tol must be in (0, 1e-2), got {}",
        args.u_tol
    );
    usage_ensure!(
        args.onset_u_tol > 0.0 && args.onset_u_tol <= args.u_tol,
        "--onset-u-tol must be in (0, --u-tol], got {}",
        args.onset_u_tol
    );
    usage_ensure!(
        args.force_balance > 0.0 && args.force_balance < 1.0,
        "--force-balance must be in (0, 1), got {}",
        args.force_balance
    );
    usage_ensure!(
        args.precondition_shift >= 0.0 && args.precondition_shift < 1.0,
        "--precondition-shift must be in [0, 1) (0: no preconditioner), got {}",
        args.precondition_shift
    );
    usage_ensure!(
        args.precondition_refresh >= 1,
        "--precondition-refresh must be at least 1"
    );
    usage_ensure!(
        args.lbfgs_memory != Some(0),
        "--lbfgs-memory must be at least 1 (0 pairs leave L-BFGS without curvature: steepest \
         descent)"
    );
    usage_ensure!(
        args.overshoot_balance >= 0.0 && args.overshoot_balance < 1.0,
        "--overshoot-balance must be in [0, 1) (0: no early verdict), got {}",
        args.overshoot_balance
    );
    usage_ensure!(
        args.overshoot_balance == 0.0 || (args.overshoot_u > args.u_tol && args.overshoot_u < 1.0),
        "--overshoot-u must be in (--u-tol, 1), got {}",
        args.overshoot_u
    );
    let thermal = match (args.protocol, args.phi_i, args.mc_sweeps) {
        (1, None, None) => None,
        (1, _, _) => usage_bail!("--phi-i and --mc-sweeps belong to --protocol 2"),
        (_, phi_i, sweeps) => {
            let phi_i = phi_i.unwrap_or(DEFAULT_PHI_I);
            let sweeps = sweeps.unwrap_or(DEFAULT_MC_SWEEPS);
            usage_ensure!(
                phi_i > 0.0 && phi_i < 1.0,
                "--phi-i must be in (0, 1) and below the shape's φ_J, got {phi_i}"
            );
            usage_ensure!(
                (1..=MAX_SWEEPS).contains(&sweeps),
                "--mc-sweeps must be in [1, {MAX_SWEEPS}], got {sweeps}"
            );
            Some(ThermalParams {
                phi_i,
                sweeps,
                mc: McParams::for_shape(&shape),
            })
        }
    };
    if args.out.is_none() && !args.json && args.log.is_none() {
        usage_bail!(
            "usage: nothing to do without an output; give --out FILE, --json and/or --log FILE"
        );
    }
    let memory = args
        .lbfgs_memory
        .unwrap_or_else(|| protocol_lbfgs_memory(&shape));
    let d = JamParams::default();
    let params = JamParams {
        compression: Compression {
            delta_phi: args.delta_phi,
            fast_delta_phi: args.fast_delta_phi,
            overshoot: (args.overshoot_balance > 0.0).then_some(BalanceTest {
                force_balance_tol: args.overshoot_balance,
                u_min: args.overshoot_u,
            }),
            walk_predictor: args
                .walk_predictor
                .unwrap_or_else(|| walk_predictor_pays(&shape)),
            ..d.compression
        },
        criterion: Criterion {
            u_tol: args.u_tol,
            force_balance_tol: args.force_balance,
            stop_at_balance: args.stop_at_balance,
            cusp_limited: args.cusp_limited,
        },
        onset: Onset {
            search: args.search.into(),
            onset_u_tol: args.onset_u_tol,
            onset_all_shapes: args.onset_all_shapes,
        },
        minimisers: Minimisers {
            minimizer: match args.minimizer {
                MinimizerArg::Lbfgs => Algorithm::Lbfgs(protocol_lbfgs(memory)),
                MinimizerArg::Fire => Algorithm::Fire(FireParams::default()),
            },
            confirm: match args.minimizer {
                MinimizerArg::Lbfgs => Algorithm::Fire(FireParams::default()),
                MinimizerArg::Fire => Algorithm::Lbfgs(protocol_lbfgs(memory)),
            },
            preconditioner: (args.precondition_shift > 0.0).then_some(GaussNewtonParams {
                shift: args.precondition_shift,
                refresh: args.precondition_refresh,
            }),
            max_iterations: args.max_iterations as usize,
            ..d.minimisers
        },
    };
    let cache = Cache::new(&args.cache);
    let multi = MultiProgress::new();
    let style =
        ProgressStyle::with_template("{prefix} {spinner} step {pos} {msg} [{elapsed_precise}]")
            .expect("static template");
    let seeds: Vec<u64> = (args.seed..=args.seed + (args.seeds - 1)).collect();
    // the whole batch: seeds done, rate and ETA (each seed's own line has no known length)
    let total = (seeds.len() > 1).then(|| {
        multi.add(
            ProgressBar::new(seeds.len() as u64).with_style(
                ProgressStyle::with_template(
                    "{prefix} [{bar:30}] {pos}/{len} seeds  {per_sec}  ETA {eta}",
                )
                .expect("static template")
                .progress_chars("=> "),
            ),
        )
    });
    let results: Vec<Result<(u64, Packing, bool)>> = seeds
        .par_iter()
        .map(|&seed| {
            let bar = multi.add(
                ProgressBar::new_spinner()
                    .with_style(style.clone())
                    .with_prefix(format!("seed {seed}")),
            );
            if let Some(t) = &thermal {
                // the chain reports no steps: a ticking spinner until compression begins
                bar.set_message(format!(
                    "Protocol 2: {} Monte Carlo sweeps at φ_i = {} (continued from the cache if \
                     a shorter run of the chain is there)",
                    t.sweeps, t.phi_i
                ));
                bar.enable_steady_tick(std::time::Duration::from_millis(500));
            }
            let req = PackRequest {
                shape: shape.spec(),
                n: args.n,
                seed,
                params,
                thermal,
            };
            let mut log = args
                .log
                .as_ref()
                .map(|base| StepLog::new(out_path(base, seed, args.seeds > 1)));
            let (p, cached) = pack_cached(&cache, &req, |pr| {
                if let Some(log) = log.as_mut() {
                    log.record(pr);
                }
                bar.set_position(pr.step as u64);
                let contacts = if pr.jammed {
                    format!("  N_c = {} (iso {})", pr.n_contacts, pr.n_contacts_iso)
                } else {
                    String::new()
                };
                bar.set_message(format!(
                    "φ = {:.6}  U/N = {:.2e}  Δφ = {:.1e}{contacts}",
                    pr.phi, pr.u_per_particle, pr.delta_phi
                ));
                bar.tick();
            })
            .with_context(|| format!("seed {seed}"))?;
            if let Some(log) = log {
                log.finish()
                    .with_context(|| format!("seed {seed}: step log"))?;
            }
            bar.finish_with_message(if cached {
                "from cache".to_string()
            } else {
                "done".to_string()
            });
            if let Some(t) = &total {
                t.inc(1);
            }
            Ok((seed, p, cached))
        })
        .collect();
    if let Some(t) = total {
        t.finish();
    }
    let many = args.seeds > 1;
    let mut failed = 0;
    for r in results {
        match r {
            Ok((seed, p, cached)) => {
                let s = p
                    .summary
                    .as_ref()
                    .expect("packings from pack() carry a summary");
                // "1 search restarted", "2 searches restarted": `what` is (singular, plural).
                let count =
                    |key: &str, what: (&str, &str)| match s.extra.get(key).and_then(|v| v.as_u64())
                    {
                        Some(1) => format!(", 1 {}", what.0),
                        Some(k) if k > 1 => format!(", {k} {}", what.1),
                        _ => String::new(),
                    };
                eprintln!(
                    "seed {seed}: φ_J = {:.5}, z = {:.4}, N_c = {} (iso {}), N_r = {}, U/N = {:.3e}, confirmed = {}{}, {:.1} s{}",
                    s.phi, s.z, s.n_contacts, s.extra.get("n_contacts_iso").map_or("?".into(), |v| v.to_string()),
                    s.n_rattlers, s.u_per_particle, s.confirmed,
                    count("rejected_hypostatic", ("stalled hypostatic state rejected", "stalled hypostatic states rejected"))
                        + &count("branch_restarts", ("search restarted on a new branch", "searches restarted on a new branch"))
                        + &count("fast_retreats", ("unresolved fast step retreated from", "unresolved fast steps retreated from"))
                        + &count("cusp_verdicts", ("state judged by the cusp-limited verdict", "states judged by the cusp-limited verdict"))
                        + if s.extra.get("decided_by").and_then(|v| v.as_str()) == Some("cusp_limited") { ", decided by the cusp-limited verdict" } else { "" },
                    s.wall_s, if cached { " (cached)" } else { "" }
                );
                if args.json {
                    let mut v = serde_json::to_value(s)?;
                    v["seed"] = seed.into();
                    v["cached"] = cached.into();
                    println!("{v}");
                }
                if let Some(out) = &args.out {
                    let path = out_path(out, seed, many);
                    write(&p, &path, args.format)
                        .with_context(|| format!("writing {}", path.display()))?;
                }
            }
            Err(e) => {
                failed += 1;
                eprintln!("error: {e:#}");
            }
        }
    }
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
