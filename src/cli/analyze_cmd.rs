//! `superjam analyze`: the mechanical and structural analysis of one packing file (φ, z, N_c,
//! N_r, N_c^iso, order, contact curvature; with `--modes` the dynamical matrix, its spectrum and
//! both quartic-mode counts), with the tables written as CSV beside the packing.

use super::usage_ensure;
use crate::analysis::modes::PerturbationSettings;
use crate::analysis::{analyze, AnalyzeOptions};
use crate::io::files::write_csv;
use crate::io::Packing;
use anyhow::{Context, Result};
use clap::Args;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Debug, Args)]
#[command(
    after_help = "Tables written beside PACKING (x.json → x.<table>.csv): contacts (η and K_G of both \
                  sides), local_order; with --modes also eigen (λ_i, T_i), delta_u (ΔU(δ) of the \
                  probed modes) and jacobian_sv (singular values of J).\n\nExample:\n  superjam analyze packings/cube.json --modes --json"
)]
pub struct AnalyzeArgs {
    /// Packing file (JSON, as written by `superjam pack`).
    packing: PathBuf,
    /// Dynamical matrix, eigenmodes and the two quartic-mode counts.
    #[arg(long)]
    modes: bool,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Finite-difference step of the dynamical matrix (length units); default 1e-9, or 1/100 of
    /// the smallest overlap if smaller (not below 1e-11).
    #[arg(long)]
    step: Option<f64>,
    /// Further steps for a step study, comma-separated (e.g. 1e-8,1e-10).
    #[arg(long, value_delimiter = ',')]
    step_study: Vec<f64>,
    /// Largest rms displacement per particle, δ/√N′, of the ΔU(δ) curves.
    #[arg(long, default_value_t = PerturbationSettings::default().per_particle_max)]
    per_particle_max: f64,
    /// Stop probing modes after this many consecutive quadratic ones.
    #[arg(long, default_value_t = PerturbationSettings::default().stop_after)]
    stop_after: usize,
    /// Skip this many of the lowest non-trivial modes in the ΔU(δ) probe (inspection only: the
    /// count is then partial).
    #[arg(long, default_value_t = 0)]
    probe_start: usize,
    /// Memory the dense matrices may use, GiB (default: the available memory).
    #[arg(long)]
    memory_limit_gib: Option<f64>,
    /// Folder for the tables (default: beside the packing).
    #[arg(long)]
    out_dir: Option<PathBuf>,
    /// Do not write the tables.
    #[arg(long)]
    no_tables: bool,
}

fn table_path(packing: &Path, dir: Option<&Path>, name: &str) -> PathBuf {
    let stem = packing
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "packing".into());
    let file = format!("{stem}.{name}.csv");
    match dir {
        Some(d) => d.join(file),
        None => packing.with_file_name(file),
    }
}

pub fn run(args: AnalyzeArgs) -> Result<ExitCode> {
    for &h in args.step.iter().chain(&args.step_study) {
        usage_ensure!(
            h.is_finite() && h > 0.0 && h < 1e-3,
            "--step and --step-study values must be in (0, 1e-3), got {h}"
        );
    }
    let defaults = PerturbationSettings::default();
    usage_ensure!(
        args.per_particle_max.is_finite()
            && args.per_particle_max >= 10.0 * defaults.per_particle_min,
        "--per-particle-max must be at least {}, got {}",
        10.0 * defaults.per_particle_min,
        args.per_particle_max
    );
    usage_ensure!(args.stop_after >= 1, "--stop-after must be at least 1");
    let memory_limit = match args.memory_limit_gib {
        Some(g) => {
            usage_ensure!(
                g.is_finite() && g > 0.0,
                "--memory-limit-gib must be positive, got {g}"
            );
            Some((g * (1u64 << 30) as f64) as u64)
        }
        None => None,
    };
    let packing = Packing::read(&args.packing)
        .with_context(|| format!("reading {}", args.packing.display()))?;
    let opts = AnalyzeOptions {
        modes: args.modes,
        step: args.step,
        step_study: args.step_study.clone(),
        perturbation: PerturbationSettings {
            per_particle_max: args.per_particle_max,
            stop_after: args.stop_after,
            start: args.probe_start,
            ..defaults
        },
        memory_limit,
    };
    let a = analyze(&packing, &opts)
        .with_context(|| format!("analysing {}", args.packing.display()))?;
    let r = &a.report;
    if !args.no_tables {
        let dir = args.out_dir.as_deref();
        let p = |name| table_path(&args.packing, dir, name);
        write_csv(&p("contacts"), &a.contacts)?;
        write_csv(&p("local_order"), &a.local)?;
        if args.modes {
            write_csv(&p("eigen"), &a.eigen)?;
            write_csv(&p("delta_u"), &a.delta_u)?;
            #[derive(serde::Serialize)]
            struct Sv {
                index: usize,
                sigma: f64,
            }
            let sv: Vec<Sv> = a
                .singular_values
                .iter()
                .enumerate()
                .map(|(index, &sigma)| Sv { index, sigma })
                .collect();
            write_csv(&p("jacobian_sv"), &sv)?;
        }
    }
    eprintln!(
        "φ = {:.5}, z = {:.4}, N_c = {}, N_r = {}, N_c^iso = {}, U/N = {:.3e}, force balance = {:.2e}, at onset: {}",
        r.phi, r.z, r.n_contacts, r.n_rattlers, r.n_contacts_iso, r.u_per_particle, r.force_balance, r.at_onset
    );
    eprintln!(
        "S2 = {:.4}, C4 = {:.4}, C4 (literal) = {:.4}; K_G median {:.4} (min {:.4})",
        r.order.s2, r.order.c4, r.order.c4_literal, r.curvature.median, r.curvature.min
    );
    if let Some(m) = &r.modes {
        eprintln!(
            "N_q: {} by ΔU(δ) ({} modes probed), {} by rank J (rank {}, {} self-stresses); N_c^iso − N_c = {}; relation holds: {}",
            r.n_quartic_perturbation.unwrap_or(0),
            m.perturbation_probed,
            r.n_quartic_rank.unwrap_or(0),
            m.rank,
            m.n_self_stress,
            m.expected_quartic,
            r.relation_holds.unwrap_or(false)
        );
    }
    for note in &r.notes {
        eprintln!("note: {note}");
    }
    if args.json {
        println!("{}", serde_json::to_string(r)?);
    }
    Ok(ExitCode::SUCCESS)
}
